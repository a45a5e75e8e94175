// fdml command-line tool (DESIGN §8).
#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cli/common.hpp"
#include "fdml/version.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/geometry/scene_generator.hpp"
#include "fdml/io/map.hpp"
#include "fdml/io/render.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/localize/session.hpp"
#ifdef FDML_HAVE_ROSBAG
#include "ros/bag_reader.hpp"
#endif

namespace fdml::cli {

std::string data_dir() {
  // An override for unusual layouts; otherwise share/fdml beside the executable's bin/, which
  // the build tree mirrors (build/share/fdml) and every install prefix and the .deb hold.
  if (const char* env = std::getenv("FDML_DATA_DIR"); env && *env) return env;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::canonical("/proc/self/exe", ec);
  if (ec) return "share/fdml";
  return (exe.parent_path().parent_path() / "share" / "fdml").string();
}

std::string resolve_map(const std::string& map) {
  if (std::filesystem::exists(map)) return map;
  const std::string data = data_dir();
  static const std::pair<const char*, const char*> aliases[] = {
      {"lab", "lab_lidar.poly"},       {"lab_lidar", "lab_lidar.poly"},   {"floor-plan", "checkpoint.poly"},
      {"checkpoint", "checkpoint.poly"}, {"square-room", "square_room_2m.poly"}, {"lab-polygon", "lab.poly"}};
  for (const auto& [name, file] : aliases)
    if (map == name) return data + "/maps/" + file;
  const std::string bundled = data + "/maps/" + map + ".poly";
  if (map.find('/') == std::string::npos && std::filesystem::exists(bundled)) return bundled;
  // The bundled ROS occupancy grids: "depot", or a path under data/maps such as "ros/depot.yaml".
  const std::string grid = data + "/maps/ros/" + map + ".yaml";
  if (map.find('/') == std::string::npos && std::filesystem::exists(grid)) return grid;
  const std::string under = data + "/maps/" + map;
  if (std::filesystem::exists(under)) return under;
  if (std::filesystem::path(map).extension().empty()) {
    std::string names;
    for (const auto& [name, file] : aliases) names += std::string(name) + ", ";
    throw IoError(map + ": no such map file, and no bundled scene of that name (bundled: " + names +
                  "scene01, square_room, lab_refined4, depot, warehouse, tb3_sandbox, "
                  "aws_small_warehouse)");
  }
  return map;  // let the reader report the missing file
}

Workspace load_workspace(const std::string& map) {
  const std::string path = resolve_map(map);
  Workspace w = load_map(path);
  w.set_name(std::filesystem::path(path).stem().string());
  return w;
}

MapInterval load_map_cli(const std::string& map, double tolerance, const std::string& seed, const GridReading& grid) {
  const std::string path = resolve_map(map);
  MapOptions mo;
  mo.tolerance = tolerance;
  mo.unknown = parse_unknown_pixels(grid.unknown);
  mo.thin_walls = parse_thin_walls(grid.thin_walls);
  if (!std::isfinite(grid.clearance) || grid.clearance < 0)
    throw InvalidMeasurement("--clearance: expected a finite distance >= 0 (m), found " + std::to_string(grid.clearance));
  mo.clearance = grid.clearance;
  if (!seed.empty()) {
    std::stringstream in(seed);
    Point2 p;
    char comma = 0;
    if (!(in >> p.x >> comma >> p.y) || comma != ',' || !in.eof() || !std::isfinite(p.x) || !std::isfinite(p.y))
      throw InvalidMeasurement("--map-seed: expected x,y (two finite numbers), found '" + seed + "'");
    mo.seed = p;
  }
  const MapInterval m = load_map_interval(path, mo);
  return m.renamed(std::filesystem::path(path).stem().string());
}

Pose<double> random_pose(const Workspace& w, std::uint64_t seed, const MapInterval* map) {
  Rng rng(seed);
  const BBox2& b = w.bbox();
  for (int tries = 0; tries < 1000000; ++tries) {
    const Pose<double> q{rng.uniform(b.xmin, b.xmax), rng.uniform(b.ymin, b.ymax),
                         rng.uniform(-std::numbers::pi, std::numbers::pi)};
    if (w.locate({q.x, q.y}) == Location::Inside && (!map || map->may_stand_at({q.x, q.y}))) return q;
  }
  throw Error("random_pose: could not sample a pose inside the workspace");
}

MeasurementSet simulate_readings(const Workspace& w, const Pose<double>& truth, const std::vector<Motion<double>>& motions,
                                 double noise, double tolerance, std::uint64_t noise_seed) {
  if (w.locate({truth.x, truth.y}) != Location::Inside)
    throw InvalidMeasurement("pose (" + std::to_string(truth.x) + ", " + std::to_string(truth.y) +
                             ") is not inside the workspace");
  if (motions.empty() || motions.size() > 32)
    throw InvalidMeasurement("motions: 1 to 32 readings, found " + std::to_string(motions.size()));
  if (!(noise >= 0) || !std::isfinite(noise)) throw InvalidMeasurement("noise: must be finite and ≥ 0");
  RayShooter shooter(w);
  Rng rng(noise_seed ^ 0x5DEECE66Dull);
  MeasurementSet s;
  s.tolerance = tolerance;
  s.truth = truth;
  for (std::size_t i = 0; i < motions.size(); ++i) {
    Measurement m;
    m.motion = motions[i];
    const double step = std::hypot(m.motion.dx, m.motion.dy);
    if (step > 0) {
      const double free = shooter.shoot({truth.x, truth.y}, truth.theta + std::atan2(m.motion.dy, m.motion.dx)).distance;
      if (!(free > step))
        throw InvalidMeasurement("motions[" + std::to_string(i) + "]: the move of " + std::to_string(step) +
                                 " m meets a wall after " + std::to_string(free) + " m");
    }
    const Pose<double> sp = compose(truth, m.motion);
    const double h = shooter.shoot({sp.x, sp.y}, sp.theta).distance;
    m.distance = std::max(h + (noise > 0 ? rng.uniform(-noise, noise) : 0.0), 0.0);
    s.measurements.push_back(m);
  }
  return s;
}

MeasurementSet simulate_readings(const Workspace& w, const Pose<double>& truth, int k, double step, double noise,
                                 double tolerance, std::uint64_t noise_seed) {
  if (k < 1 || k > 32) throw InvalidMeasurement("k: must be in [1, 32]");
  if (!std::isfinite(step)) throw InvalidMeasurement("step: must be finite");
  std::vector<Motion<double>> motions;
  for (int i = 0; i < k; ++i) motions.push_back({0, 0, wrap_angle(i * step)});
  return simulate_readings(w, truth, motions, noise, tolerance, noise_seed);
}

int exit_after_parse(const CLI::App& app, const CLI::ParseError& e) {
  if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);
  std::fprintf(stderr, "fdml: %s (see --help)\n", e.what());
  return e.get_exit_code();
}

namespace {

Pose<double> parse_pose(const std::string& s, const std::string& what = "--pose") {
  std::stringstream in(s);
  Pose<double> q;
  char c1 = 0, c2 = 0;
  if (!(in >> q.x >> c1 >> q.y >> c2 >> q.theta) || c1 != ',' || c2 != ',' || !in.eof() ||
      !std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.theta))
    throw InvalidMeasurement(what + ": expected x,y,theta (three finite numbers), found '" + s + "'");
  q.theta = wrap_angle(q.theta);
  return q;
}

// Motions 'dx,dy,dtheta;dx,dy,dtheta;…' (a trailing ';' is allowed).
std::vector<Motion<double>> parse_motions(const std::string& text, const std::string& what) {
  std::vector<Motion<double>> out;
  std::stringstream all(text);
  for (std::string one; std::getline(all, one, ';');) {
    const Pose<double> g = parse_pose(one, what);
    out.push_back({g.x, g.y, g.theta});
  }
  if (out.empty()) throw InvalidMeasurement(what + ": expected at least one motion dx,dy,dtheta, found '" + text + "'");
  return out;
}

void print_result(const Result& r, const std::optional<Pose<double>>& truth, const BBox2& box) {
  std::printf("status: %s (%s mode, n = %d)\n", to_string(r.status), to_string(r.mode), r.resolution);
  if (!r.message.empty()) std::printf("note: %s\n", r.message.c_str());
  std::printf("cloud: %zu voxels in %d component(s), %llu boxes classified\n", r.cloud.size(), r.components,
              static_cast<unsigned long long>(r.boxes_classified));
  if (truth) std::printf("truth:    x = %.4f  y = %.4f  theta = %+.4f\n", truth->x, truth->y, truth->theta);
  const std::size_t show = std::min<std::size_t>(r.estimates.size(), 10);
  for (std::size_t i = 0; i < show; ++i) {
    const Estimate& e = r.estimates[i];
    std::printf("#%-3zu      x = %.4f  y = %.4f  theta = %+.4f  loss = %.3g  voxels = %zu\n", i + 1, e.pose.x,
                e.pose.y, e.pose.theta, e.loss, e.voxels);
    std::printf("          certified box: x [%.4f, %.4f]  y [%.4f, %.4f]  theta [%+.4f, %+.4f]\n", e.box[0],
                e.box[1], e.box[2], e.box[3], e.box[4], e.box[5]);
  }
  if (r.estimates.size() > show) std::printf("... %zu more estimates\n", r.estimates.size() - show);
  if (!r.estimates.empty()) {
    // The true pose lies in one component's box; for the best estimate, how far it can be.
    const Estimate& e = r.estimates[0];
    const double ex = std::max(e.pose.x - e.box[0], e.box[1] - e.pose.x);
    const double ey = std::max(e.pose.y - e.box[2], e.box[3] - e.pose.y);
    double from_lo = angle_difference(e.pose.theta, e.box[4]);
    if (from_lo < 0) from_lo += 2 * std::numbers::pi;
    const double et = std::max(from_lo, e.box[5] - e.box[4] - from_lo);
    std::printf("certified error bound of #1 (if the truth is in its component): |dx| <= %.4f m, |dy| <= %.4f m, "
                "|dtheta| <= %.4f rad\n", ex, ey, std::abs(et));
  }
  const double cw = box.width() / r.resolution, ch = box.height() / r.resolution;
  std::printf("voxel size: %.4f m x %.4f m x %.4f rad\n", cw, ch, 2 * std::numbers::pi / r.resolution);
  std::printf("time: %.1f ms (setup %.1f, classify %.1f, components %.1f, polish %.1f, estimates %.1f)\n", r.timing.total_ms,
              r.timing.setup_ms, r.timing.classify_ms, r.timing.components_ms, r.timing.polish_ms, r.timing.estimates_ms);
}

// Localizes, adds one single-reading cloud per reading (at a resolution kept small: a single
// reading's preimage is a thick surface), and writes the picture by its extension.
std::string write_picture(const Localizer& L, const MeasurementSet& set, const LocalizeOptions& o, const Result& r,
                          const std::string& out, int preimage_n) {
  RenderInput in;
  in.workspace = &L.workspace();
  if (!L.map().exact()) {
    in.inner = &L.map().inner();
    in.outer = &L.map().outer();
  }
  in.cloud = r.cloud;
  in.estimates = r.estimates;
  in.truth = set.truth;
  in.readings = set.measurements;
  in.title = "fdml: " + std::string(to_string(r.status)) + ", n = " + std::to_string(r.resolution);
  for (const Measurement& m : set.measurements) {
    LocalizeOptions one = o;
    one.resolution = preimage_n;
    one.mode = Mode::Certified;
    one.max_outliers = 0;
    const Result single = L.localize({m}, one);
    in.preimages.push_back(single.status == Status::BudgetExceeded ? VoxelCloud() : single.cloud);
  }
  const std::string ext = std::filesystem::path(out).extension().string();
  if (ext == ".ply") write_text_file(out, render_ply(in));
  else if (ext == ".obj") write_text_file(out, render_obj(in));
  else if (ext == ".svg" || ext == ".png") {
    const std::string svg = ext == ".svg" ? out : out.substr(0, out.size() - 4) + ".svg";
    write_text_file(svg, render_svg(in));
    const std::string png = svg.substr(0, svg.size() - 4) + ".png";
    const bool have_png = svg_to_png(svg, png);
    if (ext == ".png" && !have_png)
      throw IoError(out + ": PNG output needs rsvg-convert (Debian package librsvg2-bin); the SVG is at " + svg);
    return have_png ? svg + " and " + png : svg;
  } else {
    throw IoError(out + ": unknown picture format '" + ext + "' (expected .svg, .png, .ply or .obj)");
  }
  return out;
}

struct BagSettings {
  std::string scan_topic = "/scan", odom_topic, base_frame = "base_link", odom_frame = "odom", mode = "scan";
  int beams = 6, scan_index = 0;
  std::vector<int> beam_indices;
  double turn_step = std::numbers::pi / 4, tolerance = 0.02;
};

// A bag's readings through a Session (motions from the sensor at the first reading, the base's
// hypotheses at the last); `note` says what was read.
MeasurementSet bag_measurements(const std::string& path, const BagSettings& b, const Localizer& L,
                                std::optional<Session>& session, nlohmann::json& note) {
#ifdef FDML_HAVE_ROSBAG
  if (!std::isfinite(b.tolerance) || b.tolerance < 0)
    throw InvalidMeasurement("--tolerance: must be finite and >= 0, found " + std::to_string(b.tolerance));
  ros_bridge::BagOptions o;
  o.scan_topic = b.scan_topic;
  o.odom_topic = b.odom_topic;
  o.base_frame = b.base_frame;
  o.odom_frame = b.odom_frame;
  o.mode = b.mode;
  o.beams = b.beams;
  o.beam_indices = b.beam_indices;
  o.scan_index = b.scan_index;
  o.turn_step = b.turn_step;
  ros_bridge::BagReadings got;
  try {
    got = ros_bridge::read_bag(path, o);
  } catch (const std::runtime_error& e) {
    throw IoError(e.what());
  }
  session.emplace(L, Pose<double>{got.mounting.x, got.mounting.y, got.mounting.theta});
  for (const ros_bridge::BagReading& r : got.readings) {
    const bool no_return = std::isinf(r.range) || (r.range_max > 0 && r.range > r.range_max);
    session->add_beam({r.odom.x, r.odom.y, r.odom.theta}, r.beam_angle,
                      no_return ? std::numeric_limits<double>::quiet_NaN() : r.range, b.tolerance,
                      r.range_max > 0 ? r.range_max : std::numeric_limits<double>::infinity());
  }
  note = {{"file", path}, {"scan_topic", b.scan_topic}, {"scans", got.scans}, {"readings", got.readings.size()},
          {"sensor_frame", got.sensor_frame}, {"mounting", {got.mounting.x, got.mounting.y, got.mounting.theta}},
          {"first_stamp", got.readings.front().stamp}, {"last_stamp", got.readings.back().stamp}};
  note["beam_angles"] = nlohmann::json::array();
  for (const ros_bridge::BagReading& r : got.readings) note["beam_angles"].push_back(r.beam_angle);
  MeasurementSet set;
  set.measurements = session->measurements();
  set.tolerance = b.tolerance;
  return set;
#else
  (void)b, (void)L, (void)session, (void)note;
  throw IoError(path + ": this fdml was built without ROS 1 (rosbag), so --bag is not available");
#endif
}

// A command answers one query: building the map's index of edge lists would cost it more than the
// index saves (0.1-0.5 s against a fraction of that on the bundled maps), so it is off unless asked.
LocalizeOptions options_for(const MeasurementSet& set) {
  LocalizeOptions o;
  o.tolerance = set.tolerance;
  o.map_index = false;
  return o;
}

}  // namespace
}  // namespace fdml::cli

int main(int argc, char** argv) {
  using namespace fdml;
  using namespace fdml::cli;
  CLI::App app{"fdml: certified robot localization from a few distance measurements"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("fdml ") + version_string + "\nbundled maps: " + data_dir() + "/maps");
  app.option_defaults()->always_capture_default();  // --help shows every default
  // Options of the program (--threads) may follow the subcommand too: `fdml localize ... --threads 1`.
  app.fallthrough();
  int threads = 0;
  app.add_option("--threads", threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 65536));

  // localize
  auto* loc = app.add_subcommand("localize", "find every pose consistent with the readings");
  std::string map, meas_file, mode = "certified", cloud_file;
  int resolution = 200, max_outliers = 0, subdivision = 1, polish = LocalizeOptions{}.polish;
  std::size_t polish_max = LocalizeOptions{}.polish_max_voxels;
  bool as_json = false, no_timings = false, map_index = false, no_annulus = false, no_slabs = false,
       no_reach = false;
  std::string map_index_cache;
  double rel_tol = 0, mtol_xy = 0, mtol_th = 0, time_budget = 60000, mem_budget = 2048, map_tol = 0;
  std::string map_seed;
  loc->add_option("--map", map, "map file (.poly, .wkt, .yaml occupancy grid) or bundled scene name")->required();
  loc->add_option("--map-tolerance", map_tol, "walls may be off by up to this (m): certified for every such map");
  loc->add_option("--map-seed", map_seed, "occupancy grids: x,y of a free point (default: largest free region)");
  GridReading map_grid, sug_grid, conv_grid, ren_grid;
  auto add_grid_options = [](CLI::App* cmd, GridReading& g) {
    cmd->add_option("--unknown", g.unknown,
                    "occupancy grids: may-be-free (map_server's meaning) | obstacle (AMCL's: rays stop at unknown "
                    "pixels; holds when the map has no unexplored space a ray could reach)")
        ->capture_default_str();
    cmd->add_option("--thin-walls", g.thin_walls,
                    "occupancy grids: may-have-gaps (map_server's meaning: rays may cross a wall one pixel thick) | "
                    "solid (a straight run of occupied pixels is one continuous obstacle: holds for walls a scan "
                    "saw whole)")
        ->capture_default_str();
    cmd->add_option("--clearance", g.clearance,
                    "occupancy grids: the sensor is at least this far (m) from every obstacle (a round robot's "
                    "radius less the sensor's offset from its centre); 0: no bound")
        ->capture_default_str();
  };
  add_grid_options(loc, map_grid);
  loc->add_flag("--no-timings", no_timings, "leave timing_ms empty, so that equal inputs give equal bytes");
  auto* meas_opt = loc->add_option("--measurements", meas_file, "measurement JSON");
  std::string bag_file;
  auto* bag_opt = loc->add_option("--bag", bag_file, "a ROS 1 bag: readings from its scans, motions from /tf or --odom-topic");
  bag_opt->excludes(meas_opt);
  BagSettings bag_settings;
  loc->add_option("--scan-topic", bag_settings.scan_topic, "--bag: the sensor_msgs/LaserScan topic");
  loc->add_option("--odom-topic", bag_settings.odom_topic, "--bag: a nav_msgs/Odometry topic (default: odom -> base from /tf)");
  loc->add_option("--base-frame", bag_settings.base_frame, "--bag: the robot's base frame");
  loc->add_option("--odom-frame", bag_settings.odom_frame, "--bag: the odometry frame");
  loc->add_option("--bag-mode", bag_settings.mode, "--bag: scan (beams of one scan) | turn (the beam ahead, once per --turn-step)");
  loc->add_option("--beams", bag_settings.beams, "--bag: readings to take");
  loc->add_option("--beam-indices", bag_settings.beam_indices, "--bag, scan mode: these beams of the scan (e.g. 0,90,180)")
      ->delimiter(',');
  loc->add_option("--scan-index", bag_settings.scan_index, "--bag, scan mode: which scan (0 = the first with its transforms)");
  loc->add_option("--turn-step", bag_settings.turn_step, "--bag, turn mode: rotation of the base between readings (rad)");
  loc->add_option("--tolerance", bag_settings.tolerance, "--bag: each reading's tolerance (m)");
  loc->add_option("--resolution", resolution, "grid cells per axis");
  loc->add_option("--mode", mode, "certified | heuristic");
  loc->add_option("--subdivide", subdivision, "certified: keep a voxel only if one of its S^3 sub-voxels fits every reading (1-8)");
  loc->add_option("--polish", polish, "certified: voxels of small components need one of their P^3 sub-voxels to fit every reading (1 = off, default 8)");
  loc->add_option("--polish-max-voxels", polish_max, "--polish applies to components of at most this many voxels (default 64)");
  loc->add_flag("--map-index", map_index,
                "certified: build the map's index of edge lists first and start from it; in one query the build costs "
                "more than it saves (it pays over many queries: the library, Python and ROS use it), for comparison");
  loc->add_option("--map-index-cache", map_index_cache,
                  "certified: read the map's index from FILE, or build it and save it there when FILE does not hold "
                  "this map's (another map, map options or fdml version, or damaged: a note on stderr says so); "
                  "implies --map-index. Pays from the second query on a map");
  loc->add_flag("--no-annulus", no_annulus,
                "certified: without the annulus test (proofs/03 E11): a larger cloud, still certified, for comparison");
  loc->add_flag("--no-slabs", no_slabs,
                "certified: without the readings' joint slab test (proofs/03 E12): a larger cloud, still certified, for comparison");
  loc->add_flag("--no-reach-table", no_reach,
                "certified, with --map-index: without the map's table of where h may reach (proofs/04 C10): the same "
                "guarantee, more boxes classified, for comparison");
  std::string device = "cpu";
  loc->add_option("--device", device, "cpu | opencl (heuristic corner sampling)");
  loc->add_option("--cloud", cloud_file, "write the voxel cloud here");
  loc->add_flag("--json", as_json, "print one JSON object");
  loc->add_option("--max-outliers", max_outliers, "readings allowed to disagree");
  loc->add_option("--relative-tolerance", rel_tol, "relative tolerance: eps = tolerance + r*d");
  loc->add_option("--motion-tolerance-xy", mtol_xy, "bound on each motion's translation error (m)");
  loc->add_option("--motion-tolerance-theta", mtol_th, "bound on each motion's rotation error (rad)");
  loc->add_option("--time-budget-ms", time_budget, "time budget");
  loc->add_option("--memory-budget-mib", mem_budget, "memory budget");

  // simulate
  auto* sim = app.add_subcommand("simulate", "simulate readings from a pose; writes measurement JSON");
  std::string sim_map, pose_str;
  std::uint64_t seed = 0;
  int k = 6;
  double step = std::numbers::pi / 4, noise = 0, tolerance = -1;
  sim->add_option("--map", sim_map, "map file or bundled scene name")->required();
  auto* pose_opt = sim->add_option("--pose", pose_str, "true pose x,y,theta");
  auto* seed_opt = sim->add_option("--seed", seed, "seed for a uniform random pose in W");
  pose_opt->excludes(seed_opt);
  auto* k_opt = sim->add_option("--k", k, "number of readings");
  auto* step_opt = sim->add_option("--step", step, "rotation between readings (rad)");
  std::string sim_motions;
  auto* motions_opt = sim->add_option("--motions", sim_motions, "motions 'dx,dy,dtheta;...' instead of --k turns by --step (e.g. a suggestion)");
  motions_opt->excludes(k_opt)
      ->excludes(step_opt);
  sim->add_option("--noise", noise, "readings get uniform noise in [-noise, noise]");
  auto* tolerance_opt = sim->add_option("--tolerance", tolerance, "tolerance written to the file (default: the noise bound)");

  // demo
  auto* demo = app.add_subcommand("demo", "simulate and localize on the bundled lab scene");
  std::uint64_t demo_seed = 7;
  int demo_n = 200;
  demo->add_option("--seed", demo_seed, "seed of the true pose");
  demo->add_option("--resolution", demo_n, "grid cells per axis");

  // generate-scene
  auto* gen = app.add_subcommand("generate-scene", "random simple polygon (optionally with holes)");
  std::uint64_t gen_seed = 1;
  SceneOptions so;
  std::string gen_out;
  gen->add_option("--seed", gen_seed, "seed");
  gen->add_option("--vertices", so.vertices, "outer vertices");
  gen->add_option("--holes", so.holes, "number of holes");
  gen->add_option("--radius", so.mean_radius, "mean radius");
  gen->add_option("--out", gen_out, "output .poly file (default: stdout)");
  bool gen_campus = false;
  CampusOptions co;
  gen->add_flag("--campus", gen_campus, "a campus of --columns x --rows floor plans joined by corridors instead");
  gen->add_option("--columns", co.columns, "--campus: buildings per row")->capture_default_str();
  gen->add_option("--rows", co.rows, "--campus: buildings per column")->capture_default_str();

  // render
  auto* ren = app.add_subcommand("render", "draw the workspace, preimages, cloud and estimates");
  std::string ren_map, ren_meas, ren_out, ren_mode = "certified", view = "2d";
  int ren_n = 200, ren_pre = 64;
  ren->add_option("--map", ren_map, "map file or bundled scene name")->required();
  ren->add_option("--measurements", ren_meas, "measurement JSON")->required();
  ren->add_option("--resolution", ren_n, "grid cells per axis");
  ren->add_option("--mode", ren_mode, "certified | heuristic");
  add_grid_options(ren, ren_grid);
  ren->add_option("--view", view, "2d (SVG/PNG) or 3d (PLY/OBJ)");
  ren->add_option("--preimage-resolution", ren_pre, "resolution of the single-reading clouds");
  ren->add_option("--out", ren_out, "PIC.svg, PIC.png, cloud.ply or cloud.obj")->required();

  // suggest
  auto* sug = app.add_subcommand("suggest", "rank next motions by how well they tell the remaining poses apart (JSON)");
  std::string sug_map, sug_meas, sug_cands, sug_seed;
  int sug_n = 128, sug_top = 10, sug_sub = 1, sug_polish = LocalizeOptions{}.polish,
      sug_hyp = SuggestOptions{}.max_hypotheses;
  double sug_tol = 0;
  sug->add_option("--map", sug_map, "map file or bundled scene name")->required();
  sug->add_option("--measurements", sug_meas, "measurement JSON (the readings so far)")->required();
  sug->add_option("--resolution", sug_n, "grid cells per axis");
  auto* cands_opt = sug->add_option("--candidates", sug_cands, "motions 'dx,dy,dtheta;dx,dy,dtheta;...' (default: turns by k*pi/12, moves of +-0.1, +-0.25 m)");
  sug->add_option("--top", sug_top, "how many ranked motions to print")->check(CLI::Range(1, 1000000));
  sug->add_option("--subdivide", sug_sub, "localize with sub-voxels, as fdml localize --subdivide");
  sug->add_option("--polish", sug_polish, "as fdml localize --polish");
  sug->add_option("--max-hypotheses", sug_hyp, "voxel centres shared by the components as hypotheses of the truth");
  sug->add_option("--map-tolerance", sug_tol, "walls may be off by up to this (m)");
  sug->add_option("--map-seed", sug_seed, "occupancy grids: x,y of a free point");
  add_grid_options(sug, sug_grid);

  // convert
  auto* conv = app.add_subcommand("convert", "convert a map (.poly, .wkt, .yaml) to .poly or .wkt");
  std::string conv_in, conv_out, conv_seed;
  double conv_tol = 0;
  conv->add_option("map,--map", conv_in, "input map file or bundled scene name (positional or --map, as elsewhere)")->required();
  conv->add_option("--out", conv_out, "output FILE.poly or FILE.wkt; a map interval writes FILE.inner.EXT and FILE.outer.EXT")->required();
  conv->add_option("--map-tolerance", conv_tol, "offset the walls by this much (m) both ways");
  conv->add_option("--map-seed", conv_seed, "occupancy grids: x,y of a free point");
  add_grid_options(conv, conv_grid);

  // bench
  auto* bench = app.add_subcommand("bench", "Table I reproduction, --speed, --active (fdml bench --help)");
  bench->allow_extras();
  bench->fallthrough(false);  // its options are parsed by run_bench, --threads before "bench" only
  bench->set_help_flag();  // --help reaches run_bench, which lists bench's own options

  try {
    app.parse(argc, argv);
    if (*loc && meas_file.empty() && bag_file.empty()) throw CLI::RequiredError("--measurements or --bag");
  } catch (const CLI::ParseError& e) {
    return exit_after_parse(app, e);
  }
  std::unique_ptr<tbb::global_control> tc;
  if (threads > 0) tc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);

  try {
    if (*loc) {
      MapInterval w = load_map_cli(map, map_tol, map_seed, map_grid);
      const BBox2 box = w.outer().bbox();
      Localizer L(std::move(w));
      std::optional<Session> session;
      nlohmann::json bag_note;
      MeasurementSet set = bag_file.empty() ? read_measurements(meas_file) : bag_measurements(bag_file, bag_settings, L, session, bag_note);
      LocalizeOptions o = options_for(set);
      o.mode = parse_mode(mode);
      if (device == "opencl") o.device = Device::OpenCl;
      else if (device != "cpu") throw InvalidMeasurement("--device: unknown device '" + device + "' (expected cpu or opencl)");
      o.resolution = resolution;
      o.max_outliers = max_outliers;
      o.subdivision = subdivision;
      o.polish = polish;
      o.polish_max_voxels = polish_max;
      o.map_index = map_index || !map_index_cache.empty();
      o.annulus = !no_annulus;
      o.slabs = !no_slabs;
      o.reach_table = !no_reach;
      if (!map_index_cache.empty() && o.mode == Mode::Certified) {
        const MapIndexInfo mi = L.map_index(map_index_cache);
        if (!mi.note.empty()) std::fprintf(stderr, "map index: %s\n", mi.note.c_str());
      }
      o.relative_tolerance = rel_tol;
      o.motion_tolerance_xy = mtol_xy;
      o.motion_tolerance_theta = mtol_th;
      o.time_budget_ms = time_budget;
      o.memory_budget_mib = mem_budget;
      std::optional<SessionAnswer> answer;
      if (session) answer = session->localize(o);
      Result r = answer ? answer->result : L.localize(set.measurements, o);
      if (no_timings) r.timing = Timing{};
      if (!cloud_file.empty()) write_text_file(cloud_file, cloud_to_text(r.cloud, box, r.status));
      if (as_json && !answer) std::cout << result_to_json(r, set.truth, -1, !no_timings) << "\n";
      if (as_json && answer) {
        nlohmann::json j = nlohmann::json::parse(result_to_json(r, set.truth, -1, !no_timings));
        j["bag"] = bag_note;
        j["base_estimates"] = nlohmann::json::array();
        for (const BaseHypothesis& h : answer->hypotheses)
          j["base_estimates"].push_back({{"pose", {h.pose.x, h.pose.y, h.pose.theta}}, {"box", h.box}, {"covariance", h.covariance}});
        std::cout << j.dump() << "\n";
      }
      if (!as_json) print_result(r, set.truth, box);
      if (!as_json && answer) {
        std::printf("bag: %s\n", bag_note.dump().c_str());
        for (std::size_t i = 0; i < answer->hypotheses.size() && i < 10; ++i)
          std::printf("base #%-3zu x = %.4f  y = %.4f  theta = %+.4f  (at the last reading)\n", i + 1,
                      answer->hypotheses[i].pose.x, answer->hypotheses[i].pose.y, answer->hypotheses[i].pose.theta);
      }
      return 0;
    }
    if (*sim) {
      const MapInterval sim_interval = load_map_cli(sim_map, 0, "");
      Workspace w = sim_interval.nominal();
      const Pose<double> truth = *pose_opt ? parse_pose(pose_str) : random_pose(w, seed, &sim_interval);
      if (!*pose_opt && !*seed_opt) throw InvalidMeasurement("simulate: give --pose x,y,theta or --seed S");
      if (*tolerance_opt && !(tolerance >= 0 && std::isfinite(tolerance)))
        throw InvalidMeasurement("--tolerance: must be finite and >= 0, found " + std::to_string(tolerance));
      const double eps = *tolerance_opt ? tolerance : noise;
      const MeasurementSet s = motions_opt->count() == 0 ? simulate_readings(w, truth, k, step, noise, eps, seed)
                                                         : simulate_readings(w, truth, parse_motions(sim_motions, "--motions"), noise, eps, seed);
      std::cout << to_json(s);
      return 0;
    }
    if (*demo) {
      Workspace w = load_workspace("lab_lidar");
      const Pose<double> truth = random_pose(w, demo_seed);
      const MeasurementSet s = simulate_readings(w, truth, 6, std::numbers::pi / 4, 0.0, 0.0, demo_seed);
      std::printf("fdml demo: scene lab_lidar (%zu edges, %.2f x %.2f m), true pose from seed %llu\n",
                  w.edges().size(), w.bbox().width(), w.bbox().height(), static_cast<unsigned long long>(demo_seed));
      for (std::size_t i = 0; i < s.measurements.size(); ++i)
        std::printf("reading %zu: turn %+.4f rad, distance %.4f m\n", i + 1, s.measurements[i].motion.dtheta,
                    s.measurements[i].distance);
      const BBox2 box = w.bbox();
      Localizer L(std::move(w));
      LocalizeOptions o = options_for(s);
      o.resolution = demo_n;
      const Result r = L.localize(s.measurements, o);
      print_result(r, s.truth, box);
      const VoxelIndex t{Grid(box, demo_n).cell_x(truth.x), Grid(box, demo_n).cell_y(truth.y),
                         Grid(box, demo_n).cell_theta(truth.theta)};
      std::printf("truth's voxel in the certified cloud: %s\n", r.cloud.contains(t.i, t.j, t.k) ? "yes" : "NO");
      std::printf("picture: %s\n", write_picture(L, s, o, r, "fdml-demo.svg", 64).c_str());
      return 0;
    }
    if (*ren) {
      MapInterval w = load_map_cli(ren_map, 0, "", ren_grid);
      const MeasurementSet set = read_measurements(ren_meas);
      LocalizeOptions o = options_for(set);
      o.resolution = ren_n;
      o.mode = parse_mode(ren_mode);
      const std::string ext = std::filesystem::path(ren_out).extension().string();
      if (view == "3d" && ext != ".ply" && ext != ".obj") throw IoError(ren_out + ": --view 3d writes .ply or .obj");
      if (view == "2d" && (ext == ".ply" || ext == ".obj")) throw IoError(ren_out + ": --view 2d writes .svg or .png");
      if (view != "2d" && view != "3d") throw InvalidMeasurement("--view: expected 2d or 3d, found '" + view + "'");
      const Localizer L(std::move(w));
      const Result r = L.localize(set.measurements, o);
      std::printf("%s\n", write_picture(L, set, o, r, ren_out, std::min(ren_pre, ren_n)).c_str());
      return 0;
    }
    if (*gen) {
      const Workspace w = gen_campus ? generate_campus(gen_seed, co) : generate_scene(gen_seed, so);
      const std::string text = "# fdml generate-scene" + std::string(gen_campus ? " --campus" : "") + " --seed " +
                               std::to_string(gen_seed) + "\n" + to_poly(w);
      if (gen_out.empty()) std::cout << text;
      else write_text_file(gen_out, text);
      return 0;
    }
    if (*sug) {
      const MeasurementSet set = read_measurements(sug_meas);
      Localizer L(load_map_cli(sug_map, sug_tol, sug_seed, sug_grid));
      LocalizeOptions o = options_for(set);
      o.resolution = sug_n;
      o.subdivision = sug_sub;
      o.polish = sug_polish;
      const Result r = L.localize(set.measurements, o);
      if (r.status == Status::Inconsistent || r.status == Status::BudgetExceeded) {
        std::cout << nlohmann::json{{"status", to_string(r.status)}, {"suggestions", nlohmann::json::array()}}.dump() << "\n";
        return 0;
      }
      const std::vector<Motion<double>> cands = cands_opt->count() == 0 ? default_candidates() : parse_motions(sug_cands, "--candidates");
      SuggestOptions so;
      so.tolerance = set.tolerance;
      so.measured = set.measurements;
      so.max_hypotheses = sug_hyp;
      const SuggestResult sr = L.suggest_next(r, cands, so);
      nlohmann::json j;
      j["status"] = to_string(r.status);
      j["components"] = r.components;
      j["considered"] = sr.components;
      j["separable"] = sr.separable;
      j["inseparable"] = sr.inseparable;
      j["time_ms"] = sr.time_ms;
      if (!sr.message.empty()) j["message"] = sr.message;
      j["suggestions"] = nlohmann::json::array();
      for (std::size_t i = 0; i < sr.ranked.size() && static_cast<int>(i) < sug_top; ++i) {
        const Suggestion& g = sr.ranked[i];
        nlohmann::json pred = nlohmann::json::array();
        for (std::size_t c = 0; c < g.predicted.size(); ++c)
          pred.push_back({{"estimate", sr.components[c]}, {"reading", g.predicted[c][0]}, {"min", g.predicted[c][1]},
                          {"max", g.predicted[c][2]}});
        j["suggestions"].push_back({{"motion", {g.motion.dx, g.motion.dy, g.motion.dtheta}},
                                    {"expected_components", g.expected_components},
                                    {"entropy_bits", g.entropy_bits}, {"groups", g.groups}, {"predicted", pred}});
      }
      std::cout << j.dump() << "\n";
      return 0;
    }
    if (*conv) {
      const MapInterval m = load_map_cli(conv_in, conv_tol, conv_seed, conv_grid);
      const std::filesystem::path out(conv_out);
      const std::string ext = out.extension().string();
      if (ext != ".poly" && ext != ".wkt") throw IoError(conv_out + ": unknown map format '" + ext + "' (expected .poly or .wkt)");
      auto text = [&](const Workspace& w) { return ext == ".poly" ? to_poly(w) : to_wkt(w) + "\n"; };
      if (m.exact()) {
        write_text_file(conv_out, text(m.nominal()));
        std::printf("%s: %zu rings, %zu edges\n", conv_out.c_str(), m.nominal().rings().size(), m.nominal().edges().size());
      } else {
        const std::string stem = (out.parent_path() / out.stem()).string();
        for (const auto& [part, w] : {std::pair{"inner", &m.inner()}, std::pair{"outer", &m.outer()}}) {
          const std::string file = stem + "." + part + ext;
          write_text_file(file, text(*w));
          std::printf("%s: %s (%s free), %zu rings, %zu edges\n", file.c_str(), part,
                      std::string(part) == "inner" ? "certainly" : "possibly", w->rings().size(), w->edges().size());
        }
      }
      return 0;
    }
    if (*bench) return run_bench(0, bench->remaining());
  } catch (const Error& e) {
    std::fprintf(stderr, "fdml: %s\n", e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fdml: %s\n", e.what());
    return 1;
  }
  return 0;
}
