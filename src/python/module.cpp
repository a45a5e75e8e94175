// Python bindings (adapters only): Workspace, readings as arrays, localize() and suggest() with the
// GIL released.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "fdml/fdml.hpp"

namespace py = pybind11;

namespace {

fdml::Workspace workspace_from_rings(const std::vector<py::array_t<double, py::array::c_style | py::array::forcecast>>& rings,
                                     const std::string& name) {
  std::vector<fdml::Ring> rs;
  for (const auto& a : rings) {
    if (a.ndim() != 2 || a.shape(1) != 2) throw fdml::InvalidWorkspace(name + ": each ring must be an (N, 2) array");
    fdml::Ring r;
    auto v = a.unchecked<2>();
    for (py::ssize_t i = 0; i < v.shape(0); ++i) r.push_back({v(i, 0), v(i, 1)});
    rs.push_back(std::move(r));
  }
  fdml::RingSource src;
  src.file = name;
  fdml::Workspace w = fdml::Workspace::from_rings(std::move(rs), src);
  w.set_name(name);
  return w;
}

std::vector<fdml::Measurement> readings_from(const py::object& obj) {
  std::vector<fdml::Measurement> out;
  if (py::isinstance<py::array>(obj) || py::isinstance<py::list>(obj) || py::isinstance<py::tuple>(obj)) {
    bool objects = false;
    if (!py::isinstance<py::array>(obj)) {
      const py::sequence seq = obj.cast<py::sequence>();
      objects = py::len(seq) > 0 && py::isinstance<fdml::Measurement>(seq[0]);
    }
    if (objects) {
      for (const py::handle h : obj) out.push_back(h.cast<fdml::Measurement>());
      return out;
    }
    const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
    if (!a || a.ndim() != 2 || a.shape(1) != 4)
      throw fdml::InvalidMeasurement("measurements: expected a (k, 4) array of [dx, dy, dtheta, distance]");
    auto v = a.unchecked<2>();
    for (py::ssize_t i = 0; i < v.shape(0); ++i) {
      fdml::Measurement m;
      m.motion = {v(i, 0), v(i, 1), v(i, 2)};
      m.distance = v(i, 3);
      out.push_back(m);
    }
    return out;
  }
  throw fdml::InvalidMeasurement("measurements: expected a (k, 4) array or a list of Measurement");
}

struct PyResult {
  fdml::Result r;
  fdml::BBox2 box;
};

fdml::Workspace load_workspace(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".yaml" || ext == ".yml") return fdml::load_map_interval(path).nominal();
  return fdml::load_map(path);
}

PyResult run_localize(const fdml::Localizer& L, const py::object& measurements, const fdml::LocalizeOptions& o) {
  const std::vector<fdml::Measurement> rs = readings_from(measurements);
  PyResult out;
  {
    py::gil_scoped_release release;
    out.r = L.localize(rs, o);
  }
  out.box = L.map().outer().bbox();  // the grid spans W⁺ (Localizer::localize)
  return out;
}

py::dict run_suggest(const fdml::Localizer& L, const PyResult& p, const py::object& measurements, const py::object& candidates,
                     double tolerance, int top, int max_hypotheses) {
  const fdml::BBox2 box = L.map().outer().bbox();
  if (p.box.xmin != box.xmin || p.box.xmax != box.xmax || p.box.ymin != box.ymin || p.box.ymax != box.ymax)
    throw fdml::InvalidMeasurement("suggest: the result comes from another map");
  fdml::SuggestOptions so;
  so.tolerance = tolerance;
  so.max_hypotheses = max_hypotheses;
  so.measured = readings_from(measurements);
  std::vector<fdml::Motion<double>> cands;
  if (candidates.is_none()) {
    cands = fdml::default_candidates();
  } else {
    const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(candidates);
    if (!a || a.ndim() != 2 || a.shape(1) != 3)
      throw fdml::InvalidMeasurement("suggest: candidates must be a (c, 3) array of [dx, dy, dtheta]");
    auto v = a.unchecked<2>();
    for (py::ssize_t i = 0; i < v.shape(0); ++i) cands.push_back({v(i, 0), v(i, 1), v(i, 2)});
  }
  fdml::SuggestResult sr;
  {
    py::gil_scoped_release release;
    sr = L.suggest_next(p.r, cands, so);
  }
  py::list ranked;
  for (std::size_t i = 0; i < sr.ranked.size() && static_cast<int>(i) < top; ++i) {
    const fdml::Suggestion& g = sr.ranked[i];
    py::array_t<double> pred({static_cast<py::ssize_t>(g.predicted.size()), py::ssize_t{3}});
    auto v = pred.mutable_unchecked<2>();
    for (std::size_t c = 0; c < g.predicted.size(); ++c)
      for (int k = 0; k < 3; ++k) v(c, k) = g.predicted[c][k];
    py::dict d;
    d["motion"] = py::make_tuple(g.motion.dx, g.motion.dy, g.motion.dtheta);
    d["expected_components"] = g.expected_components;
    d["entropy_bits"] = g.entropy_bits;
    d["groups"] = g.groups;
    d["predicted"] = pred;
    ranked.append(d);
  }
  py::dict out;
  out["suggestions"] = ranked;
  out["considered"] = sr.components;
  out["separable"] = sr.separable;
  out["inseparable"] = sr.inseparable;
  out["time_ms"] = sr.time_ms;
  if (!sr.message.empty()) out["message"] = sr.message;
  return out;
}

}  // namespace

PYBIND11_MODULE(fdml, m) {
  m.doc() =
      "Certified robot localization from a few distance measurements. Units: metres and radians (REP-103); "
      "every box lists its axes in turn: (xmin, xmax, ymin, ymax[, thetamin, thetamax]); arrays are numpy arrays.";
  m.attr("__version__") = fdml::version_string;

  auto base = py::register_exception<fdml::Error>(m, "Error", PyExc_RuntimeError);
  py::register_exception<fdml::InvalidWorkspace>(m, "InvalidWorkspace", base.ptr());
  py::register_exception<fdml::InvalidMeasurement>(m, "InvalidMeasurement", base.ptr());
  py::register_exception<fdml::IoError>(m, "IoError", base.ptr());
  py::register_exception<fdml::ResourceLimit>(m, "ResourceLimit", base.ptr());

  py::class_<fdml::Workspace>(m, "Workspace", "A validated polygon with holes")
      .def_static("load", &load_workspace, py::arg("path"),
                  "Reads a .poly or .wkt file, or a map_server .yaml as its nominal polygon (walls in the middle of "
                  "their pixels: for drawing and simulating; Localizer(path) reads a grid with map_server's meaning)")
      .def_static("from_rings", &workspace_from_rings, py::arg("rings"), py::arg("name") = "<array>",
                  "Outer ring first, then holes: a list of (N, 2) arrays")
      .def_property_readonly("bbox", [](const fdml::Workspace& w) {
        const fdml::BBox2 b = w.bbox();
        return py::make_tuple(b.xmin, b.xmax, b.ymin, b.ymax);
      }, "(xmin, xmax, ymin, ymax): every box in fdml lists its axes' intervals in turn")
      .def_property_readonly("area", &fdml::Workspace::area)
      .def_property_readonly("rings", [](const fdml::Workspace& w) {
        py::list out;
        for (const fdml::Ring& r : w.rings()) {
          py::array_t<double> a({static_cast<py::ssize_t>(r.size()), py::ssize_t{2}});
          auto v = a.mutable_unchecked<2>();
          for (std::size_t i = 0; i < r.size(); ++i) {
            v(i, 0) = r[i].x;
            v(i, 1) = r[i].y;
          }
          out.append(a);
        }
        return out;
      })
      .def("contains", [](const fdml::Workspace& w, double x, double y) { return w.locate({x, y}) != fdml::Location::Outside; })
      .def("h", [](const fdml::Workspace& w, double x, double y, double theta) {
        if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(theta))
          throw py::value_error("h: x, y and theta must be finite");
        return fdml::RayShooter(w).h(x, y, theta);
      }, "Ray length h(x, y, theta) (builds a ray-shooting index per call; use Localizer.predict for many)");

  m.def("occupancy_world", [](const std::string& path, int quarters, double x, double y) {
    if (!std::isfinite(x) || !std::isfinite(y)) throw py::value_error("occupancy_world: x and y must be finite");
    return fdml::occupancy_world(fdml::read_occupancy_yaml(path), quarters, {x, y});
  }, py::arg("path"), py::arg("quarters"), py::arg("x"), py::arg("y"),
  "A world that a map_server .yaml grid's meaning allows, for simulating a robot on the grid: its free pixels "
  "grown by quarters/4 pixel (0 to 3) into the occupied ones, no occupied pixel cleared whole, unknown pixels "
  "as obstacles; the part holding the free point (x, y). Simulate on it rather than on Workspace.load(yaml), "
  "whose walls lie mid-pixel whatever the grid");

  py::class_<fdml::Measurement>(m, "Measurement")
      .def(py::init([](double dx, double dy, double dtheta, py::object distance, py::object tolerance, py::object max_range) {
             fdml::Measurement r;
             r.motion = {dx, dy, dtheta};
             r.distance = distance.is_none() ? std::numeric_limits<double>::quiet_NaN() : distance.cast<double>();
             if (!tolerance.is_none()) r.tolerance = tolerance.cast<double>();
             if (!max_range.is_none()) r.max_range = max_range.cast<double>();
             return r;
           }),
           py::arg("dx") = 0.0, py::arg("dy") = 0.0, py::arg("dtheta") = 0.0, py::arg("distance") = py::none(),
           py::arg("tolerance") = py::none(), py::arg("max_range") = py::none())
      .def_property_readonly("motion", [](const fdml::Measurement& r) { return py::make_tuple(r.motion.dx, r.motion.dy, r.motion.dtheta); })
      .def_readonly("distance", &fdml::Measurement::distance);

  py::class_<PyResult>(m, "Result")
      .def_property_readonly("status", [](const PyResult& p) { return std::string(fdml::to_string(p.r.status)); })
      .def_property_readonly("mode", [](const PyResult& p) { return std::string(fdml::to_string(p.r.mode)); })
      .def_property_readonly("resolution", [](const PyResult& p) { return p.r.resolution; })
      .def_property_readonly("components", [](const PyResult& p) { return p.r.components; })
      .def_property_readonly("message", [](const PyResult& p) { return p.r.message; })
      .def_property_readonly("positions", [](const PyResult& p) { return p.r.positions; },
                             "where the answer assumes the robot stands (it certifies poses there only)")
      .def_property_readonly("estimates", [](const PyResult& p) {
        py::array_t<double> a({static_cast<py::ssize_t>(p.r.estimates.size()), py::ssize_t{3}});
        auto v = a.mutable_unchecked<2>();
        for (std::size_t i = 0; i < p.r.estimates.size(); ++i) {
          v(i, 0) = p.r.estimates[i].pose.x;
          v(i, 1) = p.r.estimates[i].pose.y;
          v(i, 2) = p.r.estimates[i].pose.theta;
        }
        return a;
      }, "(m, 3) array of x, y, theta, best first")
      .def_property_readonly("losses", [](const PyResult& p) {
        py::array_t<double> a(static_cast<py::ssize_t>(p.r.estimates.size()));
        auto v = a.mutable_unchecked<1>();
        for (std::size_t i = 0; i < p.r.estimates.size(); ++i) v(i) = p.r.estimates[i].loss;
        return a;
      })
      .def_property_readonly("voxels", [](const PyResult& p) {
        py::array_t<std::int64_t> a(static_cast<py::ssize_t>(p.r.estimates.size()));
        auto v = a.mutable_unchecked<1>();
        for (std::size_t i = 0; i < p.r.estimates.size(); ++i) v(i) = static_cast<std::int64_t>(p.r.estimates[i].voxels);
        return a;
      }, "(m,) voxels of each estimate's component")
      .def_property_readonly("boxes", [](const PyResult& p) {
        py::array_t<double> a({static_cast<py::ssize_t>(p.r.estimates.size()), py::ssize_t{6}});
        auto v = a.mutable_unchecked<2>();
        for (std::size_t i = 0; i < p.r.estimates.size(); ++i)
          for (int c = 0; c < 6; ++c) v(i, c) = p.r.estimates[i].box[c];
        return a;
      }, "(m, 6) certified boxes: xmin, xmax, ymin, ymax, thetamin, thetamax")
      .def_property_readonly("cloud", [](const PyResult& p) {
        const auto& keys = p.r.cloud.keys();
        py::array_t<double> a({static_cast<py::ssize_t>(keys.size()), py::ssize_t{6}});
        auto v = a.mutable_unchecked<2>();
        for (std::size_t i = 0; i < keys.size(); ++i) {
          const fdml::VoxelIndex x = fdml::VoxelCloud::index_of(keys[i]);
          const auto b = fdml::voxel_bounds(p.box, p.r.resolution, x.i, x.j, x.k);
          for (int c = 0; c < 6; ++c) v(i, c) = b[c];
        }
        return a;
      }, "(N, 6) voxel bounds: xmin, xmax, ymin, ymax, thetamin, thetamax")
      .def_property_readonly("timing_ms", [](const PyResult& p) { return p.r.timing.total_ms; })
      .def_property_readonly("timings_ms", [](const PyResult& p) {
        const fdml::Timing& t = p.r.timing;
        py::dict d;
        d["setup"] = t.setup_ms;
        d["classify"] = t.classify_ms;
        d["polish"] = t.polish_ms;
        d["components"] = t.components_ms;
        d["estimates"] = t.estimates_ms;
        d["total"] = t.total_ms;
        return d;
      }, "milliseconds per phase, as the command line's timing_ms: setup, classify, polish, components, estimates, total")
      .def("__repr__", [](const PyResult& p) {
        return "<fdml.Result " + std::string(fdml::to_string(p.r.status)) + ", " + std::to_string(p.r.components) +
               " component(s), " + std::to_string(p.r.cloud.size()) + " voxels>";
      });

  py::class_<fdml::Localizer>(m, "Localizer", "Preprocesses a workspace once, then answers many queries")
      .def(py::init<fdml::Workspace>(), py::arg("workspace"))
      .def(py::init([](const std::string& path, double map_tolerance, const py::object& map_seed,
                       const std::string& unknown, const std::string& thin_walls, double clearance) {
             fdml::MapOptions mo;
             mo.tolerance = map_tolerance;
             mo.unknown = fdml::parse_unknown_pixels(unknown);
             mo.thin_walls = fdml::parse_thin_walls(thin_walls);
             mo.clearance = clearance;
             if (!map_seed.is_none()) {
               const auto xy = map_seed.cast<std::pair<double, double>>();
               mo.seed = fdml::Point2{xy.first, xy.second};
             }
             return fdml::Localizer(fdml::load_map_interval(path, mo));
           }),
           py::arg("path"), py::arg("map_tolerance") = 0.0, py::arg("map_seed") = py::none(),
           py::arg("unknown") = "may-be-free", py::arg("thin_walls") = "may-have-gaps",
           py::arg("clearance") = 0.0,
           "From a map file (.poly, .wkt, or a map_server .yaml read with map_server's meaning, as the command "
           "line does); map_tolerance: walls may be off by this much; map_seed: (x, y) of a free point whose "
           "region holds the robot (occupancy grids; default: the largest free region); unknown: what unknown "
           "pixels may hold, 'may-be-free' (map_server's meaning) or 'obstacle' (AMCL's convention); "
           "thin_walls: 'may-have-gaps' (map_server's meaning) or 'solid' (a straight run of occupied pixels is "
           "one continuous obstacle); clearance: metres the sensor keeps from every obstacle (a round robot's "
           "radius less the sensor's offset from its centre; occupancy grids)")
      .def_property_readonly("positions", [](const fdml::Localizer& L) { return L.map().positions_note(); },
                             "where the answers assume the robot stands")
      .def_property_readonly("exact_map", [](const fdml::Localizer& L) { return L.map().exact(); })
      .def("map_index", [](const fdml::Localizer& L, const py::object& cache) {
        fdml::MapIndexInfo mi;
        const std::string path = cache.is_none() ? std::string() : py::str(cache).cast<std::string>();
        {
          py::gil_scoped_release release;
          mi = L.map_index(path);
        }
        if (!mi.note.empty()) py::print("map index:", mi.note, py::arg("file") = py::module_::import("sys").attr("stderr"));
        py::dict d;
        d["build_ms"] = mi.build_ms;
        d["bytes"] = mi.bytes;
        d["levels"] = py::make_tuple(mi.first_level, mi.last_level);
        d["from_cache"] = mi.from_cache;
        d["note"] = mi.note;
        d["reach_ms"] = mi.reach_ms;
        d["reach_bytes"] = mi.reach_bytes;
        return d;
      }, py::arg("cache") = py::none(),
      "builds the map's index of edge lists now if no query has (a robot may at start-up), and describes it: "
      "{'build_ms', 'bytes', 'levels', 'from_cache', 'note', 'reach_ms', 'reach_bytes'} (the last two: the "
      "reach tables that queries and prepare() have built so far, one per resolution). cache: a file (str or path) to read the index "
      "from, or to save it to when the file does not hold this map's (another map, map options or fdml "
      "version, or damaged); the note, also printed on stderr, says why it was rebuilt")
      .def("prepare",
           [](const fdml::Localizer& L, int resolution, const std::string& mode, int subdivision, int polish) {
             fdml::LocalizeOptions o;
             o.resolution = resolution;
             o.mode = fdml::parse_mode(mode);
             o.subdivision = subdivision;
             o.polish = polish;
             py::gil_scoped_release release;
             L.prepare(o);
           },
           py::arg("resolution") = 200, py::arg("mode") = "certified", py::arg("subdivision") = 1,
           py::arg("polish") = fdml::LocalizeOptions{}.polish,
           "builds now what the first localize() with these options would build and keep (the map index, the "
           "cell masks at this resolution, polish's masks of the whole map), so that the first answer costs "
           "what later ones do")
      .def_property_readonly("workspace", [](const fdml::Localizer& L) { return L.workspace(); },
                             "the nominal map (the map itself when it is exact)")
      .def_property_readonly("bbox", [](const fdml::Localizer& L) {
        const fdml::BBox2 b = L.map().outer().bbox();
        return py::make_tuple(b.xmin, b.xmax, b.ymin, b.ymax);
      }, "(xmin, xmax, ymin, ymax) of the grid the cloud's voxels divide (W+ for a map known up to an interval)")
      .def("localize",
           [](const fdml::Localizer& L, const py::object& measurements, int resolution, const std::string& mode,
              double tolerance, double relative_tolerance, int max_outliers, double motion_tolerance_xy,
              double motion_tolerance_theta, double time_budget_ms, double memory_budget_mib, int subdivision, int polish) {
             fdml::LocalizeOptions o;
             o.resolution = resolution;
             o.mode = fdml::parse_mode(mode);
             o.tolerance = tolerance;
             o.relative_tolerance = relative_tolerance;
             o.max_outliers = max_outliers;
             o.motion_tolerance_xy = motion_tolerance_xy;
             o.motion_tolerance_theta = motion_tolerance_theta;
             o.time_budget_ms = time_budget_ms;
             o.memory_budget_mib = memory_budget_mib;
             o.subdivision = subdivision;
             o.polish = polish;
             return run_localize(L, measurements, o);
           },
           py::arg("measurements"), py::arg("resolution") = 200, py::arg("mode") = "certified",
           py::arg("tolerance") = 0.0, py::arg("relative_tolerance") = 0.0, py::arg("max_outliers") = 0,
           py::arg("motion_tolerance_xy") = 0.0, py::arg("motion_tolerance_theta") = 0.0,
           py::arg("time_budget_ms") = 60000.0, py::arg("memory_budget_mib") = 2048.0, py::arg("subdivision") = 1,
           py::arg("polish") = fdml::LocalizeOptions{}.polish,
           "Every pose consistent with the readings; the GIL is released while it runs. subdivision s: keep a "
           "voxel only if one of its s^3 sub-voxels fits every reading (a tighter certified cloud); polish p: "
           "the same test on p^3 sub-voxels for the voxels of small components only (1 = off)")
      .def("suggest", &run_suggest, py::arg("result"), py::arg("measurements"), py::arg("candidates") = py::none(),
           py::arg("tolerance") = 0.0, py::arg("top") = 10, py::arg("max_hypotheses") = fdml::SuggestOptions{}.max_hypotheses,
           "Ranks next motions (default: turns by k*pi/12, moves of +-0.1, +-0.25 m; or a (c, 3) array) by the "
           "expected number of components their reading leaves, as `fdml suggest` does. `measurements`: the "
           "readings that gave `result`; max_hypotheses: voxel centres shared by the components as hypotheses. Returns a dict: suggestions (motion, expected_components, entropy_bits, "
           "groups, predicted: (m, 3) reading / min / max per considered estimate), considered, separable, "
           "inseparable, time_ms, and a message when no candidate is usable")
      .def("predict", [](const fdml::Localizer& L, double x, double y, double theta, double dx, double dy, double dtheta) {
        return L.predicted_reading({x, y, theta}, {dx, dy, dtheta});
      }, py::arg("x"), py::arg("y"), py::arg("theta"), py::arg("dx") = 0.0, py::arg("dy") = 0.0, py::arg("dtheta") = 0.0,
      "h((x, y, theta) ⊕ (dx, dy, dtheta)); NaN outside the workspace or for a pose that is not finite");

  using Triple = std::tuple<double, double, double>;
  auto pose_of = [](const Triple& t) { return fdml::Pose<double>{std::get<0>(t), std::get<1>(t), std::get<2>(t)}; };
  auto triple_of = [](const fdml::Pose<double>& p) { return Triple{p.x, p.y, p.theta}; };
  m.def("compose", [=](const Triple& a, const Triple& b) { return triple_of(fdml::compose_poses(pose_of(a), pose_of(b))); },
        py::arg("a"), py::arg("b"), "SE(2) product a*b: pose b, given in a's frame, in a's parent frame");
  m.def("inverse", [=](const Triple& a) { return triple_of(fdml::inverse(pose_of(a))); }, py::arg("a"));
  m.def("between", [=](const Triple& a, const Triple& b) { return triple_of(fdml::between(pose_of(a), pose_of(b))); },
        py::arg("a"), py::arg("b"), "a^-1 * b: pose b in a's frame");

  py::class_<fdml::Session>(m, "Session",
                            "Readings with the odometry pose of the base at each and a fixed sensor mounting "
                            "(base -> sensor); localize() gives hypotheses of the base now (REP-103)")
      .def(py::init([=](const fdml::Localizer& L, const Triple& mounting) { return fdml::Session(L, pose_of(mounting)); }),
           py::arg("localizer"), py::arg("mounting") = Triple{0, 0, 0}, py::keep_alive<1, 2>())
      .def("add",
           [=](fdml::Session& s, const Triple& odom, double range, const py::object& tolerance, double max_range,
               double beam_angle) {
             s.add_beam(pose_of(odom), beam_angle, range, tolerance.is_none() ? std::nan("") : tolerance.cast<double>(),
                        max_range);
           },
           py::arg("odom"), py::arg("range"), py::arg("tolerance") = py::none(),
           py::arg("max_range") = std::numeric_limits<double>::infinity(), py::arg("beam_angle") = 0.0,
           "a reading taken with the base at odom (x, y, theta); range NaN or inf: no return; beam_angle: the "
           "beam's angle from the sensor's heading (a LaserScan's beam)")
      .def("__len__", &fdml::Session::size)
      .def("clear", &fdml::Session::clear)
      .def_property_readonly("measurements", [](const fdml::Session& s) {
        const std::vector<fdml::Measurement> ms = s.measurements();
        py::array_t<double> a({static_cast<py::ssize_t>(ms.size()), py::ssize_t{4}});
        auto v = a.mutable_unchecked<2>();
        for (std::size_t i = 0; i < ms.size(); ++i) {
          v(i, 0) = ms[i].motion.dx;
          v(i, 1) = ms[i].motion.dy;
          v(i, 2) = ms[i].motion.dtheta;
          v(i, 3) = ms[i].distance;
        }
        return a;
      }, "(k, 4) array dx, dy, dtheta, distance: motions from the sensor's pose at the first reading")
      .def("localize",
           [](const fdml::Session& s, int resolution, double tolerance, int max_outliers, double time_budget_ms,
              double memory_budget_mib) {
             fdml::LocalizeOptions o;
             o.resolution = resolution;
             o.tolerance = tolerance;
             o.max_outliers = max_outliers;
             o.time_budget_ms = time_budget_ms;
             o.memory_budget_mib = memory_budget_mib;
             fdml::SessionAnswer a;
             {
               py::gil_scoped_release release;
               a = s.localize(o);
             }
             const auto m = static_cast<py::ssize_t>(a.hypotheses.size());
             py::array_t<double> poses({m, py::ssize_t{3}}), boxes({m, py::ssize_t{6}}), cov({m, py::ssize_t{3}, py::ssize_t{3}});
             auto pv = poses.mutable_unchecked<2>();
             auto bv = boxes.mutable_unchecked<2>();
             auto cv = cov.mutable_unchecked<3>();
             for (py::ssize_t i = 0; i < m; ++i) {
               const fdml::BaseHypothesis& h = a.hypotheses[static_cast<std::size_t>(i)];
               pv(i, 0) = h.pose.x;
               pv(i, 1) = h.pose.y;
               pv(i, 2) = h.pose.theta;
               for (int c = 0; c < 6; ++c) bv(i, c) = h.box[c];
               for (int r = 0; r < 3; ++r)
                 for (int c = 0; c < 3; ++c) cv(i, r, c) = h.covariance[3 * r + c];
             }
             PyResult result{std::move(a.result), s.localizer().map().outer().bbox()};
             py::dict hyp;
             hyp["poses"] = poses;
             hyp["boxes"] = boxes;
             hyp["covariances"] = cov;
             return py::make_tuple(result, hyp);
           },
           py::arg("resolution") = 200, py::arg("tolerance") = 0.0, py::arg("max_outliers") = 0,
           py::arg("time_budget_ms") = fdml::LocalizeOptions{}.time_budget_ms,
           py::arg("memory_budget_mib") = fdml::LocalizeOptions{}.memory_budget_mib,
           "(Result of the sensor's first pose, {poses: (m, 3) base now, boxes: (m, 6), covariances: (m, 3, 3)}); "
           "the options as Localizer.localize takes them");

  m.def("localize", [](const fdml::Workspace& w, const py::object& measurements, int resolution, const std::string& mode,
                       double tolerance) {
    const fdml::Localizer L(w);
    fdml::LocalizeOptions o;
    o.resolution = resolution;
    o.mode = fdml::parse_mode(mode);
    o.tolerance = tolerance;
    return run_localize(L, measurements, o);
  }, py::arg("workspace"), py::arg("measurements"), py::arg("resolution") = 200, py::arg("mode") = "certified",
     py::arg("tolerance") = 0.0, "One-shot localize (builds a Localizer)");
}
