// `fdml bench`: the paper's Section IV-D experiment (Table I, Fig. 2) for both modes, and a
// query-time benchmark of the certified localizer (`--speed`).
#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <numbers>
#include <sstream>
#include <unistd.h>

#include "cli/common.hpp"
#include "cli/stats.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/io/measurements.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/scene_generator.hpp"
#include "fdml/io/map.hpp"

namespace fdml::cli {
namespace {

int threads_in_use() {
  return static_cast<int>(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
}


using Clock = std::chrono::steady_clock;
constexpr double kPi = std::numbers::pi;

// A CSV field (RFC 4180): quoted, its quotes doubled, when it holds a comma, a quote or a line
// break, as the real-maps variants' names do ("depot (grid, solid)").
std::string csv_field(const std::string& v) {
  if (v.find_first_of(",\"\n\r") == std::string::npos) return v;
  std::string q = "\"";
  for (const char c : v) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

long peak_rss_kib() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

// Linux resets the peak-RSS counter when 5 is written to clear_refs.
void reset_peak_rss() { std::ofstream("/proc/self/clear_refs") << "5"; }

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string t; std::getline(in, t, ',');)
    if (!t.empty()) out.push_back(t);
  return out;
}

// A whole field as a number, or an error naming where it came from.
template <class T>
T parse_number(const std::string& text, const std::string& where) {
  T v{};
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size())
    throw InvalidMeasurement(where + ": expected a number, found '" + text + "'");
  return v;
}

std::vector<int> parse_resolutions(const std::string& list) {
  std::vector<int> out;
  for (const std::string& n : split(list)) out.push_back(parse_number<int>(n, "bench --resolutions"));
  if (out.empty()) throw InvalidMeasurement("bench --resolutions: no value in '" + list + "'");
  return out;
}

// Paper's Fig. 2 bound UB(n) = 2·(3ρ/(4π))^(1/3)/n with ρ = 510; success below 2·UB(n).
double ub(int n) { return 2 * std::cbrt(3 * 510.0 / (4 * kPi)) / n; }

// Error in the unit cube: x by the width, y by the height, θ by 2π (wrapped).
double unit_error(const Pose<double>& a, const Pose<double>& b, const BBox2& box) {
  const double dx = (a.x - b.x) / box.width(), dy = (a.y - b.y) / box.height();
  const double dt = angle_difference(a.theta, b.theta) / (2 * kPi);
  return std::sqrt(dx * dx + dy * dy + dt * dt);
}

struct Cell {
  std::string scene, mode;
  int n = 0;
  std::vector<double> w_err, l_err, estimates, time_ms;
  int w_success = 0, l_success = 0, truth_in = 0, trials = 0, budget = 0;
  long peak_kib = 0;
};

class Progress {
 public:
  explicit Progress(long total) : total_(total), start_(Clock::now()) {}
  void step(const std::string& what) {
    ++done_;
    const double secs = std::chrono::duration<double>(Clock::now() - start_).count();
    if (secs < 1 || !isatty(2)) return;  // not a terminal: cell_done() writes lines instead
    const int width = 30, filled = static_cast<int>(width * done_ / total_);
    std::fprintf(stderr, "\r[%s%s] %3ld%%  %-40s eta %4.0fs", std::string(filled, '=').c_str(),
                 std::string(width - filled, ' ').c_str(), 100 * done_ / total_, what.c_str(),
                 secs / done_ * (total_ - done_));
  }
  // A flushed line per finished cell when stderr is not a terminal (a log, a CI job).
  void cell_done(const std::string& what, long cells_done, long cells) const {
    if (isatty(2)) return;
    const double secs = std::chrono::duration<double>(Clock::now() - start_).count();
    std::fprintf(stderr, "bench: cell %ld/%ld done (%s), %.0f s elapsed, about %.0f s left\n", cells_done, cells,
                 what.c_str(), secs, done_ > 0 ? secs / done_ * (total_ - done_) : 0.0);
    std::fflush(stderr);
  }
  ~Progress() {
    if (isatty(2) && std::chrono::duration<double>(Clock::now() - start_).count() >= 1) std::fprintf(stderr, "\n");
  }

 private:
  long total_, done_ = 0;
  Clock::time_point start_;
};

// A minimal SVG line chart.
struct Series {
  std::string name, colour;
  std::vector<double> x = {}, y = {};
  bool dashed = false;
};

void write_chart(const std::string& path, const std::string& title, const std::string& ylabel,
                 const std::vector<Series>& series, bool log_y) {
  const double W = 640, H = 420, L = 70, R = 170, T = 40, B = 50;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const Series& s : series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i]) || (log_y && s.y[i] <= 0)) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      const double y = log_y ? std::log10(s.y[i]) : s.y[i];
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  if (x0 > x1) return;
  if (!log_y) y0 = std::min(y0, 0.0);
  if (y1 - y0 < 1e-12) y1 = y0 + 1;
  if (x1 - x0 < 1e-12) x1 = x0 + 1;
  auto px = [&](double x) { return L + (x - x0) / (x1 - x0) * (W - L - R); };
  auto py = [&](double y) { return H - B - ((log_y ? std::log10(y) : y) - y0) / (y1 - y0) * (H - T - B); };
  std::ofstream f(path);
  f << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  f << "<text x=\"" << W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">" << title << "</text>\n";
  f << "<line x1=\"" << L << "\" y1=\"" << H - B << "\" x2=\"" << W - R << "\" y2=\"" << H - B << "\" stroke=\"black\"/>\n";
  f << "<line x1=\"" << L << "\" y1=\"" << T << "\" x2=\"" << L << "\" y2=\"" << H - B << "\" stroke=\"black\"/>\n";
  for (int t = 0; t <= 4; ++t) {
    const double xv = x0 + t * (x1 - x0) / 4;
    f << "<text x=\"" << px(xv) << "\" y=\"" << H - B + 16 << "\" text-anchor=\"middle\">" << std::lround(xv)
      << "</text>\n";
    const double yv = y0 + t * (y1 - y0) / 4;
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", log_y ? std::pow(10, yv) : yv);
    const double yp = H - B - t * (H - T - B) / 4;
    f << "<text x=\"" << L - 6 << "\" y=\"" << yp + 4 << "\" text-anchor=\"end\">" << buf << "</text>\n";
    f << "<line x1=\"" << L << "\" y1=\"" << yp << "\" x2=\"" << W - R << "\" y2=\"" << yp
      << "\" stroke=\"#ddd\"/>\n";
  }
  f << "<text x=\"" << (L + W - R) / 2 << "\" y=\"" << H - 12 << "\" text-anchor=\"middle\">resolution n</text>\n";
  f << "<text transform=\"translate(16," << (T + H - B) / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << ylabel
    << "</text>\n";
  for (std::size_t s = 0; s < series.size(); ++s) {
    const Series& se = series[s];
    f << "<polyline fill=\"none\" stroke=\"" << se.colour << "\" stroke-width=\"2\""
      << (se.dashed ? " stroke-dasharray=\"6,4\"" : "") << " points=\"";
    for (std::size_t i = 0; i < se.x.size(); ++i)
      if (std::isfinite(se.y[i]) && (!log_y || se.y[i] > 0)) f << px(se.x[i]) << "," << py(se.y[i]) << " ";
    f << "\"/>\n";
    const double ly = T + 10 + 18 * s;
    f << "<line x1=\"" << W - R + 10 << "\" y1=\"" << ly << "\" x2=\"" << W - R + 30 << "\" y2=\"" << ly
      << "\" stroke=\"" << se.colour << "\" stroke-width=\"2\"" << (se.dashed ? " stroke-dasharray=\"6,4\"" : "")
      << "/>\n<text x=\"" << W - R + 35 << "\" y=\"" << ly + 4 << "\">" << se.name << "</text>\n";
  }
  f << "</svg>\n";
}

const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"};

// One plotted point per scene, mode and n (what the CSV holds).
struct Point {
  std::string scene, mode;
  int n;
  double w_error, median_ms, w_success, l_success;  // rates in [0, 1]
};

void write_plots(const std::string& dir, const std::vector<Point>& points) {
  std::filesystem::create_directories(dir);
  std::map<std::string, std::vector<Point>> by;  // "scene mode" → points in n order
  std::map<std::string, int> colour_of;          // one colour per scene; heuristic dashed
  for (const Point& p : points) {
    by[p.scene + " " + p.mode].push_back(p);
    colour_of.emplace(p.scene, static_cast<int>(colour_of.size()));
  }
  std::vector<Series> err, time, succ;
  std::vector<double> ns;
  for (auto& [name, ps] : by) {
    std::sort(ps.begin(), ps.end(), [](const Point& a, const Point& b) { return a.n < b.n; });
    const char* colour = kColours[colour_of[ps.front().scene] % 6];
    const bool dashed = ps.front().mode == "heuristic";
    Series e{name, colour, {}, {}, dashed}, t{name, colour, {}, {}, dashed};
    Series w{name + " W", colour, {}, {}, dashed}, l{name + " L", colour, {}, {}, true};
    for (const Point& p : ps) {
      e.x.push_back(p.n);
      e.y.push_back(p.w_error);
      t.x.push_back(p.n);
      t.y.push_back(p.median_ms);
      w.x.push_back(p.n);
      w.y.push_back(100 * p.w_success);
      l.x.push_back(p.n);
      l.y.push_back(100 * p.l_success);
      if (std::find(ns.begin(), ns.end(), p.n) == ns.end()) ns.push_back(p.n);
    }
    err.push_back(e);
    time.push_back(t);
    succ.push_back(w);
    if (!dashed) succ.push_back(l);  // L-success of the certified mode; the heuristic's is in the CSV
  }
  std::sort(ns.begin(), ns.end());
  Series bound{"UB(n)", "black", {}, {}, true};
  for (double n : ns) {
    bound.x.push_back(n);
    bound.y.push_back(ub(static_cast<int>(n)));
  }
  err.push_back(bound);
  write_chart(dir + "/fig2a_error.svg", "Mean W-error vs n (unit cube), with the bound UB(n); dashed: heuristic",
              "W-error", err, true);
  write_chart(dir + "/fig2b_time.svg", "Median query time vs n; dashed: heuristic", "time per query (ms)", time, true);
  write_chart(dir + "/success.svg", "W-success (solid, dashed: heuristic) and certified L-success (dashed) vs n",
              "success rate (%)", succ, false);
}

std::vector<Point> read_points(const std::string& csv) {
  std::ifstream in(csv);
  if (!in) throw IoError(csv + ": cannot open file");
  std::string line;
  std::getline(in, line);  // header
  std::vector<Point> out;
  for (int number = 2; std::getline(in, line); ++number) {
    const std::string where = csv + ":" + std::to_string(number);
    const std::vector<std::string> f = split(line);
    if (f.size() < 14) throw IoError(where + ": expected 14 columns in '" + line + "'");
    auto real = [&](int i) { return parse_number<double>(f[i], where); };
    out.push_back({f[0], f[1], parse_number<int>(f[2], where), real(6), real(10), real(4), real(5)});
  }
  return out;
}

// `base`: the classifier's options (polish, map index, annulus test); resolution is set here.
int run_speed(const std::string& map, const std::string& resolutions, int poses, int k, int dense_n,
              const LocalizeOptions& base, const std::string& csv) {
  const std::vector<int> ns = parse_resolutions(resolutions);
  Workspace w = load_workspace(map);
  std::vector<MeasurementSet> sets;
  for (int s = 0; s < poses; ++s)
    sets.push_back(simulate_readings(w, random_pose(w, 1000 + s), k, kPi / 4, 0, 0, s));
  const std::string name = w.name();
  const std::size_t nedges = w.edges().size();
  Localizer L(std::move(w));
  std::printf("scene %s (%zu edges), k = %d, %d poses, certified mode, %d thread(s)\n", name.c_str(), nedges, k, poses,
              threads_in_use());
  std::printf("map index: %s\n",
              base.map_index ? (to_string(L.map_index()) + " (once per map, before the first query)").c_str() : "off (--no-map-index)");
  if (!base.annulus) std::printf("annulus test: off (--no-annulus)\n");
  if (!base.slabs) std::printf("slab test: off (--no-slabs)\n");
  if (!base.reach_table) std::printf("reach tables: off (--no-reach-table)\n");
  std::printf("%6s %10s %10s %10s %10s %12s %8s %10s\n", "n", "median_ms", "p90_ms", "max_ms", "boxes", "voxels",
              "truth%", "peak_MiB");
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "scene,n,median_ms,p90_ms,max_ms,median_boxes,median_voxels,truth_rate,peak_rss_mib\n";
  }
  for (const int n : ns) {
    std::vector<double> t, boxes, voxels;
    int truth_in = 0;
    LocalizeOptions o = base;
    o.resolution = n;
    reset_peak_rss();
    L.localize(sets[0].measurements, o);  // warm the per-resolution cache, as a robot would
    if (o.map_index && o.reach_table && L.map_index().reach_bytes > 0)
      std::printf("%6d reach table built: %s\n", n, to_string(L.map_index()).c_str());
    for (const MeasurementSet& s : sets) {
      const auto t0 = Clock::now();
      const Result r = L.localize(s.measurements, o);
      t.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      boxes.push_back(static_cast<double>(r.boxes_classified));
      voxels.push_back(static_cast<double>(r.cloud.size()));
      const Grid g(L.workspace().bbox(), n);
      truth_in += r.cloud.contains(g.cell_x(s.truth->x), g.cell_y(s.truth->y), g.cell_theta(s.truth->theta));
    }
    const double rss = peak_rss_kib() / 1024.0;
    if (!isatty(2)) std::fprintf(stderr, "bench: n = %d done (%d poses)\n", n, poses);
    std::fflush(stderr);
    std::printf("%6d %10.2f %10.2f %10.2f %10.0f %12.0f %7.1f%% %10.1f\n", n, percentile(t, 0.5), percentile(t, 0.9),
                percentile(t, 1.0), percentile(boxes, 0.5), percentile(voxels, 0.5), 100.0 * truth_in / sets.size(), rss);
    if (out)
      out << csv_field(name) << "," << n << "," << percentile(t, 0.5) << "," << percentile(t, 0.9) << "," << percentile(t, 1.0)
          << "," << percentile(boxes, 0.5) << "," << percentile(voxels, 0.5) << "," << 1.0 * truth_in / sets.size()
          << "," << rss << "\n" << std::flush;
  }
  if (dense_n > 0) {
    LocalizeOptions o;
    o.resolution = dense_n;
    const auto t0 = Clock::now();
    const VoxelCloud dense = L.classify_dense(sets[0].measurements, o);
    const double td = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    const auto t1 = Clock::now();
    const Result r = L.localize(sets[0].measurements, o);
    const double ta = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
    std::printf("dense n = %d: %.1f ms (%zu voxels); adaptive %.2f ms (%zu voxels); ratio %.0fx\n", dense_n, td,
                dense.size(), ta, r.cloud.size(), td / ta);
  }
  return 0;
}

// Per-query figures of one mode over the poses of a map.
struct QueryStats {
  std::vector<double> ms, voxels, components, bounds;
  int truth_in = 0, over_budget = 0, unique = 0;
  void add(const Result& r, double t, bool truth) {
    unique += r.status == Status::Unique;
    ms.push_back(t);
    bounds.push_back(static_cast<double>(r.edge_bounds));
    voxels.push_back(static_cast<double>(r.cloud.size()));
    components.push_back(r.components);
    truth_in += truth;
    over_budget += r.status == Status::BudgetExceeded;
  }
};

double ms_of(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// One query, timed, and whether the truth's voxel is in its cloud.
Result timed_query(const Localizer& L, const MeasurementSet& set, const LocalizeOptions& o, QueryStats& st) {
  const auto t0 = Clock::now();
  Result r = L.localize(set.measurements, o);
  const double t = ms_of(t0);
  const Grid g(L.map().outer().bbox(), o.resolution);
  const bool in = r.cloud.contains(g.cell_x(set.truth->x), g.cell_y(set.truth->y), g.cell_theta(set.truth->theta));
  if (!in && o.mode == Mode::Certified && r.status != Status::BudgetExceeded)
    std::fprintf(stderr, "bench: %s: the truth (%.17g, %.17g, %.17g) is not in the certified cloud; its readings:\n%s\n",
                 L.workspace().name().c_str(), set.truth->x, set.truth->y, set.truth->theta, to_json(set).c_str());
  st.add(r, t, in);
  return r;
}

// The distance from p to the nearest edge of w.
double distance_to_walls(const Workspace& w, Point2 p) {
  double best = std::numeric_limits<double>::infinity();
  for (const Edge& e : w.edges()) best = std::min(best, distance_to_segment(p, e.a, e.b));
  return best;
}

// Occupancy grids against the worlds they allow: readings from a world whose wall faces lie t =
// 0, 1/4, 1/2 or 3/4 pixel inside the occupied pixels (occupancy_world), localized on the grid
// (certified and heuristic) and on that world as an exact polygon (certified), beside the lab
// scan's exact polygon at n = 200 in the same run.
int run_real_maps(const std::string& maps, int n, int poses, int k, double turn, const LocalizeOptions& base,
                  bool heuristic, double clearance, const std::string& csv, const std::string& queries_dir) {
  const double noise = 0.01;
  const bool map_index = base.map_index;
  LocalizeOptions o = base;
  o.resolution = n;
  o.tolerance = noise;
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "map,edges_outer,edges_inner,load_ms,mode,n,median_ms,p95_ms,median_voxels,median_components,truth_rate,"
           "budget_exceeded,peak_rss_mib,index_ms,index_mib,median_edge_bounds\n";
  }
  auto row = [&](const std::string& map, std::size_t eo, std::size_t ei, double load_ms, const char* mode, int nn,
                 const QueryStats& st, const Localizer* index_of = nullptr) {
    // The map index is built by the first query that uses it (the heuristic mode does not).
    const bool indexed = index_of && map_index && std::string(mode) == "certified";
    const MapIndexInfo mi = indexed ? index_of->map_index() : MapIndexInfo{};
    const double rss = peak_rss_kib() / 1024.0;
    std::printf("%-22s %-10s %5d %9.1f %9.1f %9.0f %6.0f %6.1f%% %3d %4d %8.1f %9.2f\n", map.c_str(), mode, nn,
                percentile(st.ms, 0.5), percentile(st.ms, 0.95), percentile(st.voxels, 0.5), percentile(st.components, 0.5),
                100.0 * st.truth_in / std::max<std::size_t>(1, st.ms.size()), st.over_budget, st.unique, rss,
                percentile(st.bounds, 0.5) / 1e6);
    std::fflush(stdout);
    if (out)
      out << csv_field(map) << "," << eo << "," << ei << "," << load_ms << "," << mode << "," << nn << "," << percentile(st.ms, 0.5)
          << "," << percentile(st.ms, 0.95) << "," << percentile(st.voxels, 0.5) << "," << percentile(st.components, 0.5)
          << "," << 1.0 * st.truth_in / std::max<std::size_t>(1, st.ms.size()) << "," << st.over_budget << "," << rss
          << "," << mi.build_ms + mi.reach_ms << "," << (mi.bytes + mi.reach_bytes) / 1048576.0 << ","
          << percentile(st.bounds, 0.5) << "\n" << std::flush;
    if (indexed) std::printf("%-22s map index: %s\n", "", to_string(mi).c_str());
  };
  std::printf("k = %d readings %.4f rad apart, noise +-%.2f m (tolerance %.2f), %d poses per map, %d thread(s); "
              "median/p95 ms per warm query\n", k, turn, noise, noise, poses, threads_in_use());
  if (clearance > 0) std::printf("grids read with a clearance of %g m (proofs/04 C8); truths keep it in their world\n", clearance);
  if (!o.annulus) std::printf("annulus test: off (--no-annulus)\n");
  if (!o.slabs) std::printf("slab test: off (--no-slabs)\n");
  if (!o.reach_table) std::printf("reach tables: off (--no-reach-table)\n");
  std::printf("%-22s %-10s %5s %9s %9s %9s %6s %7s %3s %4s %8s %9s\n", "map", "mode", "n", "median_ms", "p95_ms", "voxels",
              "comps", "truth", "bx", "uniq", "peakMiB", "bounds_M");
  {
    // The reference: the lab scan, exact, n = 200.
    const Workspace lab = load_workspace("lab");
    const Localizer L(lab);
    LocalizeOptions lo = o;
    lo.resolution = 200;
    QueryStats st;
    std::vector<MeasurementSet> sets;
    for (int s = 0; s < poses; ++s) sets.push_back(simulate_readings(lab, random_pose(lab, 1000 + s), k, turn, noise, noise, s));
    L.localize(sets[0].measurements, lo);
    for (const MeasurementSet& set : sets) timed_query(L, set, lo, st);
    row("lab (exact)", lab.edges().size(), lab.edges().size(), 0, "certified", 200, st, &L);
  }
  for (const std::string& map : split(maps)) {
    const std::string path = resolve_map(map);
    const std::string stem = std::filesystem::path(path).stem().string();
    reset_peak_rss();
    const auto t0 = Clock::now();
    const OccupancyGrid grid = read_occupancy_yaml(path);
    OccupancyOptions base;
    base.clearance = clearance;
    const MapInterval interval = occupancy_to_map(grid, base);
    const Localizer L(interval);
    L.localize({simulate_readings(interval.nominal(), random_pose(interval.nominal(), 1, &interval), k, turn, 0, 0, 0)
                    .measurements},
               o);  // the per-resolution masks and tables, built once per map
    const double load_ms = ms_of(t0);
    // The stronger readings of the grid a user may choose (proofs/04 C6′, C7), each its own Localizer.
    struct Variant {
      std::string label;
      std::unique_ptr<Localizer> localizer;
      QueryStats stats;
    };
    std::vector<Variant> variants;
    for (const auto& [label, unknown, thin] :
         {std::tuple{"U=obst", UnknownPixels::Obstacle, ThinWalls::MayHaveGaps},
          std::tuple{"solid", UnknownPixels::MayBeFree, ThinWalls::Solid},
          std::tuple{"solid, U=obst", UnknownPixels::Obstacle, ThinWalls::Solid}}) {
      OccupancyOptions v = base;
      v.unknown = unknown;
      v.thin_walls = thin;
      variants.push_back({label, std::make_unique<Localizer>(occupancy_to_map(grid, v).renamed(stem + " (" + label + ")")), {}});
    }
    // With a clearance, also the grid without it, on the same readings.
    if (clearance > 0)
      variants.push_back({"no clearance", std::make_unique<Localizer>(occupancy_to_map(grid).renamed(stem + " (no clearance)")), {}});
    // Four worlds, one per growth t, all holding W⁻'s region.
    const Point2 seed = [&] {
      const Workspace& inner = interval.inner();
      const Pose<double> q = random_pose(inner, 7);
      return Point2{q.x, q.y};
    }();
    std::vector<std::unique_ptr<Localizer>> worlds;
    for (int q = 0; q < 4; ++q) worlds.push_back(std::make_unique<Localizer>(occupancy_world(grid, q, seed)));
    // Each map's index and masks are built before its first timed query, as a robot builds them at
    // start-up (Localizer::prepare).
    for (const Variant& v : variants) v.localizer->prepare(o);
    for (const auto& w : worlds) w->prepare(o);
    QueryStats cert, heur, exact;
    for (int s = 0; s < poses; ++s) {
      const Localizer& world = *worlds[s % 4];
      // With a clearance, a pose that keeps it in the world (C8; its reachability is the map's).
      Pose<double> truth = random_pose(world.workspace(), 2000 + s, &interval);
      for (std::uint64_t a = 1; clearance > 0 && distance_to_walls(world.workspace(), {truth.x, truth.y}) < clearance; ++a)
        truth = random_pose(world.workspace(), 2000 + s + 1000003 * a, &interval);
      const MeasurementSet set = simulate_readings(world.workspace(), truth, k, turn, noise, noise, s);
      if (!queries_dir.empty()) {
        const std::filesystem::path file = std::filesystem::path(queries_dir) / (stem + "_" + std::to_string(s) + ".json");
        std::ofstream q(file);
        q << to_json(set);
        if (!q) throw IoError(file.string() + ": cannot write the pose's readings");
      }
      timed_query(L, set, o, cert);
      for (Variant& v : variants) timed_query(*v.localizer, set, o, v.stats);
      if (heuristic) {
        LocalizeOptions h = o;
        h.mode = Mode::Heuristic;
        timed_query(L, set, h, heur);
      }
      timed_query(world, set, o, exact);
    }
    const std::size_t eo = interval.outer().edges().size(), ei = interval.inner().edges().size();
    row(stem + " (grid)", eo, ei, load_ms, "certified", n, cert, &L);
    for (const Variant& v : variants)
      row(stem + " (grid, " + v.label + ")", v.localizer->map().outer().edges().size() + v.localizer->map().strips().size(),
          v.localizer->map().inner().edges().size(), 0, "certified", n, v.stats, v.localizer.get());
    if (heuristic) row(stem + " (grid)", eo, ei, load_ms, "heuristic", n, heur);
    row(stem + " (world)", worlds[0]->workspace().edges().size(), 0, 0, "certified", n, exact, worlds[0].get());
    auto ratios = [&](const std::string& what, const QueryStats& st) {
      std::printf("%-22s %s: grid/world: voxels %.1fx, components %.1fx (medians)\n", stem.c_str(), what.c_str(),
                  percentile(st.voxels, 0.5) / std::max(1.0, percentile(exact.voxels, 0.5)),
                  percentile(st.components, 0.5) / std::max(1.0, percentile(exact.components, 0.5)));
    };
    std::printf("%-22s load %.0f ms (%zu + %zu edges)\n", stem.c_str(), load_ms, eo, ei);
    ratios("map_server's meaning", cert);
    for (const Variant& v : variants) ratios(v.label, v.stats);
  }
  return 0;
}

// A hall 8 m × 4 m with four pillars placed symmetrically (both mirror axes and the half turn);
// a 10 cm niche in one short wall is the only asymmetry.
Workspace near_symmetric_hall() {
  std::vector<Ring> rings{{{0, 0}, {8, 0}, {8, 1.8}, {8.1, 1.8}, {8.1, 2.2}, {8, 2.2}, {8, 4}, {0, 4}}};
  for (const double x : {2.0, 5.6})
    for (const double y : {1.0, 2.6}) rings.push_back({{x, y}, {x + 0.4, y}, {x + 0.4, y + 0.4}, {x, y + 0.4}});
  Workspace w = Workspace::from_rings(rings);
  w.set_name("hall");
  return w;
}

// Readings until the answer is unique, or until only components no candidate separates remain.
struct ActiveRun {
  int readings = 0;
  bool unique = false, twins = false, truth_always = true;
  std::vector<double> suggest_ms;
  // Oracle only: the fewest components that any kept candidate's true reading leaves as the third
  // reading, the first one a policy chooses (-1 when no third reading was chosen).
  int fewest_at_third = -1;
};

// fixed: the paper's π/4 turns; active: the top of suggest_next; oracle: a bound on any greedy
// rule, which knows the truth and takes the candidate whose reading leaves the fewest components.
enum class Policy { Fixed, Active, Oracle };
const char* to_string(Policy p) { return p == Policy::Fixed ? "fixed" : p == Policy::Active ? "active" : "oracle"; }

struct ActiveSetup {
  LocalizeOptions localize;  // resolution, subdivision, polish
  int max_readings = 8;
  std::string candidates_name = "default";
  std::vector<Motion<double>> candidates = default_candidates();
};

// The default candidates' turns, and moves of up to 1 m forward, back and sideways before each of
// the 24 turns: 407 motions, to see how much farther moves would tell the components apart.
std::vector<Motion<double>> wide_candidates() {
  std::vector<Motion<double>> c;
  for (int k = 1; k < 24; ++k) c.push_back({0, 0, wrap_angle(k * kPi / 12)});
  for (const double d : {-1.0, -0.5, -0.25, -0.1, 0.1, 0.25, 0.5, 1.0})
    for (int k = 0; k < 24; ++k) {
      c.push_back({d, 0, wrap_angle(k * kPi / 12)});
      c.push_back({0, d, wrap_angle(k * kPi / 12)});
    }
  return c;
}

ActiveRun run_policy(const Localizer& L, const Pose<double>& truth, Policy policy, const ActiveSetup& setup) {
  ActiveRun run;
  std::vector<Measurement> rs;
  const LocalizeOptions& o = setup.localize;
  const Grid g(L.map().outer().bbox(), o.resolution);
  auto add = [&](const Motion<double>& m) {
    Measurement x;
    x.motion = m;
    x.distance = L.predicted_reading(truth, m);
    if (!(x.distance > 0)) return false;
    rs.push_back(x);
    return true;
  };
  add({0, 0, 0});
  add({0, 0, kPi / 4});
  for (;;) {
    const Result r = L.localize(rs, o);
    run.readings = static_cast<int>(rs.size());
    run.truth_always = run.truth_always && r.cloud.contains(g.cell_x(truth.x), g.cell_y(truth.y), g.cell_theta(truth.theta));
    if (r.status == Status::Unique) {
      run.unique = true;
      return run;
    }
    if (r.status != Status::Ambiguous) return run;
    SuggestOptions so;
    so.measured = rs;
    const SuggestResult s = L.suggest_next(r, setup.candidates, so);
    run.suggest_ms.push_back(s.time_ms);
    if (s.ranked.empty()) return run;  // no usable candidate: neither unique nor twins
    if (!s.separable) {
      run.twins = true;
      return run;
    }
    if (run.readings >= setup.max_readings) return run;
    // The paper's fixed schedule turns by π/4 each time; the active one takes the top suggestion.
    Motion<double> next = policy == Policy::Fixed ? Motion<double>{0, 0, wrap_angle(run.readings * kPi / 4)} : s.ranked.front().motion;
    if (policy == Policy::Oracle) {
      std::pair<int, std::size_t> best{INT_MAX, SIZE_MAX};
      for (const Suggestion& c : s.ranked) {
        std::vector<Measurement> with = rs;
        with.push_back({});
        with.back().motion = c.motion;
        with.back().distance = L.predicted_reading(truth, c.motion);
        if (!(with.back().distance > 0)) continue;
        const Result after = L.localize(with, o);
        const std::pair<int, std::size_t> left{after.components, after.cloud.size()};
        if (left < best) best = left, next = c.motion;
      }
      if (run.readings == 2 && best.first != INT_MAX) run.fewest_at_third = best.first;
    }
    if (!add(next)) return run;
  }
}

int run_active(const std::string& scenes, const ActiveSetup& setup, int trials, std::uint64_t seed, bool oracle,
               const std::string& csv) {
  const int max_readings = setup.max_readings;
  std::printf("active localization, n = %d, subdivision %d, polish %d, %s candidates (%zu), %d trials per scene, "
              "at most %d readings\n", setup.localize.resolution, setup.localize.subdivision, setup.localize.polish,
              setup.candidates_name.c_str(), setup.candidates.size(), trials, max_readings);
  std::printf("%-11s %-7s %7s %7s %7s %6s %6s %8s %11s %11s   readings: 2 3 4 5 6 7 8 >8\n", "scene", "policy",
              "median", "mean", "success", "unique", "twins", "truth", "suggest_ms", "suggest_max");
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "scene,policy,trial,readings,unique,twins,truth_always,mean_suggest_ms\n";
  }
  for (const std::string& scene : split(scenes)) {
    const Localizer L(scene == "hall" ? near_symmetric_hall() : load_workspace(scene));
    std::vector<Policy> policies{Policy::Fixed, Policy::Active};
    if (oracle) policies.push_back(Policy::Oracle);
    for (const Policy policy : policies) {
      std::vector<double> counts, ms, fewest;
      int unique = 0, twins = 0, truth = 0;
      int hist[8] = {0};
      for (int t = 0; t < trials; ++t) {
        const std::uint64_t s = seed * 7919 + static_cast<std::uint64_t>(t);
        const ActiveRun run = run_policy(L, random_pose(L.workspace(), s), policy, setup);
        const bool done = run.unique || run.twins;
        counts.push_back(done ? run.readings : max_readings + 1);
        unique += run.unique;
        twins += run.twins;
        truth += run.truth_always;
        ++hist[std::clamp(done ? run.readings - 2 : 7, 0, 7)];
        ms.insert(ms.end(), run.suggest_ms.begin(), run.suggest_ms.end());
        if (run.fewest_at_third >= 0) fewest.push_back(run.fewest_at_third);
        if (out) out << csv_field(scene) << "," << to_string(policy) << "," << t << "," << run.readings << "," << run.unique
                     << "," << run.twins << "," << run.truth_always << "," << mean(run.suggest_ms) << "\n" << std::flush;
      }
      if (!isatty(2)) std::fprintf(stderr, "bench: %s %s: %d trials done\n", scene.c_str(), to_string(policy), trials);
      std::fflush(stderr);
      std::printf("%-11s %-7s %7.1f %7.2f %6.0f%% %6d %6d %7.0f%% %11.1f %11.1f   ", scene.c_str(),
                  to_string(policy), percentile(counts, 0.5), mean(counts), 100.0 * (unique + twins) / trials,
                  unique, twins, 100.0 * truth / trials, percentile(ms, 0.5), percentile(ms, 1.0));
      for (int h : hist) std::printf("%d ", h);
      std::printf("\n");
      if (!fewest.empty())
        // No policy over these candidates can end with 3 readings in more runs than this.
        std::printf("%-11s %-7s third reading: some candidate leaves 1 component in %d of %zu runs; fewest left: "
                    "median %.1f, max %.0f\n", "", "bound", static_cast<int>(std::count(fewest.begin(), fewest.end(), 1.0)),
                    fewest.size(), percentile(fewest, 0.5), percentile(fewest, 1.0));
      std::fflush(stdout);
    }
  }
  return 0;
}

}  // namespace

int run_bench(int, const std::vector<std::string>& args) {
  CLI::App app{"Table I reproduction (both modes), --speed, --active", "fdml bench"};
  std::string scenes = "square-room,lab,floor-plan,random", resolutions = "50,75,100,125,150,175,200",
              modes = "certified,heuristic", csv, plots;
  int trials = 100, k = 6, dense_n = 0;
  std::uint64_t seed = 1;
  bool quick = false, speed = false;
  std::string map = "lab";
  // --active and --speed have defaults of their own for the options not given (given ones are
  // taken as they are, also when equal to the Table I defaults).
  const CLI::Option* scenes_given = app.add_option("--scenes", scenes, "comma-separated: square-room, lab, floor-plan, random, or map files");
  const CLI::Option* resolutions_given = app.add_option("--resolutions", resolutions, "comma-separated n values");
  const CLI::Option* trials_given = app.add_option("--trials", trials, "trials per cell")->check(CLI::Range(1, 1000000));
  app.add_option("--k", k, "readings per trial");
  double turn = kPi / 4;
  app.add_option("--turn", turn, "--real-maps: turn between readings (rad); 2*pi/k: the beams of one scan");
  app.add_option("--modes", modes, "certified,heuristic");
  app.add_option("--seed", seed, "seed of poses and random scenes");
  app.add_option("--csv", csv, "write the per-cell table as CSV");
  app.add_option("--plots", plots, "write SVG plots into this folder");
  app.add_flag("--quick", quick, "a small grid (n = 50, 100; 3 trials) for CI");
  app.add_flag("--speed", speed, "query-time benchmark of the certified mode instead");
  bool real_maps = false;
  std::string maps = "ros/depot.yaml,ros/tb3_sandbox.yaml,ros/aws_small_warehouse.yaml,ros/warehouse.yaml";
  app.add_flag("--real-maps", real_maps, "occupancy grids against worlds whose wall faces lie inside their occupied pixels");
  app.add_option("--maps", maps, "--real-maps: comma-separated map_server YAML files (default: the bundled ROS maps)");
  double clearance = 0;
  app.add_option("--clearance", clearance, "--real-maps: the grids read with this clearance (m), truths keep it")
      ->check(CLI::Range(0.0, 100.0));
  std::string queries_dir;
  app.add_option("--save-queries", queries_dir,
                 "--real-maps: write each pose's readings and truth to this folder as MAP_POSE.json (for fdml localize)");
  app.add_option("--map", map, "--speed: the scene");
  const CLI::Option* poses_given =
      app.add_option("--poses", trials, "--speed: number of poses (alias of --trials)")->check(CLI::Range(1, 1000000));
  app.add_option("--dense", dense_n, "--speed: also time the dense classification at this n");
  bool active = false;
  int max_readings = 8;
  app.add_flag("--active", active, "closed-loop active localization vs the fixed pi/4 schedule");
  app.add_option("--max-readings", max_readings, "--active: give up after this many readings")->check(CLI::Range(2, 32));
  bool oracle = false;
  int subdivision = 1, polish = LocalizeOptions{}.polish;
  app.add_option("--subdivide", subdivision, "--active: localize with sub-voxels (LocalizeOptions::subdivision)");
  app.add_option("--polish", polish, "certified queries: LocalizeOptions::polish (1 = off, the plain classifier)");
  bool no_map_index = false;
  app.add_flag("--no-map-index", no_map_index, "--speed, --real-maps: classify without the maps' index of edge lists (for comparison)");
  bool no_annulus = false, no_slabs = false, no_reach = false;
  app.add_flag("--no-annulus", no_annulus, "--speed, --real-maps: classify without the annulus test (proofs/03 E11; for comparison)");
  app.add_flag("--no-slabs", no_slabs, "--speed, --real-maps: classify without the joint slab test (proofs/03 E12; for comparison)");
  app.add_flag("--no-reach-table", no_reach,
               "--speed, --real-maps: classify without the maps' tables of where h may reach (proofs/04 C10; for comparison)");
  std::string candidates = "default";
  app.add_option("--candidates", candidates, "--active: default (suggest's) or wide (moves of up to 1 m, sideways too)");
  app.add_flag("--oracle", oracle, "--active: also the greedy bound that knows the truth (a localize per candidate)");
  std::string replot;
  app.add_option("--replot", replot, "redraw the --plots from a CSV written by an earlier run");
  int threads = 0;
  app.add_option("--threads", threads, "worker threads (0 = all cores; also accepted before 'bench')")
      ->check(CLI::Range(0, 65536));
  std::vector<std::string> rev(args.rbegin(), args.rend());
  try {
    app.parse(rev);
  } catch (const CLI::ParseError& e) {
    return exit_after_parse(app, e);
  }
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
  if (!replot.empty()) {
    write_plots(plots.empty() ? "." : plots, read_points(replot));
    return 0;
  }
  const bool default_res = resolutions_given->count() == 0;
  LocalizeOptions classifier;
  classifier.polish = polish;
  classifier.map_index = !no_map_index;
  classifier.annulus = !no_annulus;
  classifier.slabs = !no_slabs;
  classifier.reach_table = !no_reach;
  const bool default_trials = trials_given->count() == 0 && poses_given->count() == 0;
  if (active) {
    ActiveSetup setup;
    const std::vector<int> ns = default_res ? std::vector<int>{128} : parse_resolutions(resolutions);
    if (ns.size() != 1) throw InvalidMeasurement("bench --active --resolutions: one n, found '" + resolutions + "'");
    setup.localize.resolution = ns.front();
    setup.localize.subdivision = subdivision;
    setup.localize.polish = polish;
    setup.max_readings = max_readings;
    if (candidates == "wide") setup.candidates = wide_candidates();
    else if (candidates != "default")
      throw InvalidMeasurement("bench --candidates: expected default or wide, found '" + candidates + "'");
    setup.candidates_name = candidates;
    return run_active(scenes_given->count() == 0 ? "floor-plan,lab,square-room,hall" : scenes, setup,
                      default_trials ? 30 : trials, seed, oracle, csv);
  }
  if (real_maps) {
    const std::vector<int> ns = default_res ? std::vector<int>{256} : parse_resolutions(resolutions);
    if (ns.size() != 1) throw InvalidMeasurement("bench --real-maps --resolutions: one n, found '" + resolutions + "'");
    bool heuristic = false;
    for (const std::string& m : split(modes)) heuristic = heuristic || parse_mode(m) == Mode::Heuristic;
    return run_real_maps(maps, ns.front(), default_trials ? 20 : trials, k, turn, classifier, heuristic, clearance, csv, queries_dir);
  }
  if (speed)
    return run_speed(map, default_res ? "200,256,512,1024" : resolutions, default_trials ? 20 : trials, k, dense_n,
                     classifier, csv);
  if (quick) {
    resolutions = "50,100";
    trials = 3;
  }
  const std::vector<std::string> scene_list = split(scenes), mode_list = split(modes);
  const std::vector<int> res_list = parse_resolutions(resolutions);
  std::vector<Cell> cells;
  const long n_cells = static_cast<long>(scene_list.size() * res_list.size() * mode_list.size());
  Progress progress(n_cells * trials);
  // The CSV gets each cell's row as soon as it is measured: an interrupted run keeps them.
  std::ofstream csv_out;
  if (!csv.empty()) {
    csv_out.open(csv);
    if (!csv_out) throw IoError(csv + ": cannot write");
    csv_out << "scene,mode,n,trials,w_success,l_success,mean_w_error,mean_estimates,truth_in_cloud,budget_exceeded,"
               "median_ms,p95_ms,peak_rss_mib,ub\n" << std::flush;
  }
  for (const std::string& scene : scene_list) {
    const bool random = scene == "random";
    std::unique_ptr<Localizer> fixed;
    if (!random) fixed = std::make_unique<Localizer>(load_workspace(scene));
    for (const int n : res_list) {
      for (const std::string& mode : mode_list) {
        Cell c;
        c.scene = scene;
        c.mode = mode;
        c.n = n;
        reset_peak_rss();
        for (int t = 0; t < trials; ++t) {
          // The same poses (and random scenes) for every n and mode.
          const std::uint64_t s = seed * 1000003 + static_cast<std::uint64_t>(t);
          std::unique_ptr<Localizer> fresh;
          if (random) fresh = std::make_unique<Localizer>(generate_scene(s));
          const Localizer& L = random ? *fresh : *fixed;
          const Workspace& w = L.workspace();
          const MeasurementSet set = simulate_readings(w, random_pose(w, s), k, kPi / 4, 0, 0, s);
          LocalizeOptions o;
          o.resolution = n;
          o.mode = parse_mode(mode);
          o.polish = polish;
          const auto t0 = Clock::now();
          const Result r = L.localize(set.measurements, o);
          c.time_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
          ++c.trials;
          if (r.status == Status::BudgetExceeded) ++c.budget;
          const Grid g(w.bbox(), n);
          c.truth_in += r.cloud.contains(g.cell_x(set.truth->x), g.cell_y(set.truth->y), g.cell_theta(set.truth->theta));
          c.estimates.push_back(static_cast<double>(r.estimates.size()));
          if (!r.estimates.empty()) {
            double best = 1e300;
            for (const Estimate& e : r.estimates) best = std::min(best, unit_error(e.pose, *set.truth, w.bbox()));
            const double lerr = unit_error(r.estimates[0].pose, *set.truth, w.bbox());
            c.w_err.push_back(best);
            c.l_err.push_back(lerr);
            c.w_success += best < 2 * ub(n);
            c.l_success += lerr < 2 * ub(n);
          }
          progress.step(scene + " n=" + std::to_string(n) + " " + mode);
        }
        c.peak_kib = peak_rss_kib();
        if (csv_out)
          csv_out << csv_field(c.scene) << "," << c.mode << "," << c.n << "," << c.trials << "," << 1.0 * c.w_success / c.trials
                  << "," << 1.0 * c.l_success / c.trials << "," << mean(c.w_err) << "," << mean(c.estimates) << ","
                  << 1.0 * c.truth_in / c.trials << "," << c.budget << "," << percentile(c.time_ms, 0.5) << ","
                  << percentile(c.time_ms, 0.95) << "," << c.peak_kib / 1024.0 << "," << ub(c.n) << "\n" << std::flush;
        cells.push_back(std::move(c));
        progress.cell_done(scene + " n=" + std::to_string(n) + " " + mode, static_cast<long>(cells.size()), n_cells);
      }
    }
  }
  std::printf("%-12s %-10s %4s %7s %7s %9s %9s %7s %8s %10s %10s %9s\n", "scene", "mode", "n", "W-succ", "L-succ",
              "W-error", "estimates", "truth", "budget", "median_ms", "p95_ms", "peak_MiB");
  for (const Cell& c : cells)
    std::printf("%-12s %-10s %4d %6.1f%% %6.1f%% %9.4f %9.2f %6.1f%% %8d %10.2f %10.2f %9.1f\n", c.scene.c_str(),
                c.mode.c_str(), c.n, 100.0 * c.w_success / c.trials, 100.0 * c.l_success / c.trials, mean(c.w_err),
                mean(c.estimates), 100.0 * c.truth_in / c.trials, c.budget, percentile(c.time_ms, 0.5),
                percentile(c.time_ms, 0.95), c.peak_kib / 1024.0);
  // Certified vs heuristic speed, per scene and n, from this run.
  std::map<std::pair<std::string, int>, std::map<std::string, double>> med;
  for (const Cell& c : cells) med[{c.scene, c.n}][c.mode] = percentile(c.time_ms, 0.5);
  bool header = false;
  for (const auto& [key, m] : med)
    if (m.count("certified") && m.count("heuristic")) {
      if (!header) std::printf("\nspeed ratio heuristic/certified (median query time, this run):\n");
      header = true;
      std::printf("%-12s n=%4d  %8.1fx\n", key.first.c_str(), key.second, m.at("heuristic") / m.at("certified"));
    }
  if (!plots.empty()) {
    std::vector<Point> points;
    for (const Cell& c : cells)
      points.push_back({c.scene, c.mode, c.n, mean(c.w_err), percentile(c.time_ms, 0.5), 1.0 * c.w_success / c.trials,
                        1.0 * c.l_success / c.trials});
    write_plots(plots, points);
  }
  return 0;
}

}  // namespace fdml::cli
