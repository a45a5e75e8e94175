#pragma once
// Internal: the Localizer's state, shared by the files of a query's steps: localizer.cpp
// (validation, classification), polish.cpp, estimates.cpp and suggest.cpp.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <string>
#include <vector>

#include "common/parallel.hpp"
#include "cspace/refine.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "localize/reading_interval.hpp"
#ifdef FDML_HAVE_OPENCL
#include "opencl/corner_sampler.hpp"
#endif

namespace fdml {
namespace detail {
class OpenClCornerSampler;
}  // namespace detail

namespace query {

using Clock = std::chrono::steady_clock;

inline double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Bytes per surviving voxel across refinement, components and estimates (key, parent, label).
constexpr double kBytesPerVoxel = 48;
// Sub-voxel grids of LocalizeOptions::polish stay at most this fine (heading tables of this size).
constexpr int kMaxPolishCells = 8192;
// Their masks stay at most this fine: (2049)² prefix sums, 16 MiB.
constexpr int kMaxPolishMaskCells = 2048;

// Sub-voxels per voxel and axis that polish uses on a grid of `cells` cells.
// `max_cells`: Grid::max_cells of the map, which sub-voxel grids respect too.
inline int polish_factor(int cells, int polish, int max_cells) {
  return std::min(polish, std::max(1, std::min(kMaxPolishCells, max_cells) / cells));
}

// The largest Q dividing P with cells·Q ≤ kMaxPolishMaskCells whose masks (`masks` of them) take
// at most an eighth of the memory budget: polish's masks have cells·Q cells. They only speed it up.
inline int polish_mask_factor(int cells, int P, const LocalizeOptions& o, int masks) {
  const double budget = o.memory_budget_mib * 1024 * 1024 / 8;
  int Q = P;
  while (Q > 1 && (cells * Q > kMaxPolishMaskCells || P % Q != 0 || masks * CellMask::bytes_needed(cells * Q) > budget)) --Q;
  return Q;
}

inline std::string format_ms(double ms) {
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

inline void check_resolution(int n) {
  if (n < 4 || n > (1 << 21)) throw InvalidMeasurement("resolution: " + std::to_string(n) + " is out of range [4, 2097152]");
}

}  // namespace query

using query::Clock;
using query::GridData;

struct Localizer::Impl {
  MapInterval map;
  const Workspace& w;  // the nominal map: predictions, losses and the heuristic mode
  RayShooter shooter;
  std::vector<detail::EdgeData> edges;        // W⁺
  std::vector<detail::EdgeData> inner_edges;  // W⁻ when the map is an interval
  std::vector<detail::EdgeData> entry_edges;  // W⁻'s edges reversed
  detail::EdgeGrid edge_grid;                 // W⁺'s and W⁻'s edges by cell: the annulus test
  mutable std::mutex cache_mutex;
  mutable std::map<int, std::shared_ptr<const GridData>> grids;
  mutable std::map<int, std::shared_ptr<const Grid>> polish_grids;  // sub-voxel grids finer than polish's masks (kMaxPolishMaskCells)
  mutable std::atomic<int> polish_windows{0};  // queries that polished with masks of a window (polish_masks)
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
    detail::append_strips(map.strips(), edges);
    if (!map.exact()) {
      inner_edges = detail::make_edge_data(map.inner());
      entry_edges = detail::reversed_edges(inner_edges);
    }
    edge_grid = detail::EdgeGrid(edges, map.exact() ? nullptr : &inner_edges);
  }

  const int max_cells = Grid::max_cells(map.outer().bbox());

  // The map's index of edge lists for coarse fans, built on first use (once per map, for every
  // resolution and reading).
  mutable std::once_flag list_index_once;
  mutable detail::ListIndex list_index_;
  mutable double list_index_ms = 0;
  mutable bool list_index_from_cache = false;
  const detail::ListIndex& list_index() const {
    std::call_once(list_index_once, [this] { build_list_index(); });
    return list_index_;
  }
  void build_list_index() const {
    const auto t0 = Clock::now();
    RoundingGuard guard;
    list_index_ = detail::ListIndex(edges, map.exact() ? nullptr : &inner_edges, map.exact() ? nullptr : &entry_edges,
                                    map.outer().bbox(), {});
    list_index_ms = query::ms_since(t0);
  }
  // Per resolution, the table of where h may reach over small cells of sensor poses (at most four
  // kept), built with the map index: its lists start the table's enclosures.
  mutable std::map<int, std::shared_ptr<const detail::ReachTable>> reach_tables;
  mutable double reach_ms = 0;  // every table built (or read) so far
  mutable std::size_t reach_bytes = 0;
  // The index's cache file (map_index(path)): the table of resolution n is kept beside it, in
  // path + ".reach" + n, read from there when it holds this map's and written there otherwise.
  mutable std::string reach_cache;
  std::shared_ptr<const detail::ReachTable> reach_for(int n) const;
  std::uint64_t list_index_key() const {
    return detail::ListIndex::key_of(edges, map.exact() ? nullptr : &inner_edges, map.outer().bbox(), {});
  }
  // Reads the index from `path`; false with the reason when the file is missing or fails a check.
  bool read_list_index(const std::string& path, detail::ListIndex& out, std::string& why) const;
  // Writes it to `path` (through a temporary file, renamed); false with the reason on failure.
  bool write_list_index(const std::string& path, std::string& why) const;
  bool write_file(const std::string& path, const std::function<void(std::ostream&)>& body, std::string& why) const;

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


  // A grid's exact boundaries cost O(n) rational operations: built once per resolution.
  std::shared_ptr<const Grid> polish_grid_for(int n) const {
    return cached(polish_grids, n, [&] { return std::make_shared<const Grid>(map.outer().bbox(), n); });
  }


  // A pose whose position or one of whose sensor positions is outside W reads nothing: its loss
  // (rays shot from outside) means nothing, so it cannot be an estimate.
  bool feasible(const Pose<double>& q, const std::vector<Measurement>& rs) const {
    if (shooter.locate({q.x, q.y}) == Location::Outside) return false;
    for (const Measurement& m : rs) {
      const Pose<double> s = compose(q, m.motion);
      if (shooter.locate({s.x, s.y}) == Location::Outside) return false;
    }
    return true;
  }

  // How far the pose's position and sensor positions lie outside W, summed (0: feasible).
  double outside_by(const Pose<double>& q, const std::vector<Measurement>& rs) const {
    auto gap = [&](Point2 p) {
      if (shooter.locate(p) != Location::Outside) return 0.0;
      return shooter.distance_to_boundary(p) + 1e-300;  // never 0 for a point outside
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

  // Reading m less its prediction at q; a no-return reading is off only by a hit short of its range.
  double residual(const Pose<double>& q, const Measurement& m) const {
    const double h = reading_of(q, m.motion);
    return m.no_return() ? std::max(0.0, m.max_range - h) : m.distance - h;
  }

  double loss(const Pose<double>& q, const std::vector<Measurement>& rs) const {
    double l = 0;
    for (const Measurement& m : rs) {
      const double r = residual(q, m);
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
    if (map.positions()) p.position = &gd.position, p.raster = map.positions();
    if (!map.exact()) {
      p.inner_edges = &inner_edges;
      p.entry_edges = &entry_edges;
      p.band = &gd.band;
    }
    p.pos_tol = o.motion_tolerance_xy;
    p.max_outliers = o.max_outliers;
    p.prune = o.prune_edges;
    p.joint = o.slabs;
    if (o.prune_edges && o.map_index) p.list_index = &list_index();
    if (o.prune_edges && o.annulus) p.edge_grid = &edge_grid;
    p.measurements.resize(rs.size());
    detail::parallel_for(std::size_t{0}, rs.size(), [&](std::size_t i) {
      const Measurement& m = rs[i];
      p.measurements[i] = {*table_for(o.resolution, m.motion, o.motion_tolerance_theta), detail::reading_interval(m, o)};
    });
    return p;
  }
  // The cell masks a query builds: W⁺'s; the band's for a map interval; the positions' when the
  // map bounds them.
  int mask_count() const { return map.exact() ? 1 : map.positions() ? 3 : 2; }
  // Polish's sub-voxels P and its masks' factor Q on a grid of `cells` (P = 1: no polish).
  std::pair<int, int> polish_factors(int cells, const LocalizeOptions& o) const {
    const int P = o.polish > 1 ? query::polish_factor(cells, o.polish, max_cells) : 1;
    return {P, query::polish_mask_factor(cells, P, o, mask_count())};
  }
  // Builds and keeps what a query with these options builds on its first call (polish.cpp).
  void prepare(const LocalizeOptions& o) const;
  // Polish's masks of N cells per axis (polish.cpp).
  std::shared_ptr<const GridData> polish_masks(int N, int n, const std::vector<detail::Box>& spans,
                                               const std::vector<Measurement>& rs, const LocalizeOptions& o) const;
  // LocalizeOptions::polish on the cloud of `res` (polish.cpp; proofs/05 Theorem P).
  void polish(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o, const GridData& gd,
              std::chrono::steady_clock::time_point deadline) const;
  // Each component's box and estimate, ranked by loss (estimates.cpp). Past the deadline, the
  // components not yet searched keep their centres, and res.message says how many.
  void estimate_components(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o,
                           const Grid& grid, Clock::time_point deadline) const;
  // The steps of Localizer::localize (localizer.cpp): what the query needs of the memory budget,
  // and the classification of each mode; false when a budget ran out (then res says why).
  double fixed_bytes(const std::vector<Measurement>& rs, const LocalizeOptions& o) const;
  bool classify_heuristic(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o, const GridData& gd,
                          Clock::time_point t0, Clock::time_point deadline) const;
  bool classify_certified(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o, const GridData& gd,
                          double fixed, Clock::time_point t0, Clock::time_point deadline) const;
};

}  // namespace fdml
