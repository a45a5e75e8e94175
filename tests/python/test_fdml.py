"""Tests of the Python module (run with /usr/bin/python3 -m pytest)."""
import math
import os

import numpy as np
import pytest

import fdml

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "data", "maps")


def readings(ws, pose, k=6):
    loc = fdml.Localizer(ws)
    rows = []
    for i in range(k):
        dth = i * math.pi / 4
        rows.append([0.0, 0.0, dth, loc.predict(*pose, 0.0, 0.0, dth)])
    return np.array(rows)


def holds(cloud, pose):
    """Whether some voxel box [xmin, xmax, ymin, ymax, tmin, tmax] of the cloud holds the pose."""
    x, y, t = pose
    return ((cloud[:, 0] <= x) & (x <= cloud[:, 1]) & (cloud[:, 2] <= y) & (y <= cloud[:, 3]) &
            (cloud[:, 4] <= t) & (t <= cloud[:, 5])).any()


def test_localize_from_file_finds_the_truth():
    ws = fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly"))
    truth = (0.8825, 0.3716, -1.5744)
    r = fdml.Localizer(ws).localize(readings(ws, truth), resolution=128)
    assert r.status == "unique"
    est = r.estimates
    assert est.shape == (1, 3) and est.dtype == np.float64
    assert abs(est[0, 0] - truth[0]) < 0.05 and abs(est[0, 1] - truth[1]) < 0.05
    cloud = r.cloud
    assert cloud.shape[1] == 6 and cloud.shape[0] == sum(r.voxels)
    assert holds(cloud, truth)
    assert r.losses[0] < 1e-3


def test_subdivision_keeps_the_truth_in_a_smaller_cloud():
    ws = fdml.Workspace.load(os.path.join(DATA, "checkpoint.poly"))
    loc = fdml.Localizer(ws)
    sizes = []
    for s in (1, 2):
        r = loc.localize(readings(ws, (3.0, 2.0, 0.4), k=3), resolution=64, subdivision=s)
        assert holds(r.cloud, (3.0, 2.0, 0.4))
        sizes.append(r.cloud.shape[0])
    assert sizes[1] < sizes[0]
    with pytest.raises(Exception, match="subdivision"):
        loc.localize(readings(ws, (3.0, 2.0, 0.4), k=3), resolution=64, subdivision=0)


def test_polish_keeps_the_truth_and_drops_small_components():
    ws = fdml.Workspace.load(os.path.join(DATA, "checkpoint.poly"))
    loc = fdml.Localizer(ws)
    truth = (3.0, 2.0, 0.4)
    plain = loc.localize(readings(ws, truth, k=4), resolution=64, polish=1)
    polished = loc.localize(readings(ws, truth, k=4), resolution=64)
    assert holds(plain.cloud, truth) and holds(polished.cloud, truth)
    assert polished.cloud.shape[0] < plain.cloud.shape[0]
    assert len(polished.losses) < len(plain.losses) / 4  # 75 components without polish, 4 with
    with pytest.raises(Exception, match="polish"):
        loc.localize(readings(ws, truth, k=4), resolution=64, polish=0)


def test_workspace_from_numpy_rings_with_a_hole():
    outer = np.array([[0, 0], [4, 0], [4, 3], [0, 3]], dtype=float)
    hole = np.array([[1, 1], [2, 1], [2, 2], [1, 2]], dtype=float)
    ws = fdml.Workspace.from_rings([outer, hole], "room")
    assert ws.area == pytest.approx(11.0)
    assert ws.contains(0.5, 0.5) and not ws.contains(1.5, 1.5)
    assert ws.h(0.5, 1.5, 0.0) == pytest.approx(0.5)
    ms = [fdml.Measurement(dtheta=i * math.pi / 2, distance=d) for i, d in enumerate([0.5, 1.5, 0.5, 1.5])]
    r = fdml.localize(ws, ms, resolution=64)
    assert r.status in ("unique", "ambiguous")
    assert len(r.estimates) == r.components


def test_errors_carry_the_library_message():
    with pytest.raises(fdml.InvalidWorkspace, match="self-intersecting"):
        fdml.Workspace.from_rings([np.array([[0, 0], [2, 2], [2, 0], [0, 2]], dtype=float)])
    with pytest.raises(fdml.IoError, match="nowhere.poly"):
        fdml.Workspace.load("nowhere.poly")
    ws = fdml.Workspace.load(os.path.join(DATA, "square_room_2m.poly"))
    with pytest.raises(fdml.InvalidMeasurement, match="distance"):
        fdml.localize(ws, np.array([[0, 0, 0, -1.0]]))
    with pytest.raises(fdml.InvalidMeasurement, match=r"\(k, 4\)"):
        fdml.localize(ws, np.zeros((2, 3)))
    with pytest.raises(fdml.Error):
        fdml.localize(ws, np.array([[0, 0, 0, 1.0]]), resolution=2)
    assert issubclass(fdml.InvalidMeasurement, RuntimeError)


def test_heuristic_mode_and_inconsistent_status():
    ws = fdml.Workspace.load(os.path.join(DATA, "square_room_2m.poly"))
    r = fdml.localize(ws, np.array([[0, 0, 0, 50.0], [0, 0, 1, 50.0]]), resolution=32)
    assert r.status == "inconsistent" and r.estimates.shape == (0, 3)
    h = fdml.localize(ws, readings(ws, (0.6, 0.7, 0.3), 3), resolution=32, mode="heuristic")
    assert h.mode == "heuristic" and h.cloud.shape[0] > 0


def test_map_interval_from_an_occupancy_grid_and_a_tolerance():
    ws = fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly"))
    truth = (0.8825, 0.3716, -1.5744)
    rs = readings(ws, truth)
    for loc in (fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml")),
                fdml.Localizer(os.path.join(DATA, "lab_lidar.poly"), map_tolerance=0.02)):
        assert not loc.exact_map
        r = loc.localize(rs, resolution=128)
        assert r.status in ("unique", "ambiguous")
        assert holds(r.cloud, truth)
    assert fdml.Localizer(ws).exact_map
    with pytest.raises(fdml.InvalidWorkspace):
        fdml.Localizer(os.path.join(DATA, "lab_lidar.poly"), map_tolerance=50.0)
    closed = fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"), unknown="obstacle")
    assert "read as obstacles" in closed.positions
    assert "read as obstacles" not in fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml")).positions
    with pytest.raises(fdml.InvalidWorkspace):
        fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"), unknown="free")
    solid = fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"), thin_walls="solid")
    assert "read as solid walls" in solid.positions
    assert holds(solid.localize(rs, resolution=128).cloud, truth)
    with pytest.raises(fdml.InvalidWorkspace):
        fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"), thin_walls="thick")
    clear = fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"), clearance=0.05)
    assert "0.05 m from every obstacle" in clear.positions
    with pytest.raises(fdml.InvalidWorkspace):
        fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"), clearance=-0.1)
    with pytest.raises(fdml.IoError):
        fdml.Localizer(os.path.join(DATA, "lab_lidar.poly"), clearance=0.05)


def test_the_map_index_is_built_once_and_described():
    loc = fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"))
    first = loc.map_index()
    assert first["levels"] == (3, 4) and first["bytes"] > 0 and first["build_ms"] > 0
    assert loc.map_index() == first  # built once: the same figures, no second build
    truth = (0.8825, 0.3716, -1.5744)
    assert holds(loc.localize(readings(fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly")), truth),
                              resolution=128).cloud, truth)


def test_prepare_builds_the_index_and_changes_no_answer():
    grid = os.path.join(DATA, "lab_occupancy.yaml")
    loc = fdml.Localizer(grid)
    loc.prepare(resolution=128)
    info = loc.map_index()  # already built by prepare: described, not built again
    assert info == loc.map_index() and info["bytes"] > 0
    assert info["reach_bytes"] > 0 and info["reach_ms"] > 0  # and the resolution's reach table
    truth = (0.8825, 0.3716, -1.5744)
    rs = readings(fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly")), truth)
    a, b = loc.localize(rs, resolution=128), fdml.Localizer(grid).localize(rs, resolution=128)
    assert holds(a.cloud, truth) and np.array_equal(a.cloud, b.cloud)
    with pytest.raises(fdml.InvalidMeasurement, match="polish"):
        loc.prepare(resolution=128, polish=0)


def test_the_map_index_cache_is_read_back_and_a_damaged_one_rebuilt(tmp_path, capfd):
    grid = os.path.join(DATA, "lab_occupancy.yaml")
    cache = tmp_path / "lab.index"
    built = fdml.Localizer(grid).map_index(cache=cache)
    assert not built["from_cache"] and "no cache yet" in built["note"] and cache.exists()
    read = fdml.Localizer(grid).map_index(cache=str(cache))
    assert read["from_cache"] and read["note"] == "" and read["bytes"] == built["bytes"]
    data = bytearray(cache.read_bytes())
    data[len(data) // 2] ^= 0x01
    cache.write_bytes(bytes(data))
    capfd.readouterr()
    again = fdml.Localizer(grid).map_index(cache=cache)
    assert not again["from_cache"] and "damaged" in again["note"]
    assert "damaged" in capfd.readouterr().err  # the note on stderr too
    assert fdml.Localizer(grid).map_index(cache=cache)["from_cache"]


def test_occupancy_world_puts_the_faces_a_quarter_pixel_in_per_step(tmp_path):
    # A 10 x 10 room of free pixels inside a wall one pixel thick, at 0.1 m a pixel, and a pillar of
    # one pixel (x in [0.3, 0.4], y in [0.8, 0.9]) free on every side. Growth moves the room's faces a
    # quarter pixel into the wall per step; from 2/4 on it would clear the pillar whole, which keeps
    # its obstacle instead (the grid's meaning: every occupied pixel holds part of one).
    rows = ["#" * 12] + ["#" + "." * 10 + "#" for _ in range(10)] + ["#" * 12]
    rows[3] = rows[3][:3] + "#" + rows[3][4:]
    (tmp_path / "room.pgm").write_bytes(b"P5\n12 12\n255\n" + bytes(0 if c == "#" else 254 for r in rows for c in r))
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n"
                                        "occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n")
    path = str(tmp_path / "room.yaml")
    for q in range(4):
        world = fdml.Localizer(fdml.occupancy_world(path, q, 0.6, 0.6))
        assert world.predict(0.6, 0.6, 0.0) == pytest.approx(0.5 + 0.025 * q, abs=1e-9)
        assert world.predict(0.6, 0.6, -math.pi / 2) == pytest.approx(0.5 + 0.025 * q, abs=1e-9)
        assert world.predict(0.35, 0.6, math.pi / 2) == pytest.approx(0.2 + (0.025 if q == 1 else 0), abs=1e-9)
    with pytest.raises(fdml.InvalidWorkspace):
        fdml.occupancy_world(path, 4, 0.6, 0.6)
    with pytest.raises(fdml.InvalidWorkspace, match="not free"):
        fdml.occupancy_world(path, 1, 0.05, 0.05)  # a wall pixel
    with pytest.raises(fdml.IoError):
        fdml.occupancy_world(str(tmp_path / "none.yaml"), 1, 0.6, 0.6)


def test_suggest_ranks_motions_that_tell_the_components_apart():
    ws = fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly"))
    loc = fdml.Localizer(ws)
    truth = (0.8825, 0.3716, -1.5744)
    ms = readings(ws, truth, k=2)
    r = loc.localize(ms, resolution=96)
    assert r.status == "ambiguous"
    s = loc.suggest(r, ms, top=5)
    assert len(s["suggestions"]) == 5 and s["separable"]
    scores = [g["expected_components"] for g in s["suggestions"]]
    # Ranked by hundredths of a component (finer differences are the sampling's noise).
    hundredths = [round(100 * c) for c in scores]
    assert hundredths == sorted(hundredths) and 1.0 <= scores[0] < r.components
    for g in s["suggestions"]:
        assert g["predicted"].shape == (len(s["considered"]), 3)
        assert (g["predicted"][:, 1] <= g["predicted"][:, 2]).all()
        assert tuple(g["motion"]) not in [(0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 4)]
    # Taking the top suggestion keeps the truth among the estimates' components and narrows them.
    dx, dy, dth = s["suggestions"][0]["motion"]
    more = np.vstack([ms, [dx, dy, dth, loc.predict(*truth, dx, dy, dth)]])
    assert loc.localize(more, resolution=96).components < r.components
    only = loc.suggest(r, ms, candidates=np.array([[0.0, 0.0, 0.0]]))
    assert only["suggestions"] == [] and only["inseparable"] == [] and not only["separable"]
    assert "no candidate" in only["message"] and "message" not in s
    with pytest.raises(fdml.InvalidMeasurement, match=r"\(c, 3\)"):
        loc.suggest(r, ms, candidates=np.zeros((2, 2)))
    with pytest.raises(fdml.InvalidMeasurement, match="non-finite"):
        loc.suggest(r, ms, candidates=np.array([[math.nan, 0.0, 0.0]]))
    with pytest.raises(fdml.InvalidMeasurement, match="max_hypotheses"):
        loc.suggest(r, ms, max_hypotheses=0)
    assert loc.suggest(r, ms, max_hypotheses=20)["suggestions"]
    other = fdml.Localizer(fdml.Workspace.load(os.path.join(DATA, "square_room_2m.poly")))
    with pytest.raises(fdml.InvalidMeasurement, match="another map"):
        other.suggest(r, ms)


def test_rays_that_are_not_finite_are_refused_not_traced():
    ws = fdml.Workspace.load(os.path.join(DATA, "square_room_2m.poly"))
    loc = fdml.Localizer(ws)
    assert loc.predict(0.5, 1.0, 0.0) == pytest.approx(1.5)
    for pose in [(math.nan, 1.0, 0.0), (0.5, 1.0, math.nan), (0.5, 1.0, math.inf)]:
        assert math.isnan(loc.predict(*pose))
        with pytest.raises(ValueError, match="finite"):
            ws.h(*pose)


def test_session_composes_odometry_and_mounting_and_returns_the_base():
    a, b = (1.0, 2.0, 0.5), (-0.3, 0.7, -2.0)
    assert fdml.between(a, fdml.compose(a, b)) == pytest.approx(b)
    assert fdml.compose(a, fdml.inverse(a)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    loc = fdml.Localizer(fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly")))
    mounting, odom_frame = (0.1, -0.05, 0.3), (30.0, -12.0, 1.0)  # base -> sensor; map -> odom
    base0 = (0.8825, 0.3716, -1.5744)
    session = fdml.Session(loc, mounting=mounting)
    for i in range(6):
        base = fdml.compose(base0, (0.0, 0.0, i * math.pi / 4))
        sensor = fdml.compose(base, mounting)
        session.add(fdml.compose(odom_frame, base), loc.predict(*sensor), tolerance=1e-3)
    assert len(session) == 6 and session.measurements.shape == (6, 4)
    result, hyp = session.localize(resolution=128)
    assert hyp["poses"].shape == (result.components, 3) and hyp["covariances"].shape == (result.components, 3, 3)
    held = [b[0] <= base[0] <= b[1] and b[2] <= base[1] <= b[3] for b in hyp["boxes"]]
    assert any(held), "the base's true pose is in no hypothesis' box"
    with pytest.raises(fdml.InvalidMeasurement, match="range"):
        session.add((0.0, 0.0, 0.0), -1.0)


def test_session_takes_the_beams_of_one_scan():
    loc = fdml.Localizer(fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly")))
    mounting, base = (0.1, -0.05, 0.3), (0.8825, 0.3716, -1.5744)
    sensor = fdml.compose(base, mounting)
    session = fdml.Session(loc, mounting=mounting)
    angles = [-math.pi + i * math.pi / 4 for i in range(8)]
    for a in angles:
        session.add((5.0, 5.0, 1.0), loc.predict(*fdml.compose(sensor, (0.0, 0.0, a))), tolerance=1e-3, beam_angle=a)
    # Motions from the first beam's pose: turns by the beams' angles, no move.
    m = session.measurements
    assert all(abs(math.remainder(t - (a - angles[0]), 2 * math.pi)) < 1e-12 for t, a in zip(m[:, 2], angles))
    assert np.abs(m[:, :2]).max() < 1e-9
    result, hyp = session.localize(resolution=128)
    held = [b[0] <= base[0] <= b[1] and b[2] <= base[1] <= b[3] for b in hyp["boxes"]]
    assert any(held), "the base's true pose is in no hypothesis' box"
    # A beam that a person blocked: one outlier allowed keeps the base.
    session.add((5.0, 5.0, 1.0), 0.05, tolerance=1e-3, beam_angle=0.1)
    result, hyp = session.localize(resolution=128, max_outliers=1)
    held = [b[0] <= base[0] <= b[1] and b[2] <= base[1] <= b[3] for b in hyp["boxes"]]
    assert any(held), "one outlier allowed, the base's true pose is in no hypothesis' box"


def test_one_box_order_every_format_and_arrays_out():
    ws = fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly"))
    xmin, xmax, ymin, ymax = ws.bbox
    assert xmin < xmax and ymin < ymax and all(xmin <= x <= xmax for x in ws.rings[0][:, 0])
    grid = fdml.Workspace.load(os.path.join(DATA, "lab_occupancy.yaml"))  # its nominal polygon
    assert grid.area > 0.5 * ws.area
    truth = (0.8825, 0.3716, -1.5744)
    loc = fdml.Localizer(os.path.join(DATA, "lab_occupancy.yaml"))
    assert loc.bbox != loc.workspace.bbox  # the grid spans W+, wider than the nominal walls
    n = 64
    r = loc.localize(readings(ws, truth), resolution=n)
    assert isinstance(r.voxels, np.ndarray) and r.voxels.shape == (r.estimates.shape[0],)
    assert r.voxels.sum() == r.cloud.shape[0]
    # The cloud's voxels are cells of the localizer's grid.
    bx0, bx1, by0, by1 = loc.bbox
    i = (r.cloud[:, 0] - bx0) / ((bx1 - bx0) / n)
    j = (r.cloud[:, 2] - by0) / ((by1 - by0) / n)
    assert np.allclose(i, np.round(i), atol=1e-6) and np.allclose(j, np.round(j), atol=1e-6)
    assert holds(r.cloud, truth)
