#include "localize/localizer_impl.hpp"

#include "cspace/heuristic.hpp"

#include <unistd.h>

#include <cstdio>
#include <fstream>

namespace fdml {
using namespace query;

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

namespace {

void validate_options(const LocalizeOptions& o) {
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

void check_memory(double fixed, const LocalizeOptions& o) {
  if (fixed <= o.memory_budget_mib * 1024 * 1024) return;
  char buf[160];
  std::snprintf(buf, sizeof buf, "resolution %d needs %ld MiB for its tables, over the memory budget of %ld MiB",
                o.resolution, static_cast<long>(fixed / 1048576), static_cast<long>(o.memory_budget_mib));
  throw ResourceLimit(buf);
}

void validate(const std::vector<Measurement>& rs, const LocalizeOptions& o) {
  if (rs.empty()) throw InvalidMeasurement("measurements: the set is empty (at least one reading is needed)");
  if (rs.size() > 32) throw InvalidMeasurement("measurements: at most 32 readings are supported");
  validate_options(o);
  auto bad = [](double v) { return !std::isfinite(v); };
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

std::string to_string(const MapIndexInfo& info) {
  char buf[240];
  int at;
  if (info.first_level < 0)
    at = std::snprintf(buf, sizeof buf, "no levels, built in %.0f ms", info.build_ms);
  else
    at = std::snprintf(buf, sizeof buf, "levels %d-%d, %.1f MiB, %s in %.0f ms", info.first_level, info.last_level,
                       info.bytes / 1048576.0, info.from_cache ? "read from its cache" : "built", info.build_ms);
  if (info.reach_bytes > 0 && at > 0 && static_cast<std::size_t>(at) < sizeof buf)
    std::snprintf(buf + at, sizeof buf - at, "; reach tables %.1f MiB, built in %.0f ms", info.reach_bytes / 1048576.0,
                  info.reach_ms);
  return buf;
}

MapIndexInfo Localizer::map_index() const {
  const detail::ListIndex& index = impl_->list_index();
  MapIndexInfo info{impl_->list_index_ms, index.bytes(), index.first_level(), index.last_level(), impl_->list_index_from_cache, 0, 0, ""};
  std::lock_guard lock(impl_->cache_mutex);
  info.reach_bytes = impl_->reach_bytes;
  info.reach_ms = impl_->reach_ms;
  return info;
}

// The table's cells nest in the grid's (2 cells an axis, 4 headings a sector), or there is none:
// where its finest cells would pass 2^20 (8 MiB of marks, n > 256), coarser ones were tried and did
// not pay (the campus at n = 512 with 128 cells and 64 sectors: 2 % fewer boxes, 17 % slower, a
// 20 s build). At n = 256 it costs 0.6-4.6 s on the bundled grids, once.
std::shared_ptr<const detail::ReachTable> Localizer::Impl::reach_for(int n) const {
  const detail::ReachTable::Options ro{std::max(1, n / 2), std::max(4, n / 4)};
  if (static_cast<double>(ro.cells) * ro.cells * ro.sectors > double(1 << 20)) return nullptr;
  const detail::ListIndex& index = list_index();
  std::string cache;
  {
    std::lock_guard lock(cache_mutex);
    if (!reach_cache.empty()) cache = reach_cache + ".reach" + std::to_string(n);
  }
  return cached(reach_tables, n, [&] {
    const auto t0 = Clock::now();
    const std::uint64_t key = detail::ReachTable::key_of(list_index_key(), ro);
    auto t = std::make_shared<detail::ReachTable>();
    std::string why = "no cache yet";
    bool from_cache = false;
    if (std::ifstream in(cache, std::ios::binary); !cache.empty() && in)
      from_cache = detail::ReachTable::read(in, key, map.outer().bbox(), ro, *t, why);
    if (!from_cache)
      *t = detail::ReachTable(edges, map.outer(), map.exact() ? nullptr : &inner_edges, map.exact() ? nullptr : &entry_edges,
                              map.exact() ? nullptr : &map.inner(), &index, ro);
    reach_ms += query::ms_since(t0);
    reach_bytes += t->bytes();
    if (!from_cache && !cache.empty()) {
      std::string failed;
      const bool saved = write_file(cache, [&](std::ostream& out) { t->write(out, key); }, failed);
      std::fprintf(stderr, "map index: %s: %s; built the reach table for n = %d%s\n", cache.c_str(), why.c_str(), n,
                   saved ? " and saved it there" : (" (" + failed + ")").c_str());
    }
    return std::shared_ptr<const detail::ReachTable>(std::move(t));
  });
}

bool Localizer::Impl::read_list_index(const std::string& path, detail::ListIndex& out, std::string& why) const {
  return detail::ListIndex::read_file(path, list_index_key(), edges.size(), map.exact() ? 0 : inner_edges.size(), out, why);
}

bool Localizer::Impl::write_list_index(const std::string& path, std::string& why) const {
  return write_file(path, [&](std::ostream& out) { list_index_.write(out, list_index_key()); }, why);
}

bool Localizer::Impl::write_file(const std::string& path, const std::function<void(std::ostream&)>& body,
                                 std::string& why) const {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (out) body(out);
    if (!out || !out.flush()) {
      std::remove(tmp.c_str());
      return why = "could not write " + tmp, false;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return why = "could not rename " + tmp + " to " + path, false;
  }
  return true;
}

MapIndexInfo Localizer::map_index(const std::string& cache_path) const {
  if (cache_path.empty()) return map_index();
  {
    std::lock_guard lock(impl_->cache_mutex);
    impl_->reach_cache = cache_path;
  }
  std::string why, note;
  bool built_here = false;
  std::call_once(impl_->list_index_once, [&] {
    const auto t0 = Clock::now();
    detail::ListIndex read;
    if (impl_->read_list_index(cache_path, read, why)) {
      impl_->list_index_ = std::move(read);
      impl_->list_index_ms = query::ms_since(t0);
      impl_->list_index_from_cache = true;
      return;
    }
    impl_->build_list_index();
    built_here = true;
  });
  if (!built_here && !impl_->list_index_from_cache) {
    // Built by an earlier query: the file is written unless it already holds this index.
    detail::ListIndex read;
    if (!impl_->read_list_index(cache_path, read, why)) built_here = true;
  }
  if (built_here) {
    note = cache_path + ": " + why + "; built the index";
    std::string failed;
    note += impl_->write_list_index(cache_path, failed) ? " and saved it there" : " (" + failed + ")";
  }
  MapIndexInfo info = map_index();
  info.note = note;
  return info;
}

double Localizer::predicted_reading(const Pose<double>& q, const Motion<double>& g) const {
  const Pose<double> s = compose(q, g);
  if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.theta) || impl_->shooter.locate({s.x, s.y}) == Location::Outside)
    return std::numeric_limits<double>::quiet_NaN();
  return impl_->reading_of(q, g);
}

double Localizer::loss(const Pose<double>& q, const std::vector<Measurement>& rs) const { return impl_->loss(q, rs); }

void Localizer::prepare(const LocalizeOptions& o) const {
  validate_options(o);
  impl_->check_cells(o.resolution * o.subdivision);
  check_memory(impl_->fixed_bytes({}, o), o);
  if (o.mode == Mode::Certified && o.prune_edges && o.map_index) impl_->list_index();
  impl_->prepare(o);
}

VoxelCloud Localizer::classify_dense(const std::vector<Measurement>& rs, const LocalizeOptions& o) const {
  validate(rs, o);
  const auto gd = impl_->grid_for(o.resolution);
  const detail::Problem p = impl_->problem(rs, o, *gd);
  return VoxelCloud(o.resolution, detail::classify_dense(p));
}

double Localizer::Impl::fixed_bytes(const std::vector<Measurement>& rs, const LocalizeOptions& o) const {
  const int n = o.resolution, cells = n * o.subdivision;
  const int masks = mask_count();
  const auto [P, Q] = polish_factors(cells, o);
  return o.mode == Mode::Heuristic ? 6.0 * (n + 1.0) * (n + 1.0) * (n + 1.0)  // flag bytes per voxel and corner
                                   : masks * (CellMask::bytes_needed(cells) + (Q > 1 ? CellMask::bytes_needed(cells * Q) : 0)) +
                                         64.0 * cells * rs.size() * (std::log2(cells) + 4);
}

bool Localizer::Impl::classify_heuristic(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o,
                                         const GridData& gd, Clock::time_point t0, Clock::time_point deadline) const {
  std::vector<detail::HeuristicReading> hr;
  for (const Measurement& m : rs) {
    const detail::Reading r = detail::reading_interval(m, o);
    hr.push_back(detail::HeuristicReading{m.motion, r.lo, r.hi});
  }
  res.timing.setup_ms = ms_since(t0);
  const auto t1 = Clock::now();
  detail::HeuristicStats hs;
  const detail::OpenClCornerSampler* sampler = nullptr;
  if (o.device == Device::OpenCl) {
#ifdef FDML_HAVE_OPENCL
    sampler = opencl();
#else
    throw Error("device: this build has no OpenCL support (configure with FDML_WITH_OPENCL=ON)");
#endif
  }
  res.cloud = VoxelCloud(res.resolution, detail::classify_heuristic(w, shooter, gd.grid, hr, deadline, hs, sampler));
  res.boxes_classified = hs.corners;
  res.timing.classify_ms = ms_since(t1);
  if (!hs.budget_exceeded) return true;
  res.message = "time budget of " + format_ms(o.time_budget_ms) + " ms exceeded";
  return false;
}

bool Localizer::Impl::classify_certified(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o,
                                         const GridData& gd, double fixed, Clock::time_point t0,
                                         Clock::time_point deadline) const {
  // The grid of s·n nests in the grid of n: fine cell s·i + a lies in coarse cell i.
  const int n = res.resolution, s = o.subdivision;
  LocalizeOptions fine = o;
  fine.resolution = n * s;
  const auto fine_grid = s == 1 ? nullptr : grid_for(n * s);
  detail::Problem p = problem(rs, fine, fine_grid ? *fine_grid : gd);
  const auto reach = o.prune_edges && o.map_index && o.reach_table ? reach_for(fine.resolution) : nullptr;
  p.reach = reach.get();
  res.timing.setup_ms = ms_since(t0);
  const auto t1 = Clock::now();
  detail::RefineLimits lim;
  lim.max_voxels = static_cast<std::uint64_t>((o.memory_budget_mib * 1024 * 1024 - fixed) / kBytesPerVoxel);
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
  res.edge_bounds = st.edge_tests;
  res.timing.classify_ms = ms_since(t1);
  if (!st.budget_exceeded) return true;
  res.message = Clock::now() > lim.deadline ? "time budget of " + format_ms(o.time_budget_ms) + " ms exceeded"
                                            : "memory budget exceeded: the cloud would exceed " +
                                                  std::to_string(lim.max_voxels) + " voxels";
  return false;
}

Result Localizer::localize(const std::vector<Measurement>& rs, const LocalizeOptions& o) const {
  const auto t0 = Clock::now();
  validate(rs, o);
  check_rounding_on_every_thread();
  const int n = o.resolution;
  impl_->check_cells(n * o.subdivision);
  const double fixed = impl_->fixed_bytes(rs, o);
  check_memory(fixed, o);
  Result res;
  res.mode = o.mode;
  res.resolution = n;
  res.readings = static_cast<int>(rs.size());
  res.positions = impl_->map.positions_note();
  const auto gd = impl_->grid_for(n);
  // Budgets beyond a century are no limit (and would overflow the clock's count).
  const auto deadline = o.time_budget_ms < 3e12 ? t0 + std::chrono::microseconds(static_cast<long long>(o.time_budget_ms * 1000))
                                                : Clock::time_point::max();
  const bool classified = o.mode == Mode::Heuristic ? impl_->classify_heuristic(res, rs, o, *gd, t0, deadline)
                                                    : impl_->classify_certified(res, rs, o, *gd, fixed, t0, deadline);
  if (!classified) {
    res.status = Status::BudgetExceeded;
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
  impl_->estimate_components(res, rs, o, gd->grid, deadline);
  res.status = res.components == 0 ? Status::Inconsistent : res.components == 1 ? Status::Unique : Status::Ambiguous;
  res.timing.total_ms = ms_since(t0);
  return res;
}

}  // namespace fdml
