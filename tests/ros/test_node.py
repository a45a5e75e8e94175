"""fdml_node against a real roscore on the loopback (its own port): a map published as AMCL's
map_server does (latched nav_msgs/OccupancyGrid), a laser mounted off the base's axis (tf), scans
from the lab polygon; the service's PoseArray must hold the true base pose."""
import math
import os
import socket
import subprocess
import sys
import time

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "examples", "ros"))
from depot_turning import TurningRobot, occupancy_grid, yaw  # noqa: E402  (the shipped script's helpers)

NODE = os.environ["FDML_NODE"]
DATA = os.environ["FDML_MAPS"]
MOUNT = (0.1, 0.04, -0.4)  # base_link -> laser


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    home = str(tmp_path_factory.mktemp("ros_home"))
    port = free_port()
    os.environ.update(ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_HOSTNAME="127.0.0.1", ROS_IP="127.0.0.1",
                      ROS_HOME=home, ROS_LOG_DIR=home)
    core = subprocess.Popen(["roscore", "-p", str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import rosgraph
    deadline = time.time() + 60
    while not rosgraph.Master("/fdml_test").is_online():
        assert core.poll() is None and time.time() < deadline, "roscore did not start"
        time.sleep(0.2)
    import rospy
    rospy.init_node("fdml_test", anonymous=True, disable_signals=True)
    yield rospy
    rospy.signal_shutdown("done")
    core.terminate()
    core.wait(timeout=30)


def start_node(name, params):
    args = [NODE, "__name:=" + name] + ["_%s:=%s" % kv for kv in params.items()]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(proc):
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def World(rospy, base0, turn_rate=0.0, sweep=0.1):
    """The lab's scans from a laser mounted off the base's axis (MOUNT), 360 beams swept over `sweep` s,
    odom offset."""
    import fdml
    lab = fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly"))
    return TurningRobot(rospy, fdml, lab, base0, turn_rate, odom_frame=(2.0, -1.0, 0.7), mount=MOUNT, beams=360,
                        sweep=sweep)


def wait_for(pred, seconds, what):
    deadline = time.time() + seconds
    while not pred():
        assert time.time() < deadline, "timed out waiting for " + what
        time.sleep(0.1)


def latest(rospy, topic, cls):
    box = {}
    sub = rospy.Subscriber(topic, cls, lambda m: box.__setitem__("m", m))
    return box, sub


def near(pose, truth, xy=0.1, theta=0.1):
    d = math.atan2(math.sin(yaw(pose.orientation) - truth[2]), math.cos(yaw(pose.orientation) - truth[2]))
    return math.hypot(pose.position.x - truth[0], pose.position.y - truth[1]) <= xy and abs(d) <= theta


def in_box(truth, row):
    """Whether the pose lies in a ~hypothesis_boxes row (θ max may pass π)."""
    x0, x1, y0, y1, t0, t1 = row
    dt = (truth[2] - t0) % (2 * math.pi)
    return x0 <= truth[0] <= x1 and y0 <= truth[1] <= y1 and dt <= t1 - t0


def rows(boxes):
    assert boxes.layout.dim[1].size == 6 and len(boxes.data) == 6 * boxes.layout.dim[0].size
    return [boxes.data[6 * i:6 * i + 6] for i in range(boxes.layout.dim[0].size)]


def compact(poses):
    return [(round(p.position.x, 3), round(p.position.y, 3), round(yaw(p.orientation), 3)) for p in poses]


def call(rospy, name):
    from std_srvs.srv import Trigger
    rospy.wait_for_service(name, timeout=30)
    return rospy.ServiceProxy(name, Trigger)()


def give_map(rospy, status):
    """Publishes the lab grid as map_server does and waits until the node has read it."""
    from nav_msgs.msg import OccupancyGrid
    map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
    map_pub.publish(occupancy_grid(os.path.join(DATA, "lab_occupancy.yaml")))
    wait_for(lambda: "m" in status and status["m"].data.startswith("map "), 60, "the map to be read")


def localize_in(rospy, world, node, hyps):
    """Calls the node's service while `world` publishes; its reply and the ~hypotheses it sent."""
    try:
        r = call(rospy, "/%s/global_localization" % node)
    finally:
        world.stop()
    assert r.success, r.message
    wait_for(lambda: "m" in hyps, 10, "~hypotheses")
    return r, hyps["m"]


def test_one_scan_gives_hypotheses_that_hold_the_truth_and_an_initialpose(ros):
    from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
    from std_msgs.msg import String
    rospy = ros
    truth = (0.8825, 0.3716, -1.5744)
    node = start_node("fdml_scan", {"beams": 12, "resolution": 128, "tolerance": 0.02, "collect_timeout": 20})
    try:
        status, _s = latest(rospy, "/fdml_scan/status", String)
        hyps, _h = latest(rospy, "/fdml_scan/hypotheses", PoseArray)
        init, _i = latest(rospy, "/initialpose", PoseWithCovarianceStamped)
        # Before any map, the service says so.
        r = call(rospy, "/fdml_scan/global_localization")
        assert not r.success and "map" in r.message
        give_map(rospy, status)
        r, answer = localize_in(rospy, World(rospy, truth), "fdml_scan", hyps)
        poses = answer.poses
        assert answer.header.frame_id == "map" and len(poses) >= 1
        assert any(near(p, truth) for p in poses), (r.message, compact(poses))
        # Twelve beams of one noise-free scan tell this pose apart: AMCL gets its initial pose.
        assert r.message.startswith("unique"), r.message
        wait_for(lambda: "m" in init, 10, "initialpose")
        assert init["m"].header.frame_id == "map" and near(init["m"].pose.pose, truth)
        c = init["m"].pose.covariance
        assert c[0] > 0 and c[7] > 0 and c[35] > 0 and c[14] == 0
    finally:
        stop(node)


def test_the_map_index_cache_is_saved_then_read_on_the_next_start(ros, tmp_path):
    from std_msgs.msg import String
    rospy = ros
    cache = str(tmp_path / "lab.index")
    said = []
    for run in range(2):
        node = start_node("fdml_cache%d" % run, {"resolution": 64, "map_index_cache": cache})
        try:
            status, _s = latest(rospy, "/fdml_cache%d/status" % run, String)
            give_map(rospy, status)
            said.append(status["m"].data)
        finally:
            stop(node)
    assert "built" in said[0] and "saved it there" in said[0] and os.path.exists(cache), said[0]
    assert "read from its cache" in said[1], said[1]


def test_turning_in_place_collects_one_beam_per_turn_step(ros):
    from geometry_msgs.msg import PoseArray
    from std_msgs.msg import Float64MultiArray, String
    rospy = ros
    base0 = (0.5, 1.0, 0.4)
    node = start_node("fdml_turn", {"mode": "turn", "beams": 8, "turn_step": 0.6, "resolution": 128,
                                    "tolerance": 0.01, "collect_timeout": 30, "publish_initialpose": False})
    try:
        status, _s = latest(rospy, "/fdml_turn/status", String)
        hyps, _h = latest(rospy, "/fdml_turn/hypotheses", PoseArray)
        boxes, _b = latest(rospy, "/fdml_turn/hypothesis_boxes", Float64MultiArray)
        give_map(rospy, status)
        world = World(rospy, base0, turn_rate=0.8)
        r, answer = localize_in(rospy, world, "fdml_turn", hyps)
        truth = world.base_at(answer.header.stamp.to_sec())  # the base at the last reading
        # The estimate is the least-squares pose on the grid's nominal map, not on the polygon the
        # readings came from; which scans a turn keeps depends on timing (a loaded machine keeps
        # others), and on one such set the estimate sat 0.154 rad off. The certified box is checked
        # below.
        assert any(near(p, truth, 0.2, 0.25) for p in answer.poses), (r.message, truth, compact(answer.poses))
        assert not any(near(p, base0, 0.2, 0.25) for p in answer.poses)
        # Each hypothesis has its certified box, in the same order, and one holds the truth.
        wait_for(lambda: "m" in boxes, 10, "~hypothesis_boxes")
        box_rows = rows(boxes["m"])
        assert len(box_rows) == len(answer.poses)
        assert all(in_box((p.position.x, p.position.y, yaw(p.orientation)), b) for p, b in zip(answer.poses, box_rows))
        assert any(in_box(truth, b) for b in box_rows), (r.message, truth, box_rows)
    finally:
        stop(node)


def test_a_scan_swept_while_the_base_turns_takes_each_beams_own_odometry(ros):
    # At 3 rad/s a sweep of 0.1 s turns the base by 0.3 rad between the first beam and the last: read
    # with the odometry of the scan's stamp, the late beams point that far off, and the truth leaves
    # the certified box (it did in 3 of 3 runs with time_increment ignored).
    from geometry_msgs.msg import PoseArray
    from std_msgs.msg import Float64MultiArray, String
    rospy = ros
    node = start_node("fdml_sweep", {"beams": 12, "resolution": 128, "tolerance": 0.02, "collect_timeout": 20,
                                     "publish_initialpose": False})
    try:
        status, _s = latest(rospy, "/fdml_sweep/status", String)
        hyps, _h = latest(rospy, "/fdml_sweep/hypotheses", PoseArray)
        boxes, _b = latest(rospy, "/fdml_sweep/hypothesis_boxes", Float64MultiArray)
        give_map(rospy, status)
        world = World(rospy, (0.8825, 0.3716, -1.5744), turn_rate=3.0, sweep=0.1)
        r, answer = localize_in(rospy, world, "fdml_sweep", hyps)
        truth = world.base_at(answer.header.stamp.to_sec())  # the base at the scan's last beam taken
        wait_for(lambda: "m" in boxes, 10, "~hypothesis_boxes")
        assert any(in_box(truth, b) for b in rows(boxes["m"])), (r.message, truth, rows(boxes["m"]))
    finally:
        stop(node)


def test_scans_without_their_transforms_fail_the_call_with_a_reason(ros):
    import threading
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import String
    rospy = ros
    node = start_node("fdml_notf", {"beams": 6, "resolution": 64, "collect_timeout": 3})
    try:
        status, _s = latest(rospy, "/fdml_notf/status", String)
        give_map(rospy, status)
        scans = rospy.Publisher("/scan", LaserScan, queue_size=5)
        running = [True]

        def publish():  # a laser frame that no transform names
            while running[0]:
                s = LaserScan()
                s.header.stamp, s.header.frame_id = rospy.Time.now(), "nowhere"
                s.angle_min, s.angle_increment, s.range_min, s.range_max = -math.pi, math.pi / 180, 0.05, 30.0
                s.ranges = [1.0] * 360
                scans.publish(s)
                time.sleep(0.05)

        t = threading.Thread(target=publish, daemon=True)
        t.start()
        try:
            r = call(rospy, "/fdml_notf/global_localization")
        finally:
            running[0] = False
            t.join()
        assert not r.success and "timed out" in r.message and "tf" in r.message, r.message
        wait_for(lambda: "m" in status and "timed out" in status["m"].data, 10, "the reason on ~status")
    finally:
        out = stop(node)
    assert "no transform" in out


def test_the_launch_file_starts_the_node_with_its_parameters(ros, tmp_path):
    rospy = ros
    pkg = tmp_path / "fdml"
    pkg.mkdir()
    (pkg / "package.xml").write_text(open(os.environ["FDML_PACKAGE_XML"]).read())
    os.symlink(os.path.abspath(NODE), str(pkg / "fdml_node"))
    env = dict(os.environ, ROS_PACKAGE_PATH=str(tmp_path))
    launch = subprocess.Popen(["roslaunch", os.environ["FDML_LAUNCH"], "beams:=9", "unknown:=obstacle", "turn_step:=0.6"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        rospy.wait_for_service("/fdml_node/global_localization", timeout=60)
        assert rospy.get_param("/fdml_node/beams") == 9
        assert rospy.get_param("/fdml_node/unknown") == "obstacle"
        assert rospy.get_param("/fdml_node/turn_step") == 0.6
        assert rospy.get_param("/fdml_node/resolution") == 256
    finally:
        launch.send_signal(2)
        try:
            launch.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            launch.kill()
            launch.communicate()
