#include "fdml/localize/localizer.hpp"

#include "common/parallel.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <numbers>

#include "cspace/heuristic.hpp"
#ifdef FDML_HAVE_OPENCL
#include "opencl/corner_sampler.hpp"
#endif
#include "cspace/refine.hpp"
#include "localize/reading_interval.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/ray_shooter.hpp"

namespace fdml {

const char* to_string(Mode m) { return m == Mode::Certified ? "certified" : "heuristic"; }
Mode parse_mode(const std::string& name) {
  if (name == "certified") return Mode::Certified;
  if (name == "heuristic") return Mode::Heuristic;
  throw InvalidMeasurement("mode: unknown mode '" + name + "' (expected certified or heuristic)");
}

const char* to_string(Status s) {
  switch (s) {
    case Status::Unique: return "unique";
    case Status::Ambiguous: return "ambiguous";
    case Status::Inconsistent: return "inconsistent";
    case Status::BudgetExceeded: return "budget_exceeded";
  }
  return "?";
}

std::array<double, 6> voxel_bounds(const BBox2& b, int n, int i, int j, int k) {
  const double cw = b.width() / n, ch = b.height() / n, ct = 2 * std::numbers::pi / n;
  return {b.xmin + i * cw, b.xmin + (i + 1) * cw, b.ymin + j * ch, b.ymin + (j + 1) * ch,
          -std::numbers::pi + k * ct, -std::numbers::pi + (k + 1) * ct};
}

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Bytes per surviving voxel across refinement, components and estimates (key, parent, label).
constexpr double kBytesPerVoxel = 48;
// Sub-voxel grids of LocalizeOptions::polish stay at most this fine (heading tables of this size).
constexpr int kMaxPolishCells = 8192;
// Their masks stay at most this fine: (2049)² prefix sums, 16 MiB.
constexpr int kMaxPolishMaskCells = 2048;

// Sub-voxels per voxel and axis that polish uses on a grid of `cells` cells.
// `max_cells`: Grid::max_cells of the map, which sub-voxel grids respect too.
int polish_factor(int cells, int polish, int max_cells) {
  return std::min(polish, std::max(1, std::min(kMaxPolishCells, max_cells) / cells));
}

// The largest Q dividing P with cells·Q ≤ kMaxPolishMaskCells whose masks (`masks` of them) take
// at most an eighth of the memory budget: polish's masks have cells·Q cells. They only speed it up.
int polish_mask_factor(int cells, int P, const LocalizeOptions& o, int masks) {
  const double budget = o.memory_budget_mib * 1024 * 1024 / 8;
  int Q = P;
  while (Q > 1 && (cells * Q > kMaxPolishMaskCells || P % Q != 0 || masks * CellMask::bytes_needed(cells * Q) > budget)) --Q;
  return Q;
}

std::string format_ms(double ms) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", ms);
  return buf;
}

struct GridData {
  Grid grid;
  CellMask mask;      // may meet W⁺
  CellMask band;      // may meet W⁺ \ W⁻ (map intervals only)
  CellMask position;  // may meet the robot's positions (maps that bound them only)
};

}  // namespace

detail::Reading detail::reading_interval(const Measurement& m, const LocalizeOptions& o) {
  RoundingGuard guard;
  const double abs_tol = std::isnan(m.tolerance) ? o.tolerance : m.tolerance;
  if (m.no_return()) return {(Interval(m.max_range) - abs_tol).inf(), std::numeric_limits<double>::infinity()};
  const double eps = (Interval(abs_tol) + Interval(o.relative_tolerance) * m.distance).sup();
  return {(Interval(m.distance) - eps).inf(), (Interval(m.distance) + eps).sup()};
}

bool opencl_available() {
#ifdef FDML_HAVE_OPENCL
  return detail::opencl_available();
#else
  return false;
#endif
}

struct Localizer::Impl {
  MapInterval map;
  const Workspace& w;  // the nominal map: predictions, losses and the heuristic mode
  RayShooter shooter;
  std::vector<detail::EdgeData> edges;        // W⁺
  std::vector<detail::EdgeData> inner_edges;  // W⁻ when the map is an interval
  std::vector<detail::EdgeData> entry_edges;  // W⁻'s edges reversed
  mutable std::mutex cache_mutex;
  mutable std::map<int, std::shared_ptr<const GridData>> grids;
  mutable std::map<int, std::shared_ptr<const Grid>> polish_grids;  // sub-voxel grids finer than polish's masks (kMaxPolishMaskCells)
  // Heading tables by (n, dx, dy, dθ, δθ): a robot (and suggest_next) asks for the same motions
  // again and again, and a table costs O(n) rigorous evaluations.
  mutable std::map<std::array<double, 5>, std::shared_ptr<const HeadingTable>> tables;
  static constexpr std::size_t kMaxTables = 4096;

  std::shared_ptr<const HeadingTable> table_for(int n, const Motion<double>& g, double dtheta_tol) const {
    const std::array<double, 5> key{static_cast<double>(n), g.dx, g.dy, g.dtheta, dtheta_tol};
    {
      std::lock_guard lock(cache_mutex);
      if (const auto it = tables.find(key); it != tables.end()) return it->second;
    }
    // A turn and a move: their parts are tables of their own (of the turn, and of the move with
    // no turn), built once for all the motions that share them.
    auto t = g.dtheta != 0 && (g.dx != 0 || g.dy != 0)
                 ? std::make_shared<const HeadingTable>(combine_heading_tables(
                       *table_for(n, {0, 0, g.dtheta}, dtheta_tol), *table_for(n, {g.dx, g.dy, 0}, 0)))
                 : std::make_shared<const HeadingTable>(make_heading_table(n, g.dx, g.dy, g.dtheta, dtheta_tol));
    std::lock_guard lock(cache_mutex);
    if (tables.size() >= kMaxTables) tables.clear();
    tables.emplace(key, t);
    return t;
  }
#ifdef FDML_HAVE_OPENCL
  mutable std::unique_ptr<detail::OpenClCornerSampler> device;
  const detail::OpenClCornerSampler* opencl() const {
    std::lock_guard lock(cache_mutex);
    if (!device) device = std::make_unique<detail::OpenClCornerSampler>();
    return device.get();
  }
#endif

  explicit Impl(MapInterval m) : map(std::move(m)), w(map.nominal()), shooter(w) {
    RoundingGuard guard;
    edges = detail::make_edge_data(map.outer());
    detail::append_two_sided(map.walls(), edges);
    if (!map.exact()) {
      inner_edges = detail::make_edge_data(map.inner());
      entry_edges = detail::reversed_edges(inner_edges);
    }
  }

  const int max_cells = Grid::max_cells(map.outer().bbox());

  // Grids finer than the arithmetic resolves on this map are refused rather than trusted.
  void check_cells(int cells) const {
    if (cells <= max_cells) return;
    const BBox2& b = map.outer().bbox();
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "%s: %d cells per axis make a cell of %.3g x %.3g, finer than the double arithmetic resolves at "
                  "coordinates up to %.3g (a cell must be at least 1e-9 of them): use a resolution of at most %d, "
                  "or translate the map nearer the origin",
                  map.outer().name().c_str(), cells, b.width() / cells, b.height() / cells,
                  b.magnitude(), max_cells);
    throw InvalidWorkspace(buf);
  }

  // Per-resolution data, at most four resolutions kept.
  template <class T, class Make>
  std::shared_ptr<const T> cached(std::map<int, std::shared_ptr<const T>>& cache, int n, Make make) const {
    std::lock_guard lock(cache_mutex);
    if (const auto it = cache.find(n); it != cache.end()) return it->second;
    if (cache.size() >= 4) cache.erase(cache.begin());
    return cache[n] = make();
  }

  std::shared_ptr<const GridData> grid_for(int n) const {
    return cached(grids, n, [&] {
      Grid g(map.outer().bbox(), n);
      const CellWindow all = CellMask::all(g);
      return masks_over(std::move(g), all);
    });
  }

  std::shared_ptr<const GridData> masks_over(Grid g, CellWindow window) const {
    auto [mask, band] = map.exact() ? std::pair{CellMask(map.outer(), g, window), CellMask()}
                                    : CellMask::outer_and_band(map.inner(), map.outer(), g, window);
    CellMask position = map.positions() ? CellMask(*map.positions(), g, window) : CellMask();
    return std::make_shared<const GridData>(GridData{std::move(g), std::move(mask), std::move(band), std::move(position)});
  }

  // Polish's masks of N cells per axis: the cached ones of the whole grid if there are, else those
  // of the cells that a sensor of a pose in `spans` (index boxes of n voxels per axis) may reach
  // under the readings' motions. A one-shot query with a few small components need not pay for a
  // mask of the whole map; cells outside the window count as marked.
  std::shared_ptr<const GridData> polish_masks(int N, int n, const std::vector<detail::Box>& spans,
                                               const std::vector<Measurement>& rs, const LocalizeOptions& o) const {
    {
      std::lock_guard lock(cache_mutex);
      if (const auto it = grids.find(N); it != grids.end()) return it->second;
    }
    double reach = 0;
    for (const Measurement& m : rs) reach = std::max(reach, std::hypot(m.motion.dx, m.motion.dy));
    // Enclosures of the sensor offset over a voxel's headings may overshoot it by about its
    // angular width: 8/n > 2π/n.
    reach = reach * (1 + 8.0 / n) + o.motion_tolerance_xy;
    const BBox2& b = map.outer().bbox();
    const int rx = static_cast<int>(std::min(std::ceil(reach / (b.width() / N)), double(N))) + 2;
    const int ry = static_cast<int>(std::min(std::ceil(reach / (b.height() / N)), double(N))) + 2;
    const int c = N / n;
    CellWindow win{N, 0, N, 0};
    for (const detail::Box& s : spans)
      if (s.i1 > 0) {
        win = {std::min(win.i0, s.i0 * c - rx), std::max(win.i1, s.i1 * c + rx), std::min(win.j0, s.j0 * c - ry),
               std::max(win.j1, s.j1 * c + ry)};
      }
    win = {std::max(win.i0, 0), std::min(win.i1, N), std::max(win.j0, 0), std::min(win.j1, N)};
    if (4.0 * std::max(win.i1 - win.i0, 0) * std::max(win.j1 - win.j0, 0) >= double(N) * N) return grid_for(N);
    return masks_over(*polish_grid_for(N), win);
  }

  // A grid's exact boundaries cost O(n) rational operations: built once per resolution.
  std::shared_ptr<const Grid> polish_grid_for(int n) const {
    return cached(polish_grids, n, [&] { return std::make_shared<const Grid>(map.outer().bbox(), n); });
  }

  // LocalizeOptions::polish on the cloud of `res` (classified on gd's grid, s = gd.n / n cells
  // per voxel and axis): the voxels of small components need one sub-voxel of s·P per axis that
  // fits every reading; the labels are those of res.cloud and are updated. Proof: proofs/05 Theorem P.
  void polish(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o, const GridData& gd,
              std::chrono::steady_clock::time_point deadline) const {
    const int n = res.resolution, s = gd.grid.n() / n;
    const int P = polish_factor(gd.grid.n(), o.polish, max_cells);
    if (P <= 1 || res.cloud.empty()) return;
    std::vector<std::size_t> size(res.components, 0);
    for (const int l : res.labels) ++size[l];
    std::vector<std::size_t> asked;
    for (std::size_t v = 0; v < res.cloud.size(); ++v)
      if (size[res.labels[v]] <= o.polish_max_voxels) asked.push_back(v);
    if (asked.empty()) return;
    // Each component's index box, classified once: its edge lists start the search of each of
    // its voxels, instead of every edge of the map.
    std::vector<detail::Box> span(res.components, detail::Box{n, 0, n, 0, n, 0});  // empty until a voxel joins
    for (const std::size_t v : asked) {
      const VoxelIndex x = VoxelCloud::index_of(res.cloud.keys()[v]);
      detail::Box& b = span[res.labels[v]];
      b = {std::min(b.i0, x.i), std::max(b.i1, x.i + 1), std::min(b.j0, x.j), std::max(b.j1, x.j + 1),
           std::min(b.k0, x.k), std::max(b.k1, x.k + 1)};
    }
    LocalizeOptions finer = o;
    finer.resolution = gd.grid.n() * P;
    // Masks as fine as memory allows (cells of gd.n·Q, Q | P): a sub-voxel whose sensor cell meets
    // W only where no pose of the sub-voxel puts it goes at this scale, not at the voxel's.
    const int Q = polish_mask_factor(gd.grid.n(), P, o, map.exact() ? 1 : map.positions() ? 3 : 2);
    const auto masks = Q > 1 ? polish_masks(gd.grid.n() * Q, n, span, rs, o) : nullptr;
    const auto grid = Q == P ? nullptr : polish_grid_for(finer.resolution);
    const detail::Problem p = problem(rs, finer, masks ? *masks : gd, grid.get());
    const int c = s * P;  // sub-voxels per voxel and axis
    std::vector<int> labels;
    for (int l = 0; l < res.components; ++l)
      if (span[l].i1 > 0) labels.push_back(l);
    std::vector<detail::BoxLists> within(res.components);
    std::vector<char> use_lists(res.components, 0);
    detail::parallel_for(std::size_t{0}, labels.size(), [&](std::size_t a) {
      const int l = labels[a];
      const detail::Box& b = span[l];
      // A component across θ = ±π spans the whole θ range here: every edge is about as short a list.
      // A box that its voxels survived in is not discarded (nested boxes, nested enclosures); if it
      // were, the voxels' own searches would still decide.
      if (2 * (b.k1 - b.k0) <= n)
        use_lists[l] = detail::box_lists(p, {b.i0 * c, b.i1 * c, b.j0 * c, b.j1 * c, b.k0 * c, b.k1 * c}, within[l]);
    });
    std::vector<char> keep(res.cloud.size(), 1);
    detail::parallel_for(std::size_t{0}, asked.size(), [&](std::size_t a) {
      if (Clock::now() > deadline) return;  // the voxels not tested stay: the cloud is still certified
      const int l = res.labels[asked[a]];
      const VoxelIndex x = VoxelCloud::index_of(res.cloud.keys()[asked[a]]);
      keep[asked[a]] = detail::any_survivor(p, {x.i * c, x.i * c + c, x.j * c, x.j * c + c, x.k * c, x.k * c + c},
                                            o.polish_max_boxes, use_lists[l] ? &within[l] : nullptr);
    });
    if (std::find(keep.begin(), keep.end(), 0) == keep.end()) return;
    std::vector<std::uint64_t> kept;
    kept.reserve(res.cloud.size());
    for (std::size_t v = 0; v < res.cloud.size(); ++v)
      if (keep[v]) kept.push_back(res.cloud.keys()[v]);
    res.cloud = VoxelCloud(n, std::move(kept));
    res.labels = res.cloud.components(res.components);
  }

  // A pose whose position or one of whose sensor positions is outside W reads nothing: its loss
  // (rays shot from outside) means nothing, so it cannot be an estimate.
  bool feasible(const Pose<double>& q, const std::vector<Measurement>& rs) const {
    if (w.locate({q.x, q.y}) == Location::Outside) return false;
    for (const Measurement& m : rs) {
      const Pose<double> s = compose(q, m.motion);
      if (w.locate({s.x, s.y}) == Location::Outside) return false;
    }
    return true;
  }

  // How far the pose's position and sensor positions lie outside W, summed (0: feasible).
  double outside_by(const Pose<double>& q, const std::vector<Measurement>& rs) const {
    auto gap = [&](Point2 p) {
      if (w.locate(p) != Location::Outside) return 0.0;
      double d2 = INFINITY;
      for (const Edge& e : w.edges()) {
        const double ex = e.b.x - e.a.x, ey = e.b.y - e.a.y, len2 = ex * ex + ey * ey;
        const double t = len2 > 0 ? std::clamp(((p.x - e.a.x) * ex + (p.y - e.a.y) * ey) / len2, 0.0, 1.0) : 0.0;
        const double dx = e.a.x + t * ex - p.x, dy = e.a.y + t * ey - p.y;
        d2 = std::min(d2, dx * dx + dy * dy);
      }
      return std::sqrt(d2) + 1e-300;  // never 0 for a point outside
    };
    double out = gap({q.x, q.y});
    for (const Measurement& m : rs) {
      const Pose<double> s = compose(q, m.motion);
      out += gap({s.x, s.y});
    }
    return out;
  }

  double reading_of(const Pose<double>& q, const Motion<double>& g) const {
    const Pose<double> s = compose(q, g);
    return shooter.shoot({s.x, s.y}, s.theta).distance;
  }

  double loss(const Pose<double>& q, const std::vector<Measurement>& rs) const {
    double l = 0;
    for (const Measurement& m : rs) {
      const double h = reading_of(q, m.motion);
      const double r = m.no_return() ? std::max(0.0, m.max_range - h) : m.distance - h;
      l += r * r;
    }
    return l;
  }

  // `grid`, when given, is a grid of o.resolution cells nested in gd's (see Problem::mask_scale).
  detail::Problem problem(const std::vector<Measurement>& rs, const LocalizeOptions& o, const GridData& gd,
                          const Grid* grid = nullptr) const {
    detail::Problem p;
    p.edges = &edges;
    p.grid = grid ? grid : &gd.grid;
    p.mask_scale = grid ? grid->n() / gd.grid.n() : 1;
    p.mask = &gd.mask;
    if (map.positions()) p.position = &gd.position;
    if (!map.exact()) {
      p.inner_edges = &inner_edges;
      p.entry_edges = &entry_edges;
      p.band = &gd.band;
    }
    p.pos_tol = o.motion_tolerance_xy;
    p.max_outliers = o.max_outliers;
    p.prune = o.prune_edges;
    p.measurements.resize(rs.size());
    detail::parallel_for(std::size_t{0}, rs.size(), [&](std::size_t i) {
      const Measurement& m = rs[i];
      p.measurements[i] = {*table_for(o.resolution, m.motion, o.motion_tolerance_theta), detail::reading_interval(m, o)};
    });
    return p;
  }
};

namespace {

void check_resolution(int n) {
  if (n < 4 || n > (1 << 21)) throw InvalidMeasurement("resolution: " + std::to_string(n) + " is out of range [4, 2097152]");
}

void validate(const std::vector<Measurement>& rs, const LocalizeOptions& o) {
  if (rs.empty()) throw InvalidMeasurement("measurements: the set is empty (at least one reading is needed)");
  if (rs.size() > 32) throw InvalidMeasurement("measurements: at most 32 readings are supported");
  check_resolution(o.resolution);
  auto bad = [](double v) { return !std::isfinite(v); };
  if (bad(o.tolerance) || o.tolerance < 0) throw InvalidMeasurement("tolerance: must be finite and ≥ 0");
  if (bad(o.relative_tolerance) || o.relative_tolerance < 0)
    throw InvalidMeasurement("relative tolerance: must be finite and ≥ 0");
  if (bad(o.motion_tolerance_xy) || o.motion_tolerance_xy < 0 || bad(o.motion_tolerance_theta) ||
      o.motion_tolerance_theta < 0)
    throw InvalidMeasurement("motion tolerance: must be finite and ≥ 0");
  if (o.max_outliers < 0) throw InvalidMeasurement("max_outliers: must be ≥ 0");
  // Infinity is allowed: no limit.
  if (!(o.time_budget_ms > 0)) throw InvalidMeasurement("time budget: must be > 0 ms");
  if (!(o.memory_budget_mib > 0)) throw InvalidMeasurement("memory budget: must be > 0 MiB");
  for (std::size_t i = 0; i < rs.size(); ++i) {
    const Measurement& m = rs[i];
    const std::string where = "measurements[" + std::to_string(i) + "]";
    if (bad(m.motion.dx) || bad(m.motion.dy) || bad(m.motion.dtheta))
      throw InvalidMeasurement(where + ".motion: non-finite value");
    if (std::abs(m.motion.dx) > kMaxMotionStep || std::abs(m.motion.dy) > kMaxMotionStep)
      throw InvalidMeasurement(where + ".motion: a move above 1e150");
    if (std::abs(m.motion.dtheta) > kMaxMotionTurn) throw InvalidMeasurement(where + ".motion: a turn above 1e6 rad");
    if (!std::isnan(m.tolerance) && (bad(m.tolerance) || m.tolerance < 0))
      throw InvalidMeasurement(where + ".tolerance: must be finite and ≥ 0");
    if (!(m.max_range > 0)) throw InvalidMeasurement(where + ".max_range: must be > 0");
    if (m.no_return()) {
      if (bad(m.max_range)) throw InvalidMeasurement(where + ".distance: a 'no return' reading needs a finite max_range");
    } else {
      if (bad(m.distance)) throw InvalidMeasurement(where + ".distance: non-finite value");
      if (m.distance < 0) throw InvalidMeasurement(where + ".distance: must be ≥ 0");
    }
  }
  if (o.subdivision < 1 || o.subdivision > 8)
    throw InvalidMeasurement("subdivision: " + std::to_string(o.subdivision) + " is out of range [1, 8]");
  if (static_cast<long>(o.resolution) * o.subdivision > (1 << 21))
    throw InvalidMeasurement("subdivision: resolution × subdivision exceeds 2097152");
  if (o.polish < 1 || o.polish > 64) throw InvalidMeasurement("polish: " + std::to_string(o.polish) + " is out of range [1, 64]");
  if (o.polish_max_boxes < 0)
    throw InvalidMeasurement("polish_max_boxes: " + std::to_string(o.polish_max_boxes) + " is negative");
  if (o.mode == Mode::Heuristic && o.subdivision > 1)
    throw InvalidMeasurement("mode: 'heuristic' samples corners of the voxels themselves (subdivision is certified only)");
  if (o.device == Device::OpenCl && o.mode != Mode::Heuristic)
    throw InvalidMeasurement("device: OpenCL runs the heuristic mode's corner sampling only (use --mode heuristic)");
  if (o.mode == Mode::Heuristic && (o.max_outliers > 0 || o.motion_tolerance_xy > 0 || o.motion_tolerance_theta > 0))
    throw InvalidMeasurement("mode: 'heuristic' supports neither max_outliers nor motion tolerances (use certified)");
}

}  // namespace

Localizer::Localizer(Workspace w) : Localizer(MapInterval(std::move(w))) {}

Localizer::Localizer(MapInterval map) : impl_(std::make_unique<Impl>(std::move(map))) {
  check_rounding_on_every_thread();
}
Localizer::~Localizer() = default;
Localizer::Localizer(Localizer&&) noexcept = default;
Localizer& Localizer::operator=(Localizer&&) noexcept = default;

const Workspace& Localizer::workspace() const { return impl_->w; }
const MapInterval& Localizer::map() const { return impl_->map; }

double Localizer::predicted_reading(const Pose<double>& q, const Motion<double>& g) const {
  const Pose<double> s = compose(q, g);
  if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.theta) || impl_->w.locate({s.x, s.y}) == Location::Outside)
    return std::numeric_limits<double>::quiet_NaN();
  return impl_->reading_of(q, g);
}

double Localizer::loss(const Pose<double>& q, const std::vector<Measurement>& rs) const { return impl_->loss(q, rs); }

VoxelCloud Localizer::classify_dense(const std::vector<Measurement>& rs, const LocalizeOptions& o) const {
  validate(rs, o);
  const auto gd = impl_->grid_for(o.resolution);
  const detail::Problem p = impl_->problem(rs, o, *gd);
  return VoxelCloud(o.resolution, detail::classify_dense(p));
}

Result Localizer::localize(const std::vector<Measurement>& rs, const LocalizeOptions& o) const {
  const auto t0 = Clock::now();
  validate(rs, o);
  check_rounding_on_every_thread();
  const int n = o.resolution;
  const double budget = o.memory_budget_mib * 1024 * 1024;
  const int cells = n * o.subdivision;
  const int masks = impl_->map.exact() ? 1 : impl_->map.positions() ? 3 : 2;
  impl_->check_cells(cells);
  const int P = o.polish > 1 ? polish_factor(cells, o.polish, impl_->max_cells) : 1, Q = polish_mask_factor(cells, P, o, masks);
  const double fixed = o.mode == Mode::Heuristic
                           ? 6.0 * (n + 1.0) * (n + 1.0) * (n + 1.0)  // flag bytes per voxel and corner
                           : masks * (CellMask::bytes_needed(cells) + (Q > 1 ? CellMask::bytes_needed(cells * Q) : 0)) +
                                 64.0 * cells * rs.size() * (std::log2(cells) + 4);
  if (fixed > budget)
    throw ResourceLimit("resolution " + std::to_string(n) + " needs " + std::to_string(static_cast<long>(fixed / 1048576)) +
                        " MiB for its tables, over the memory budget of " +
                        std::to_string(static_cast<long>(o.memory_budget_mib)) + " MiB");
  Result res;
  res.mode = o.mode;
  res.resolution = n;
  res.readings = static_cast<int>(rs.size());
  res.positions = impl_->map.positions_note();
  const auto gd = impl_->grid_for(n);
  // Budgets beyond a century are no limit (and would overflow the clock's count).
  const auto deadline = o.time_budget_ms < 3e12 ? t0 + std::chrono::microseconds(static_cast<long long>(o.time_budget_ms * 1000))
                                                : Clock::time_point::max();
  bool over_budget = false;
  std::string why;
  if (o.mode == Mode::Heuristic) {
    std::vector<detail::HeuristicReading> hr;
    for (const Measurement& m : rs) {
      const detail::Reading r = detail::reading_interval(m, o);
      hr.push_back(detail::HeuristicReading{m.motion, r.lo, r.hi});
    }
    res.timing.setup_ms = ms_since(t0);
    const auto t1 = Clock::now();
    detail::HeuristicStats hs;
    const detail::OpenClCornerSampler* device = nullptr;
    if (o.device == Device::OpenCl) {
#ifdef FDML_HAVE_OPENCL
      device = impl_->opencl();
#else
      throw Error("device: this build has no OpenCL support (configure with FDML_WITH_OPENCL=ON)");
#endif
    }
    res.cloud = VoxelCloud(n, detail::classify_heuristic(impl_->w, impl_->shooter, gd->grid, hr, deadline, hs, device));
    res.boxes_classified = hs.corners;
    res.timing.classify_ms = ms_since(t1);
    over_budget = hs.budget_exceeded;
    why = "time budget of " + format_ms(o.time_budget_ms) + " ms exceeded";
  } else {
    // The grid of s·n nests in the grid of n: fine cell s·i + a lies in coarse cell i.
    const int s = o.subdivision;
    LocalizeOptions fine = o;
    fine.resolution = n * s;
    const auto fine_grid = s == 1 ? gd : impl_->grid_for(n * s);
    const detail::Problem p = impl_->problem(rs, fine, *fine_grid);
    res.timing.setup_ms = ms_since(t0);
    const auto t1 = Clock::now();
    detail::RefineLimits lim;
    lim.max_voxels = static_cast<std::uint64_t>((budget - fixed) / kBytesPerVoxel);
    lim.deadline = deadline;
    detail::RefineStats st;
    std::vector<std::uint64_t> keys = detail::refine(p, lim, st);
    if (s > 1) {
      for (std::uint64_t& key : keys) {
        const VoxelIndex v = VoxelCloud::index_of(key);
        key = VoxelCloud::key_of(v.i / s, v.j / s, v.k / s);
      }
      std::sort(keys.begin(), keys.end());
      keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    }
    res.cloud = VoxelCloud(n, std::move(keys));
    res.boxes_classified = st.boxes;
    res.timing.classify_ms = ms_since(t1);
    over_budget = st.budget_exceeded;
    why = Clock::now() > lim.deadline ? "time budget of " + format_ms(o.time_budget_ms) + " ms exceeded"
                                      : "memory budget exceeded: the cloud would exceed " +
                                            std::to_string(lim.max_voxels) + " voxels";
  }
  if (over_budget) {
    res.status = Status::BudgetExceeded;
    res.message = why;
    res.timing.total_ms = ms_since(t0);
    return res;
  }

  const auto t2 = Clock::now();
  res.labels = res.cloud.components(res.components);
  res.timing.components_ms = ms_since(t2);
  if (o.mode == Mode::Certified) {
    const auto tp = Clock::now();
    impl_->polish(res, rs, o, *impl_->grid_for(n * o.subdivision), deadline);
    res.timing.polish_ms = ms_since(tp);
  }
  const std::vector<int>& label = res.labels;

  const auto t3 = Clock::now();
  const BBox2& b = gd->grid.box();
  struct Acc {
    double sx = 0, sy = 0, sc = 0, ss = 0;
    int i0 = INT32_MAX, i1 = -1, j0 = INT32_MAX, j1 = -1;
    std::vector<char> ks;
    std::size_t count = 0;
  };
  std::vector<Acc> acc(res.components);
  const double ct = 2 * std::numbers::pi / n;
  for (std::size_t v = 0; v < res.cloud.size(); ++v) {
    const VoxelIndex idx = VoxelCloud::index_of(res.cloud.keys()[v]);
    Acc& a = acc[label[v]];
    a.sx += gd->grid.x_at(idx.i + 0.5);
    a.sy += gd->grid.y_at(idx.j + 0.5);
    const double th = gd->grid.theta_at(idx.k + 0.5);
    a.sc += std::cos(th);
    a.ss += std::sin(th);
    a.i0 = std::min(a.i0, idx.i);
    a.i1 = std::max(a.i1, idx.i);
    a.j0 = std::min(a.j0, idx.j);
    a.j1 = std::max(a.j1, idx.j);
    if (a.ks.empty()) a.ks.assign(n, 0);
    a.ks[idx.k] = 1;
    ++a.count;
  }
  res.estimates.resize(res.components);
  for (int c = 0; c < res.components; ++c) {
    Acc& a = acc[c];
    Estimate& e = res.estimates[c];
    e.voxels = a.count;
    e.component = c;
    // θ extent: the complement of the largest circular gap of empty θ cells.
    int best_gap = 0, gap_end = 0, run = 0;
    for (int k = 0; k < 2 * n; ++k) {
      if (a.ks[k % n]) run = 0;
      else if (++run > best_gap) {
        best_gap = std::min(run, n);
        gap_end = k % n;
      }
    }
    int k_first, k_count;
    if (best_gap == 0) {
      k_first = 0;
      k_count = n;
    } else {
      k_first = (gap_end + 1) % n;
      k_count = n - best_gap;
    }
    const double th0 = -std::numbers::pi + k_first * ct;
    e.box = {b.xmin + a.i0 * b.width() / n, b.xmin + (a.i1 + 1) * b.width() / n,
             b.ymin + a.j0 * b.height() / n, b.ymin + (a.j1 + 1) * b.height() / n, th0, th0 + k_count * ct};
    e.pose = {a.sx / a.count, a.sy / a.count, std::atan2(a.ss, a.sc)};  // centre, circular mean in θ
  }
  // Seed each component's estimate with the best of its centre and (a sample of) its voxel
  // centres: a long or curved component's centre can sit far from where the readings fit.
  std::vector<std::vector<std::uint32_t>> members(res.components);
  for (std::size_t v = 0; v < res.cloud.size(); ++v) members[label[v]].push_back(static_cast<std::uint32_t>(v));
  const std::size_t per_component =
      std::max<std::size_t>(8, 20000 / std::max<std::size_t>(1, static_cast<std::size_t>(res.components)));
  // Compass search inside a component's box: each axis a step either way, steps halved when no
  // move is `better`, until `done`.
  auto compass_search = [](Pose<double> q, const std::array<double, 6>& box, std::array<double, 3> step,
                           int iterations, auto&& better, auto&& done) {
    for (int it = 0; it < iterations && !done(); ++it) {
      bool improved = false;
      for (int axis = 0; axis < 3; ++axis)
        for (int sgn = -1; sgn <= 1; sgn += 2) {
          Pose<double> t = q;
          double* v = axis == 0 ? &t.x : axis == 1 ? &t.y : &t.theta;
          *v += sgn * step[axis];
          if (t.x < box[0] || t.x > box[1] || t.y < box[2] || t.y > box[3]) continue;
          const double dth = angle_difference(t.theta, box[4]);
          if ((dth < 0 ? dth + 2 * std::numbers::pi : dth) > box[5] - box[4]) continue;
          t.theta = wrap_angle(t.theta);
          if (better(t)) {
            q = t;
            improved = true;
          }
        }
      if (!improved)
        for (double& s : step) s *= 0.5;
    }
    return q;
  };
  // A thin component along a wall may have no feasible voxel centre: a search in its box on the
  // distance outside W finds a pose in a sliver that samples miss; failing that, the centre.
  auto feasible_in_box = [&](const Pose<double>& from, const std::array<double, 6>& box) {
    double out = impl_->outside_by(from, rs);
    const Pose<double> q = compass_search(
        from, box, {0.25 * (box[1] - box[0]), 0.25 * (box[3] - box[2]), 0.25 * (box[5] - box[4])}, 64,
        [&](const Pose<double>& t) {
          const double o = impl_->outside_by(t, rs);
          return o < out ? (out = o, true) : false;
        },
        [&] { return out == 0; });
    return out > 0 ? from : q;
  };
  // Feasibility is asked only of a pose that would improve the estimate.
  auto improves = [&](const Pose<double>& q, double& best) {
    const double l = impl_->loss(q, rs);
    if (!(l < best) || !impl_->feasible(q, rs)) return false;
    best = l;
    return true;
  };
  detail::parallel_for(0, res.components, [&](int c) {
    Estimate& e = res.estimates[c];
    const Pose<double> centre = e.pose;
    e.loss = INFINITY;
    improves(centre, e.loss);
    const auto& mem = members[c];
    const std::size_t stride = std::max<std::size_t>(1, mem.size() / per_component);
    for (std::size_t t = 0; t < mem.size(); t += stride) {
      const VoxelIndex idx = VoxelCloud::index_of(res.cloud.keys()[mem[t]]);
      const Pose<double> q{gd->grid.x_at(idx.i + 0.5), gd->grid.y_at(idx.j + 0.5), gd->grid.theta_at(idx.k + 0.5)};
      if (improves(q, e.loss)) e.pose = q;
    }
    if (std::isinf(e.loss)) {
      e.pose = feasible_in_box(centre, e.box);
      e.loss = impl_->loss(e.pose, rs);
    }
  });
  // Local least squares (compass search inside the component's box) for the best candidates.
  std::vector<int> order(res.components);
  for (int c = 0; c < res.components; ++c) order[c] = c;
  std::sort(order.begin(), order.end(), [&](int x, int y) { return res.estimates[x].loss < res.estimates[y].loss; });
  const int nref = std::min<int>(o.refine_estimates, res.components);
  detail::parallel_for(0, nref, [&](int r) {
    Estimate& e = res.estimates[order[r]];
    double l = e.loss;
    e.pose = compass_search(e.pose, e.box, {0.5 * b.width() / n, 0.5 * b.height() / n, 0.5 * ct}, 24,  // half a voxel
                            [&](const Pose<double>& t) { return improves(t, l); }, [] { return false; });
    e.loss = l;
  });
  std::stable_sort(res.estimates.begin(), res.estimates.end(),
                   [](const Estimate& x, const Estimate& y) { return x.loss < y.loss; });
  res.timing.estimates_ms = ms_since(t3);
  res.status = res.components == 0 ? Status::Inconsistent : res.components == 1 ? Status::Unique : Status::Ambiguous;
  res.timing.total_ms = ms_since(t0);
  return res;
}

}  // namespace fdml

namespace fdml {

std::vector<Motion<double>> default_candidates() {
  std::vector<Motion<double>> c;
  for (int k = 1; k < 24; ++k) c.push_back({0, 0, wrap_angle(k * std::numbers::pi / 12)});
  for (const double dx : {-0.25, -0.1, 0.1, 0.25})
    for (int k = 0; k < 24; ++k) c.push_back({dx, 0, wrap_angle(k * std::numbers::pi / 12)});
  return c;
}

SuggestResult Localizer::suggest_next(const Result& r, const std::vector<Motion<double>>& candidates,
                                      const SuggestOptions& o) const {
  const auto t0 = Clock::now();
  if (r.estimates.empty()) throw InvalidMeasurement("suggest: the result has no component to tell apart");
  if (candidates.empty()) throw InvalidMeasurement("suggest: no candidate motions");
  if (!(o.tolerance >= 0) || !std::isfinite(o.tolerance)) throw InvalidMeasurement("suggest: tolerance must be finite and >= 0");
  if (!(o.clearance >= 0) || !std::isfinite(o.clearance)) throw InvalidMeasurement("suggest: clearance must be finite and >= 0");
  if (o.max_hypotheses < 1 || o.max_hypotheses > kMaxHypotheses)
    throw InvalidMeasurement("suggest: max_hypotheses must be in 1.." + std::to_string(kMaxHypotheses) + ", found " +
                             std::to_string(o.max_hypotheses));
  check_resolution(r.resolution);
  impl_->check_cells(r.resolution);
  if (r.cloud.n() != r.resolution)
    throw InvalidMeasurement("suggest: the result's resolution (" + std::to_string(r.resolution) +
                             ") does not match its cloud's (" + std::to_string(r.cloud.n()) + ")");
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const Motion<double>& g = candidates[i];
    if (!std::isfinite(g.dx) || !std::isfinite(g.dy) || !std::isfinite(g.dtheta))
      throw InvalidMeasurement("suggest: candidates[" + std::to_string(i) + "] has a non-finite value");
    if (std::abs(g.dx) > kMaxMotionStep || std::abs(g.dy) > kMaxMotionStep || std::abs(g.dtheta) > kMaxMotionTurn)
      throw InvalidMeasurement("suggest: candidates[" + std::to_string(i) + "] moves above 1e150 or turns above 1e6 rad");
  }
  SuggestResult out;
  // The heaviest components, each with its estimate and a spread of voxel centres.
  std::vector<int> order(r.estimates.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return r.estimates[a].voxels > r.estimates[b].voxels; });
  order.resize(std::min<std::size_t>(order.size(), static_cast<std::size_t>(std::max(1, o.max_components))));
  out.components = order;
  const int m = static_cast<int>(order.size());
  // localize() keeps the labels; a Result built otherwise gets them computed here.
  int count = r.components;
  std::vector<int> computed;
  if (r.labels.size() != r.cloud.size()) computed = r.cloud.components(count);
  const std::vector<int>& label = computed.empty() ? r.labels : computed;
  std::vector<int> slot(count, -1);
  for (int c = 0; c < m; ++c)
    if (r.estimates[order[c]].component >= 0 && r.estimates[order[c]].component < count) slot[r.estimates[order[c]].component] = c;
  // Hypotheses of the truth: each component's estimate and voxel centres spread over it. Those
  // voxels (with the one nearest the estimate) predict, through the readings that keep them in
  // the localizer, what each component may read.
  const auto gd = impl_->grid_for(r.resolution);
  const Grid& grid = gd->grid;
  std::vector<std::vector<Pose<double>>> samples(m);
  std::vector<std::vector<VoxelIndex>> voxels(m);
  for (int c = 0; c < m; ++c) {
    const Pose<double>& e = r.estimates[order[c]].pose;
    samples[c].push_back(e);
  }
  // Prior of the truth: uniform over the voxels, times the likelihood of the estimate's residuals
  // at the scale that a voxel and the readings' tolerance allow (components that only the
  // voxel size keeps are unlikely to hold the truth, though they still count as left).
  const BBox2& bb = impl_->map.outer().bbox();
  const double half_voxel = 0.5 * std::hypot(bb.width(), bb.height()) / r.resolution;
  std::vector<double> weight(m), size(m);
  {
    const double scale = half_voxel + o.tolerance, k = std::max(1, r.readings);
    double total = 0, voxels_total = 0;
    for (int c = 0; c < m; ++c) {
      const Estimate& e = r.estimates[order[c]];
      voxels_total += size[c] = static_cast<double>(std::max<std::size_t>(1, e.voxels));
      total += weight[c] = size[c] * std::exp(-0.5 * e.loss / (k * scale * scale));
    }
    if (!(total > 0)) {  // every estimate far off (or no loss): the voxel counts alone
      weight = size;
      total = voxels_total;
    }
    for (double& w : weight) w /= total;
    for (double& v : size) v /= voxels_total;
  }

  std::vector<std::vector<std::size_t>> members(m);
  {
    for (std::size_t v = 0; v < r.cloud.size(); ++v)
      if (slot[label[v]] >= 0) members[slot[label[v]]].push_back(v);
    // The refined estimate may leave its component's voxels: the component's voxel nearest to it
    // stands for it.
    const int n = r.resolution;
    for (int c = 0; c < m; ++c) {
      const Pose<double>& e = samples[c][0];
      const VoxelIndex at{grid.cell_x(e.x), grid.cell_y(e.y), grid.cell_theta(e.theta)};
      VoxelIndex best = at;
      long best_d = LONG_MAX;
      for (const std::size_t v : members[c]) {
        const VoxelIndex x = VoxelCloud::index_of(r.cloud.keys()[v]);
        const long dk = std::min((x.k - at.k + n) % n, (at.k - x.k + n) % n);
        const long d = static_cast<long>(x.i - at.i) * (x.i - at.i) + static_cast<long>(x.j - at.j) * (x.j - at.j) + dk * dk;
        if (d < best_d) best_d = d, best = x;
        if (d == 0) break;
      }
      voxels[c].push_back(best);
    }
    const std::size_t per = std::max(1, o.samples_per_component);
    const double shared = std::min<double>(std::max(1, o.max_hypotheses), static_cast<double>(per) * m);
    for (int c = 0; c < m; ++c) {
      // Hypotheses (one ray each per candidate) go to the likely components; every component
      // keeps its estimate.
      const auto hypotheses = static_cast<std::size_t>(std::min<double>(per, std::round(shared * weight[c])));
      const std::size_t stride = std::max<std::size_t>(1, members[c].size() / per);
      for (std::size_t t = 0; t < members[c].size() && voxels[c].size() <= per; t += stride) {
        const VoxelIndex idx = VoxelCloud::index_of(r.cloud.keys()[members[c][t]]);
        voxels[c].push_back(idx);
        const Pose<double> q{grid.x_at(idx.i + 0.5), grid.y_at(idx.j + 0.5), grid.theta_at(idx.k + 0.5)};
        if (samples[c].size() <= hypotheses && impl_->w.locate({q.x, q.y}) == Location::Inside) samples[c].push_back(q);
      }
    }
  }
  // Groups and the inseparable sets use the estimates' readings: alike within
  // e = 2ε + two half voxel diagonals + r·(a heading cell).
  const double half_cell = std::numbers::pi / r.resolution;
  auto spread = [&](double v) { return 2 * o.tolerance + 2 * half_voxel + 2 * v * half_cell; };
  auto together = [&](const Suggestion& s, int a, int b) {
    const double ra = s.predicted[a][0], rb = s.predicted[b][0];
    return std::abs(ra - rb) <= spread(std::max(ra, rb));
  };
  // First the candidates that are new and keep the sensor inside the map, with clearance, for
  // every hypothesis; then the enclosure budget is shared among them.
  std::vector<char> allowed(candidates.size(), 0);
  std::vector<double> novelty(candidates.size(), INFINITY);
  // How far each hypothesis can go straight before a wall, once per direction of the moves
  // (the default moves share two): room[d][c][t] for direction d and samples[c][t].
  std::vector<double> directions;
  std::vector<std::size_t> direction_of(candidates.size(), 0);
  for (std::size_t ci = 0; ci < candidates.size(); ++ci) {
    const Motion<double>& g = candidates[ci];
    if (g.dx == 0 && g.dy == 0) continue;
    const double heading = std::atan2(g.dy, g.dx);
    const auto at = std::find(directions.begin(), directions.end(), heading);
    direction_of[ci] = static_cast<std::size_t>(at - directions.begin());
    if (at == directions.end()) directions.push_back(heading);
  }
  std::vector<std::vector<std::vector<double>>> room(directions.size(), std::vector<std::vector<double>>(m));
  detail::parallel_for(0, m, [&](int c) {
    for (std::size_t d = 0; d < directions.size(); ++d)
      for (const Pose<double>& q : samples[c])
        room[d][c].push_back(impl_->shooter.shoot({q.x, q.y}, wrap_angle(directions[d] + q.theta)).distance);
  });
  detail::parallel_for(std::size_t{0}, candidates.size(), [&](std::size_t ci) {
    const Motion<double>& g = candidates[ci];
    const double step = std::hypot(g.dx, g.dy), heading = std::atan2(g.dy, g.dx);
    bool proven_free = false;
    for (const Measurement& x : o.measured) {
      const Motion<double>& t = x.motion;
      novelty[ci] = std::min(novelty[ci], std::abs(wrap_angle(g.dtheta - t.dtheta)) + std::hypot(g.dx - t.dx, g.dy - t.dy));
      const double eps = std::isnan(x.tolerance) ? o.tolerance : x.tolerance;
      const double free = x.no_return() ? x.max_range : x.distance;
      if (step > 0 && t.dx == 0 && t.dy == 0 && std::abs(wrap_angle(t.dtheta - heading)) < 1e-9 &&
          free - eps >= step + o.clearance)
        proven_free = true;
    }
    if (novelty[ci] < 1e-9) return;  // measured already: the same reading again says nothing new
    // Otherwise every component's estimate must keep its clearance. Voxel centres are not asked:
    // they need not fit the readings, and hundreds of them would block every move.
    if (step > 0 && !proven_free)
      for (int c = 0; c < m; ++c)
        if (room[direction_of[ci]][c][0] < step + o.clearance) return;
    allowed[ci] = 1;
  });
  // Each kept candidate's heading table, as one measurement slot; the reading is not used.
  std::vector<Measurement> probes;
  std::vector<std::size_t> probe_of(candidates.size(), 0);
  for (std::size_t ci = 0; ci < candidates.size(); ++ci)
    if (allowed[ci]) {
      probe_of[ci] = probes.size();
      probes.push_back({});
      probes.back().motion = candidates[ci];
      probes.back().distance = 1;
    }
  LocalizeOptions po;
  po.resolution = r.resolution;
  const detail::Problem probe = impl_->problem(probes, po, *gd);
  const std::size_t kept_candidates = probes.size();
  const std::size_t budget = static_cast<std::size_t>(std::max(0, o.enclosure_budget));
  const std::size_t per_component = std::max<std::size_t>(1, budget / std::max<std::size_t>(1, m * kept_candidates));
  // When the budget does not give every component one voxel per candidate, the likeliest get it;
  // the others are predicted from their hypotheses' readings and a voxel's spread.
  std::vector<char> has_acceptance(m, 1);
  if (static_cast<std::size_t>(m) * kept_candidates > budget) {
    std::vector<int> by_weight(m);
    for (int c = 0; c < m; ++c) by_weight[c] = c;
    std::stable_sort(by_weight.begin(), by_weight.end(), [&](int a, int b) { return weight[a] > weight[b]; });
    const std::size_t with = std::max<std::size_t>(1, budget / std::max<std::size_t>(1, kept_candidates));
    for (std::size_t t = with; t < by_weight.size(); ++t) has_acceptance[by_weight[t]] = 0;
  }
  // Acceptance sets of each component's used voxels under each kept candidate, widened by 2ε.
  // Candidates that share a translation share a voxel's sensor positions: the edges are sorted
  // by distance once per voxel and translation, and each heading's scan stops at its nearest
  // certain hit.
  std::map<std::pair<double, double>, std::vector<std::size_t>> by_move;
  for (std::size_t ci = 0; ci < candidates.size(); ++ci)
    if (allowed[ci]) by_move[{candidates[ci].dx, candidates[ci].dy}].push_back(probe_of[ci]);
  struct Accepted {
    std::vector<std::pair<double, double>> intervals;
    std::vector<std::size_t> first;  // where each used voxel's intervals start, and the end
  };
  std::vector<Accepted> accepted(kept_candidates * m);
  detail::parallel_for(0, m, [&](int c) {
    RoundingGuard guard;
    detail::EdgeOrder by_distance;
    std::vector<std::pair<double, double>> acc;
    std::vector<detail::Fan> fans;
    std::vector<char> in_map;
    const std::size_t use = has_acceptance[c] ? std::min(voxels[c].size(), per_component) : 0;
    for (std::size_t t = 0; t < use; ++t) {
      // Spread over the component: the voxel nearest the estimate, then every (size / use)-th.
      const VoxelIndex& x = voxels[c][t == 0 ? 0 : 1 + (t - 1) * (voxels[c].size() - 1) / std::max<std::size_t>(1, use - 1)];
      for (const auto& [move, group] : by_move) {
        fans.resize(group.size());
        in_map.resize(group.size());
        double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
        for (std::size_t t = 0; t < group.size(); ++t) {
          in_map[t] = detail::voxel_fan(probe, group[t], x.i, x.j, x.k, fans[t]);
          if (!in_map[t]) continue;
          x0 = std::min(x0, fans[t].px.inf()), x1 = std::max(x1, fans[t].px.sup());
          y0 = std::min(y0, fans[t].py.inf()), y1 = std::max(y1, fans[t].py.sup());
        }
        const bool sorted = !probe.inner_edges && x0 <= x1;
        if (sorted) detail::edges_by_distance(*probe.edges, Interval(x0, x1), Interval(y0, y1), by_distance);
        for (std::size_t t = 0; t < group.size(); ++t) {
          Accepted& a = accepted[group[t] * m + c];
          a.first.push_back(a.intervals.size());
          acc.clear();
          if (in_map[t]) detail::voxel_acceptance(probe, fans[t], acc, sorted ? &by_distance : nullptr);
          for (auto& v : acc) v = {v.first - 2 * o.tolerance, v.second + 2 * o.tolerance};
          detail::merge_intervals(acc);
          a.intervals.insert(a.intervals.end(), acc.begin(), acc.end());
        }
      }
    }
    for (std::size_t pi = 0; pi < kept_candidates; ++pi) accepted[pi * m + c].first.push_back(accepted[pi * m + c].intervals.size());
  });
  std::vector<std::optional<Suggestion>> scored(candidates.size());
  detail::parallel_for(std::size_t{0}, candidates.size(), [&](std::size_t ci) {
    if (!allowed[ci]) return;
    const Motion<double>& g = candidates[ci];
    Suggestion s;
    s.motion = g;
    s.predicted.resize(m);
    s.novelty = novelty[ci];
    // The localizer keeps a voxel when the next reading (within ε of the truth's) meets the
    // voxel's acceptance set: so component b is left by a truth reading v when v lies in the union
    // of its voxels' acceptance sets widened by 2ε.
    std::vector<std::vector<double>> reading(m);
    std::vector<std::vector<std::pair<double, double>>> cover(m);  // merged, sorted
    const double step = std::hypot(g.dx, g.dy);
    for (int c = 0; c < m; ++c) {
      for (std::size_t t = 0; t < samples[c].size(); ++t) {
        // A voxel centre that the move would carry through a wall is no hypothesis for it.
        if (step > 0 && t > 0 && room[direction_of[ci]][c][t] < step) continue;
        reading[c].push_back(impl_->reading_of(samples[c][t], g));
      }
      cover[c] = accepted[probe_of[ci] * m + c].intervals;
      const double spread_of_voxel = has_acceptance[c] ? 0.0 : 1.0;
      for (const double v : reading[c]) {
        const double e = 2 * o.tolerance + spread_of_voxel * (half_voxel + v * half_cell);
        cover[c].push_back({v - e, v + e});
      }
      detail::merge_intervals(cover[c]);
      s.predicted[c] = {reading[c][0], std::max(0.0, cover[c].front().first), cover[c].back().second};  // no reading is < 0
    }
    // Hypothesis readings, sorted, with their prior weights summed: W(x, y) is the weight of the
    // hypotheses reading in [x, y].
    std::vector<std::pair<double, double>> hyp;
    for (int a = 0; a < m; ++a)
      for (const double v : reading[a]) hyp.push_back({v, weight[a] / static_cast<double>(reading[a].size())});
    std::sort(hyp.begin(), hyp.end());
    std::vector<double> prefix(hyp.size() + 1, 0);
    for (std::size_t t = 0; t < hyp.size(); ++t) prefix[t + 1] = prefix[t] + hyp[t].second;
    auto W = [&](double x, double y) {
      const auto from = std::lower_bound(hyp.begin(), hyp.end(), std::pair<double, double>{x, -INFINITY}) - hyp.begin();
      const auto to = std::upper_bound(hyp.begin(), hyp.end(), std::pair<double, double>{y, INFINITY}) - hyp.begin();
      return to > from ? prefix[to] - prefix[from] : 0.0;
    };
    for (int b = 0; b < m; ++b) {
      for (const auto& [x, y] : cover[b]) s.expected_components += W(x, y);  // disjoint pieces
      double kept = 0;  // Σ over b's sampled voxels of the weight of the readings it keeps
      const Accepted& a = accepted[probe_of[ci] * m + b];
      if (a.first.size() > 1) {
        for (const auto& [x, y] : a.intervals) kept += W(x, y);
        s.expected_mass += size[b] * kept / static_cast<double>(a.first.size() - 1);
      } else {
        for (const auto& [x, y] : cover[b]) kept += W(x, y);
        s.expected_mass += size[b] * kept;
      }
    }
    // Groups: runs of the estimates' readings, in order, each within the spread of the last.
    std::vector<int> by_reading(m);
    for (int c = 0; c < m; ++c) by_reading[c] = c;
    auto key = [&](int c) { return std::isnan(s.predicted[c][0]) ? INFINITY : s.predicted[c][0]; };
    std::sort(by_reading.begin(), by_reading.end(), [&](int a, int b) { return key(a) < key(b); });
    double p = 0;
    for (int t = 0; t < m; ++t) {
      if (t > 0 && !together(s, by_reading[t - 1], by_reading[t])) {
        if (p > 0) s.entropy_bits -= p * std::log2(p);
        p = 0;
        ++s.groups;
      }
      p += weight[by_reading[t]];
    }
    if (p > 0) s.entropy_bits -= p * std::log2(p);
    ++s.groups;
    scored[ci] = std::move(s);
  });
  // Pairs of considered components that every candidate so far leaves together: all pairs for
  // the first candidate, then only the survivors (few, once the candidates disagree).
  std::vector<std::pair<int, int>> unseparated;
  for (auto& opt : scored) {
    if (!opt) continue;
    if (out.ranked.empty()) {
      for (int a = 0; a < m; ++a)
        for (int b = a + 1; b < m; ++b)
          if (together(*opt, a, b)) unseparated.push_back({a, b});
    } else {
      std::erase_if(unseparated, [&](const std::pair<int, int>& p) { return !together(*opt, p.first, p.second); });
    }
    out.ranked.push_back(std::move(*opt));
  }
  auto cost = [](const Motion<double>& g) { return std::abs(wrap_angle(g.dtheta)) + 4 * std::hypot(g.dx, g.dy); };
  std::stable_sort(out.ranked.begin(), out.ranked.end(), [&](const Suggestion& a, const Suggestion& b) {
    // Differences below a hundredth of a component are noise of the sampling.
    const double ca = std::round(100 * a.expected_components), cb = std::round(100 * b.expected_components);
    if (ca != cb) return ca < cb;
    if (a.novelty != b.novelty) return a.novelty > b.novelty;
    if (a.expected_mass != b.expected_mass) return a.expected_mass < b.expected_mass;
    if (a.entropy_bits != b.entropy_bits) return a.entropy_bits > b.entropy_bits;
    return cost(a.motion) < cost(b.motion);
  });
  // Components that no candidate separates stay together: report them rather than chase them.
  // Without a usable candidate there are no pairs, so nothing is claimed.
  std::vector<std::vector<int>> alike(m);
  for (const auto& [a, b] : unseparated) alike[a].push_back(b), alike[b].push_back(a);
  std::vector<char> seen(m, 0);
  for (int a = 0; a < m; ++a) {
    if (seen[a] || alike[a].empty()) continue;
    std::vector<int> set{a}, stack{a};
    seen[a] = 1;
    while (!stack.empty()) {
      const int x = stack.back();
      stack.pop_back();
      for (const int y : alike[x])
        if (!seen[y]) {
          seen[y] = 1;
          set.push_back(y);
          stack.push_back(y);
        }
    }
    std::sort(set.begin(), set.end());
    out.inseparable.push_back(std::move(set));
  }
  // Something can still be split unless every considered component is in one inseparable set.
  if (out.ranked.empty()) out.message = "no candidate motion is new and keeps the sensor inside the map";
  out.separable = m > 1 && !out.ranked.empty() &&
                  !(out.inseparable.size() == 1 && static_cast<int>(out.inseparable[0].size()) == m);
  out.time_ms = ms_since(t0);
  return out;
}

}  // namespace fdml
