#include "localize/localizer_impl.hpp"

namespace fdml {
using namespace query;

// Polish's masks of N cells per axis: the cached ones of the whole grid if there are, else those
// of the cells that a sensor of a pose in `spans` (index boxes of n voxels per axis) may reach
// under the readings' motions, and the points ahead of it where the annulus test looks (its
// reading's near end). A one-shot query whose readings are short next to the map need not pay
// for a mask of the whole map; cells outside the window count as marked. With the map index (a
// Localizer that serves many queries) the whole map's are built at the second query and kept:
// building each query's window cost nav2's warehouse 22-109 ms a warm query.
std::shared_ptr<const GridData> Localizer::Impl::polish_masks(int N, int n, const std::vector<detail::Box>& spans,
                                             const std::vector<Measurement>& rs, const LocalizeOptions& o) const {
  {
    std::lock_guard lock(cache_mutex);
    if (const auto it = grids.find(N); it != grids.end()) return it->second;
  }
  if (o.map_index && o.prune_edges && polish_windows.fetch_add(1) > 0) return grid_for(N);
  double reach = 0, ahead = 0;
  for (const Measurement& m : rs) {
    reach = std::max(reach, std::hypot(m.motion.dx, m.motion.dy));
    ahead = std::max(ahead, detail::reading_interval(m, o).lo);  // where the annulus test looks (refine.cpp)
  }
  // Enclosures of the sensor offset over a voxel's headings may overshoot it by about its
  // angular width: 8/n > 2π/n.
  reach = reach * (1 + 8.0 / n) + o.motion_tolerance_xy + ahead;
  if (!std::isfinite(reach)) return grid_for(N);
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

// The grids that localize() and polish() take from the caches at these options: the whole map's
// polish masks only with the map index (a query without it builds a window of its own).
void Localizer::Impl::prepare(const LocalizeOptions& o) const {
  const int n = o.resolution, cells = n * o.subdivision;
  grid_for(n);
  if (o.mode != Mode::Certified) return;
  grid_for(cells);
  if (o.map_index && o.prune_edges && o.reach_table) reach_for(cells);
  const auto [P, Q] = polish_factors(cells, o);
  if (P <= 1) return;
  if (Q > 1 && o.map_index && o.prune_edges) grid_for(cells * Q);
  if (Q != P) polish_grid_for(cells * P);
}

// LocalizeOptions::polish on the cloud of `res` (classified on gd's grid, s = gd.n / n cells
// per voxel and axis): the voxels of small components need one sub-voxel of s·P per axis that
// fits every reading; the labels are those of res.cloud and are updated. Proof: proofs/05 Theorem P.
void Localizer::Impl::polish(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o, const GridData& gd,
            std::chrono::steady_clock::time_point deadline) const {
  const int n = res.resolution, s = gd.grid.n() / n;
  const auto [P, Q] = polish_factors(gd.grid.n(), o);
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
    if (Clock::now() > deadline) return;  // its voxels then start from every edge, or keep (below)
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

}  // namespace fdml
