#include "cspace/refine.hpp"
#include "common/parallel.hpp"
#include "fdml/error.hpp"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <bit>
#include <climits>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
namespace fdml::detail {
namespace {

// 0, 1, …, m − 1 (at least m entries).
const std::uint32_t* all_edges(std::size_t m) {
  static thread_local std::vector<std::uint32_t> all;
  if (all.size() < m) {
    all.resize(m);
    std::iota(all.begin(), all.end(), 0u);
  }
  return all.data();
}

// Annuli whose box spans more of the edge grid's cells than this are not tested: their edges
// would be many, and one of them nearly always meets the annulus.
constexpr long kAnnulusCells = 64;

// Inherited lists this short are not worth a look-up in the index.
constexpr std::size_t kIndexWorth = 48;

// Whether the mask marks a cell of this grid's cells [i0, i1] × [j0, j1] (a coarser mask's cell
// covers each of its fine cells).
bool mask_any(const Problem& p, const CellMask& mask, int i0, int i1, int j0, int j1) {
  const int s = p.mask_scale;
  return mask.any(i0 / s, i1 / s, j0 / s, j1 / s);
}

// Whether some cell under the real box [x] × [y] is marked in `mask`.
bool may_meet(const Problem& p, const CellMask& mask, const Interval& x, const Interval& y) {
  const BBox2& b = p.grid->box();
  if (x.sup() < b.xmin || x.inf() > b.xmax || y.sup() < b.ymin || y.inf() > b.ymax) return false;
  const Grid& g = *p.grid;
  // A millionth of a cell, plus the rounding of coordinates of this magnitude, absorbs the
  // rounding of the cell index: the box only grows.
  const double sx = 1e-6 * b.width() / g.n() + 1e-14 * (std::abs(b.xmin) + std::abs(b.xmax));
  const double sy = 1e-6 * b.height() / g.n() + 1e-14 * (std::abs(b.ymin) + std::abs(b.ymax));
  return mask_any(p, mask, g.cell_x(x.inf() - sx), g.cell_x(x.sup() + sx), g.cell_y(y.inf() - sy), g.cell_y(y.sup() + sy));
}

// The reading's annulus — every point p + t·u of the fan with t in the reading — holds no point
// where a consistent pose's ray could stop: no edge meets it, and one of its points lies in a
// cell with no part of W⁺ \ W⁻ (so all of it lies inside W⁻, or outside W⁺). Proof:
// proofs/03-enclosure.md (E11), proofs/04-completeness.md (C5 step 4).
bool annulus_excludes(const Problem& p, const Fan& fan, const Reading& r, std::uint64_t* edge_tests) {
  if (p.band) {
    // The point P's centre + t·cw/|cw| for the reading's near end t (0 if it is below 0: a hit
    // is never behind the sensor), on the cone's first edge.
    const double t = std::max(0.0, r.lo);
    const Interval norm = CGAL::sqrt(Interval(fan.cw.x) * fan.cw.x + Interval(fan.cw.y) * fan.cw.y);
    const double cx = 0.5 * (fan.px.inf() + fan.px.sup()), cy = 0.5 * (fan.py.inf() + fan.py.sup());
    const Interval ax = Interval(cx) + Interval(t) * fan.cw.x / norm, ay = Interval(cy) + Interval(t) * fan.cw.y / norm;
    if (may_meet(p, *p.band, ax, ay)) return false;
  }
  return p.edge_grid->annulus_clear(fan, r, kAnnulusCells, edge_tests);
}

// The annulus tests alone over box b, which is about to be split unclassified: each reading they
// clear joins `excluded`. False when that makes more outliers than allowed (b holds no pose).
bool annulus_split(const Problem& p, const Box& b, std::uint32_t& excluded, std::uint64_t* edge_tests) {
  if (!p.prune || !p.edge_grid) return true;
  const Grid& g = *p.grid;
  const Interval x(g.x_lo(b.i0), g.x_hi(b.i1)), y(g.y_lo(b.j0), g.y_hi(b.j1));
  for (std::size_t i = 0; i < p.measurements.size(); ++i) {
    if (excluded & (1u << i)) continue;
    const Fan fan = make_fan(p.measurements[i].table, x, y, b.k0, b.k1 - 1, p.pos_tol);
    if (fan.narrow && annulus_excludes(p, fan, p.measurements[i].reading, edge_tests)) {
      excluded |= 1u << i;
      if (std::popcount(excluded) > p.max_outliers) return false;
    }
  }
  return true;
}

}  // namespace

bool raster_hull(const PixelRaster& r, Interval& x, Interval& y) {
  if (r.yaw != 0) return true;
  const double res = r.resolution;
  const double slack = 1e-9 * res + 1e-13 * (std::abs(r.origin_x) + std::abs(r.origin_y) + (r.width + r.height) * res);
  // The pixels whose squares may meet the box: the slack dwarfs the rounding of these quotients.
  auto first = [&](double v, double origin) { return static_cast<long>(std::floor((v - slack - origin) / res)); };
  auto last = [&](double v, double origin) { return static_cast<long>(std::floor((v + slack - origin) / res)); };
  const long i0 = std::max(0L, first(x.inf(), r.origin_x)), i1 = std::min<long>(r.width - 1, last(x.sup(), r.origin_x));
  const long j0 = std::max(0L, first(y.inf(), r.origin_y)), j1 = std::min<long>(r.height - 1, last(y.sup(), r.origin_y));
  long hi0 = LONG_MAX, hi1 = -1, hj0 = LONG_MAX, hj1 = -1;
  for (long j = j0; j <= j1; ++j) {
    const std::uint8_t* row = r.on.data() + static_cast<std::size_t>(j) * r.width;
    long a = i0, b = i1;
    while (a <= b && !row[a]) ++a;
    if (a > b) continue;
    while (!row[b]) --b;
    hi0 = std::min(hi0, a), hi1 = std::max(hi1, b), hj0 = std::min(hj0, j), hj1 = j;
  }
  if (hi1 < 0) return false;
  const double x0 = std::max(x.inf(), r.origin_x + static_cast<double>(hi0) * res - slack);
  const double x1 = std::min(x.sup(), r.origin_x + static_cast<double>(hi1 + 1) * res + slack);
  const double y0 = std::max(y.inf(), r.origin_y + static_cast<double>(hj0) * res - slack);
  const double y1 = std::min(y.sup(), r.origin_y + static_cast<double>(hj1 + 1) * res + slack);
  if (x0 > x1 || y0 > y1) return false;
  x = Interval(x0, x1);
  y = Interval(y0, y1);
  return true;
}

bool classify_box(const Problem& p, const Box& b, std::span<const std::vector<std::uint32_t>* const> in,
                  std::vector<std::vector<std::uint32_t>>& out, std::uint32_t& excluded, std::uint64_t* edge_tests,
                  bool lists, Positions* within) {
  const Grid& g = *p.grid;
  if (!mask_any(p, p.position_mask(), b.i0, b.i1 - 1, b.j0, b.j1 - 1)) return false;
  Interval x(g.x_lo(b.i0), g.x_hi(b.i1)), y(g.y_lo(b.j0), g.y_hi(b.j1));
  if (p.prune && p.raster && !raster_hull(*p.raster, x, y)) return false;
  const std::size_t m = p.measurements.size();
  out.resize(p.lists());
  int n_excluded = std::popcount(excluded);
  // Reading i excludes the box; false when that makes more outliers than allowed.
  auto exclude = [&](std::uint32_t i) {
    excluded |= 1u << i;
    return ++n_excluded <= p.max_outliers;
  };
  // Each reading's fan, made when first asked for: most boxes go at their first annulus test.
  Fan fans[32];
  std::uint32_t made = 0;
  auto fan_of = [&](std::uint32_t i) -> const Fan& {
    if (!(made & (1u << i))) {
      fans[i] = make_fan(p.measurements[i].table, x, y, b.k0, b.k1 - 1, p.pos_tol);
      made |= 1u << i;
    }
    return fans[i];
  };
  // Each reading's candidate edges: its inherited lists, then the index's where those are shorter.
  struct Start {
    const std::uint32_t* outer;
    std::size_t n_outer;
    const std::uint32_t* inner;
    std::size_t n_inner;
    const std::uint32_t* far;  // W⁺'s edges beyond the reading (classify_interval's `far`)
    std::size_t n_far;
  } start[32];
  const std::uint32_t* all = all_edges(std::max(p.edges->size(), p.inner_edges ? p.inner_edges->size() : 0));
  for (std::size_t i = 0; i < m; ++i) {
    if (excluded & (1u << i)) continue;
    const std::vector<std::uint32_t>* li = p.inner_edges ? in[m + i] : nullptr;
    start[i] = {in[i] ? in[i]->data() : all, in[i] ? in[i]->size() : p.edges->size(), li ? li->data() : all,
                li ? li->size() : (p.inner_edges ? p.inner_edges->size() : 0), nullptr, 0};
    if (in[i] && p.inner_edges) {
      Start& s = start[i];
      const std::size_t near = static_cast<std::size_t>(std::find(s.outer, s.outer + s.n_outer, kFarEdges) - s.outer);
      if (near < s.n_outer) s.far = s.outer + near + 1, s.n_far = s.n_outer - near - 1, s.n_outer = near;
    }
  }
  // Most selective first: the shortest list. An excluded reading's list is stale (a reused list
  // set's, whatever box had it before), so those go last.
  std::uint32_t order[32];
  for (std::uint32_t i = 0; i < m; ++i) order[i] = i;
  auto size_of = [&](std::uint32_t i) { return excluded & (1u << i) ? SIZE_MAX : start[i].n_outer + start[i].n_inner; };
  auto sort_readings = [&] { std::sort(order, order + m, [&](std::uint32_t a, std::uint32_t c) { return size_of(a) < size_of(c); }); };
  sort_readings();
  // The annulus test first: it asks a few edges near the reading's distance, where the edge
  // lists below would bound every edge the box inherited.
  if (p.prune && p.edge_grid)
    for (std::size_t o = 0; o < m; ++o) {
      const std::uint32_t i = order[o];
      if (!(excluded & (1u << i)) && fan_of(i).narrow && annulus_excludes(p, fans[i], p.measurements[i].reading, edge_tests) &&
          !exclude(i))
        return false;
    }
  // The index's lists serve every fan inside theirs, and its sorted list (the exact map's, or
  // W⁻'s) loses the edges beyond the reading at once. Proof: proofs/04-completeness.md (C9).
  if (p.prune && p.list_index) {
    for (std::size_t i = 0; i < m; ++i) {
      Start& s = start[i];
      if (excluded & (1u << i) || (s.n_outer <= kIndexWorth && s.n_inner <= kIndexWorth)) continue;
      if (ListIndex::Lists from; p.list_index->find(fan_of(i), from)) {
        const double r_hi2 = squared_hi(p.measurements[i].reading);
        const std::size_t within = from.cut_at(r_hi2);
        (p.inner_edges ? from.n_inner : from.n_outer) = within;
        // W⁺'s edges beyond the reading are far edges (C5 step 1b).
        const std::size_t near = p.inner_edges ? from.outer_within(r_hi2) : from.n_outer;
        if (near < s.n_outer) s.outer = from.outer, s.n_outer = near, s.far = from.outer + near, s.n_far = from.n_outer - near;
        if (p.inner_edges && from.n_inner < s.n_inner) s.inner = from.inner, s.n_inner = from.n_inner;
      }
    }
    sort_readings();
  }
  // E12: each reading's slabs bound its sensor's positions; moved back by the sensor's offset over
  // the box's headings, they bound the robot's, and every consistent pose meets them all.
  thread_local std::vector<Slab> slabs;
  slabs.clear();
  const bool joint = p.joint && p.prune && p.max_outliers == 0;
  for (std::size_t o = 0; o < m; ++o) {
    const std::uint32_t i = order[o];
    if (excluded & (1u << i)) continue;
    const MeasurementSpec& ms = p.measurements[i];
    const Fan& fan = fan_of(i);
    const std::size_t slabs_before = slabs.size();
    if (!may_meet(p, *p.mask, fan.px, fan.py)) {
      // The sensor would be inside a wall: this reading (its distance or its motion) is an
      // outlier of every pose of the box.
      if (!exclude(i)) return false;
      continue;
    }
    const auto [outer_in, n_outer, inner_in, n_inner, far, n_far] = start[i];
    const EdgeList outer{p.edges, outer_in, n_outer, &out[i], far, n_far};
    if (edge_tests) *edge_tests += outer.n_in;
    BoxClass cls;
    if (p.inner_edges) {
      const EdgeList inner{p.inner_edges, inner_in, n_inner, &out[m + i]};
      if (edge_tests) *edge_tests += inner.n_in;
      cls = classify_interval(outer, inner, may_meet(p, *p.band, fan.px, fan.py), fan, ms.reading, p.prune, nullptr,
                              nullptr, p.entry_edges, lists, joint ? &slabs : nullptr);
    } else {
      cls = classify(*p.edges, outer.in, outer.n_in, out[i], fan, ms.reading, p.prune, nullptr, nullptr,
                     joint ? &slabs : nullptr);
    }
    if (cls == BoxClass::Excluded && !exclude(i)) return false;
    if (slabs.size() > slabs_before && (ms.table.has_offset || p.pos_tol > 0)) {
      Interval ox(-p.pos_tol, p.pos_tol), oy(-p.pos_tol, p.pos_tol);
      if (ms.table.has_offset) {
        const auto [xl, xh] = ms.table.offset_x.query(b.k0, b.k1 - 1);
        const auto [yl, yh] = ms.table.offset_y.query(b.k0, b.k1 - 1);
        ox = ox + Interval(xl, xh);
        oy = oy + Interval(yl, yh);
      }
      for (std::size_t k = slabs_before; k < slabs.size(); ++k) {
        Slab& sl = slabs[k];
        const Interval shift = sl.nx * ox + sl.ny * oy;
        if (std::isfinite(sl.lo)) sl.lo = (Interval(sl.lo) - shift.sup()).inf();
        if (std::isfinite(sl.hi)) sl.hi = (Interval(sl.hi) - shift.inf()).sup();
      }
    }
  }
  Interval kx = x, ky = y;
  if (joint && !slabs.empty() && !contract_by_slabs(kx, ky, slabs)) return false;
  if (within) *within = {kx, ky};
  return true;
}

bool voxel_fan(const Problem& p, std::size_t m, int i, int j, int k, Fan& fan) {
  const Grid& g = *p.grid;
  if (!mask_any(p, p.position_mask(), i, i, j, j)) return false;
  fan = make_fan(p.measurements[m].table, Interval(g.x_lo(i), g.x_hi(i + 1)), Interval(g.y_lo(j), g.y_hi(j + 1)), k, k,
                 p.pos_tol);
  return may_meet(p, *p.mask, fan.px, fan.py);
}

void voxel_acceptance(const Problem& p, const Fan& fan, std::vector<std::pair<double, double>>& out,
                      const EdgeOrder* by_distance) {
  out.clear();
  if (!p.inner_edges) {
    acceptance(*p.edges, fan, out, by_distance);
    return;
  }
  constexpr double inf = std::numeric_limits<double>::infinity();
  thread_local std::vector<std::uint32_t> outer_out, inner_out;
  const std::uint32_t* all = all_edges(std::max(p.edges->size(), p.inner_edges->size()));
  const EdgeList outer{p.edges, all, p.edges->size(), &outer_out};
  const EdgeList inner{p.inner_edges, all, p.inner_edges->size(), &inner_out};
  HBounds h{inf, -inf};
  classify_interval(outer, inner, may_meet(p, *p.band, fan.px, fan.py), fan, Reading{0, inf}, true, &h.lo, &h.hi);
  if (h.lo <= h.hi) out.push_back({h.lo, h.hi});
}

namespace {

// The up to 8 children of a box, halving the axes in `axes` (bit 0: x, 1: y, 2: θ) that are wider
// than one cell.
int split(const Box& b, Box kids[8], unsigned axes = 7) {
  int nk = 0;
  const int im = b.i1 - b.i0 > 1 && (axes & 1) ? (b.i0 + b.i1) / 2 : b.i1;
  const int jm = b.j1 - b.j0 > 1 && (axes & 2) ? (b.j0 + b.j1) / 2 : b.j1;
  const int km = b.k1 - b.k0 > 1 && (axes & 4) ? (b.k0 + b.k1) / 2 : b.k1;
  for (int a = 0; a < 2; ++a)
    for (int c = 0; c < 2; ++c)
      for (int d = 0; d < 2; ++d) {
        const Box k{a ? im : b.i0, a ? b.i1 : im, c ? jm : b.j0, c ? b.j1 : jm, d ? km : b.k0, d ? b.k1 : km};
        if (k.i0 < k.i1 && k.j0 < k.j1 && k.k0 < k.k1) kids[nk++] = k;
      }
  return nk;
}

// A cell's width on each axis in metres, a heading's at the map's mean free path π·A/L (area A,
// boundary length L; Cauchy's mean chord): a ray turned by Δθ moves its hit by about its length
// times Δθ, one moved by Δp by about Δp. It depends on the map alone, so that a query with one more
// reading splits the same boxes and keeps a subset of the voxels.
struct CellWidths {
  double x, y, theta;
};

CellWidths cell_widths(const Problem& p) {
  // W⁻'s rings for a map interval (W⁺'s list holds one-sided strips), the map's otherwise.
  const std::vector<EdgeData>& edges = p.inner_edges ? *p.inner_edges : *p.edges;
  const BBox2& box = p.grid->box();
  double twice_area = 0, length = 0;
  for (const EdgeData& e : edges) {
    if (e.gate != 0) continue;
    // From the box's corner: a map far from the origin loses no digits to cancellation.
    twice_area += (e.ax - box.xmin) * (e.by - box.ymin) - (e.bx - box.xmin) * (e.ay - box.ymin);
    length += std::hypot(e.bx - e.ax, e.by - e.ay);
  }
  double reach = std::numbers::pi * 0.5 * std::abs(twice_area) / length;
  if (!(reach > 0 && reach < std::hypot(box.width(), box.height()))) reach = 0.25 * std::hypot(box.width(), box.height());
  const int n = p.grid->n();
  return {box.width() / n, box.height() / n, reach * 2 * std::numbers::pi / n};
}

// The axes of b worth halving: of those wider than one cell, the ones at least half as wide (in
// metres, CellWidths) as the widest. Halving an axis that is narrow beside another barely narrows
// the enclosures, and would only multiply the boxes that stay undecided.
unsigned split_axes(const Box& b, const CellWidths& w) {
  const int cells[3] = {b.i1 - b.i0, b.j1 - b.j0, b.k1 - b.k0};
  const double width[3] = {cells[0] * w.x, cells[1] * w.y, cells[2] * w.theta};
  double widest = 0;
  for (int a = 0; a < 3; ++a)
    if (cells[a] > 1) widest = std::max(widest, width[a]);
  unsigned axes = 0;
  for (int a = 0; a < 3; ++a)
    if (cells[a] > 1 && width[a] >= 0.5 * widest) axes |= 1u << a;
  return axes;
}

struct Refiner {
  const Problem& p;
  const RefineLimits& limits;
  tbb::enumerable_thread_specific<std::vector<std::uint64_t>> found;
  tbb::enumerable_thread_specific<RefineStats> stats;
  // Spare list sets, per thread. A thread that waits in parallel_for may run another box's task
  // meanwhile, so a box takes a set off the stack and puts it back when done.
  using ListSets = std::vector<std::vector<std::vector<std::uint32_t>>>;
  tbb::enumerable_thread_specific<ListSets> pool;
  std::atomic<std::uint64_t> voxels{0};
  std::atomic<bool> abort{false};
  // Boxes of more than this many cells an axis (at least 2, so never a leaf) are not classified
  // (0: every box is); set when the index's coarsest fans hold every measurement's fan of a box
  // that size.
  int widest = 0;
  // Boxes at least this many cells wide on some axis (half the index's finest cells, and at least
  // 2: a leaf is never split) are split unclassified too, after their annulus tests (0: none).
  // Bounding a wide box's lists costs more than its children's annulus tests and look-ups: warm
  // medians at n = 200-256, lab 3.8 -> 3.0 ms (1,169 -> 180 boxes), tb3_sandbox 14.3 -> 9.1 ms,
  // AWS 15.5 -> 6.8 ms, warehouse 27.0 -> 23.9 ms, against splitting only the boxes whose index
  // lists held more than 150 edges a reading; from a quarter of the finest width, no better.
  int split_from = 0;
  CellWidths widths{};
  // The axes to halve before classifying (0: classify the box): every axis, when one is wider than
  // the index's coarsest fans or split_from cells or more — except the headings where split_axes
  // would not halve them and the index still holds them. Where positions are far wider than
  // headings, the first boxes classified keep wide headings: on the campus at n = 512, 8,192 boxes
  // 64 headings wide instead of 32,768 of 16, and a query's edge bounds fall from 343 M to 119 M.
  unsigned unclassified_axes(const Box& b) const {
    const int cells[3] = {b.i1 - b.i0, b.j1 - b.j0, b.k1 - b.k0};
    const bool keep_theta = !(split_axes(b, widths) & 4u) && !(widest > 0 && cells[2] > widest);
    bool wide = false;
    for (int a = 0; a < (keep_theta ? 2 : 3); ++a)
      wide = wide || (widest > 0 && cells[a] > widest) || (split_from > 0 && cells[a] >= split_from);
    return wide ? (keep_theta ? 3u : 7u) : 0u;
  }

  // Each reading's bins in p.reach.
  std::uint64_t window[32] = {};

  // Per reading and heading cell k, the table's sectors of the cone edges of k (sector_first of
  // its clockwise edge, sector_last of the other).
  std::vector<std::vector<int>> sector_first{}, sector_last{};

  // The readings that p.reach shows no pose of b to hold join `excluded`; false when that makes
  // more outliers than allowed (b holds no pose). Proof: proofs/04-completeness.md (C10).
  bool reach_keeps(const Box& b, std::uint32_t& excluded) const {
    const Grid& g = *p.grid;
    const Interval x(g.x_lo(b.i0), g.x_hi(b.i1)), y(g.y_lo(b.j0), g.y_hi(b.j1));
    const int k0 = b.k0, k1 = b.k1 - 1;
    for (std::size_t i = 0; i < p.measurements.size(); ++i) {
      if (excluded & (1u << i)) continue;
      // The sensor's positions and cone as make_fan() has them, without the cone's normals.
      const HeadingTable& t = p.measurements[i].table;
      Interval px = x, py = y;
      fan_positions(t, k0, k1, p.pos_tol, px, py);
      const std::uint64_t m = fan_narrow(t, k0, k1) ? p.reach->marks(px, py, sector_first[i][k0], sector_last[i][k1])
                                     : p.reach->marks(px, py, 0, p.reach->sectors() - 1);
      if (!(m & window[i])) {
        excluded |= 1u << i;
        if (std::popcount(excluded) > p.max_outliers) return false;
      }
    }
    return true;
  }

  void run(const Box& b, const std::vector<std::vector<std::uint32_t>>& parent_lists, bool has_parent,
           std::uint32_t excluded) {
    if (abort.load(std::memory_order_relaxed)) return;
    if (p.reach && p.prune && !reach_keeps(b, excluded)) return;
    if (const unsigned axes = has_parent ? 0 : unclassified_axes(b); axes) {
      // Wider than the index's fans, or half as wide as its finest: split unclassified (keeping
      // a box is always sound), and let the children start from the index's lists instead of
      // every edge. The annulus tests still run: a reading one clears is excluded for
      // all of the box's children at the cost of one test.
      if (!mask_any(p, p.position_mask(), b.i0, b.i1 - 1, b.j0, b.j1 - 1)) return;
      if (!annulus_split(p, b, excluded, &stats.local().edge_tests)) return;
      descend(b, parent_lists, false, excluded, axes);
      return;
    }
    RefineStats& st = stats.local();
    ++st.boxes;
    if ((st.boxes & 255) == 0 && std::chrono::steady_clock::now() > limits.deadline) {
      abort = true;
      return;
    }
    std::array<const std::vector<std::uint32_t>*, 64> parents{};
    const std::span<const std::vector<std::uint32_t>* const> in(parents.data(), p.lists());
    if (has_parent)
      for (std::size_t i = 0; i < in.size(); ++i) parents[i] = &parent_lists[i];
    // The box's lists, from this thread's spares: a box would otherwise allocate each list anew.
    ListSets& spares = pool.local();
    std::vector<std::vector<std::uint32_t>> lists;
    if (!spares.empty()) {
      lists = std::move(spares.back());
      spares.pop_back();
    }
    struct GiveBack {
      ListSets& to;
      std::vector<std::vector<std::uint32_t>>& lists;
      ~GiveBack() { to.push_back(std::move(lists)); }
    } give_back{spares, lists};
    Positions within;
    if (!classify_box(p, b, in, lists, excluded, &st.edge_tests, !b.leaf(), &within)) return;
    if (b.leaf()) {
      found.local().push_back(voxel_key(b.i0, b.j0, b.k0));
      if (voxels.fetch_add(1, std::memory_order_relaxed) + 1 > limits.max_voxels) abort = true;
      return;
    }
    // Excluded measurements keep their (stale) list; children skip them by the mask.
    descend(b, lists, true, excluded, split_axes(b, widths), &within);
  }

  // Runs b's children, in parallel while they are large; with `within`, only those whose
  // positions meet it (the rest hold no consistent pose, E12).
  void descend(const Box& b, const std::vector<std::vector<std::uint32_t>>& lists, bool has_lists, std::uint32_t excluded,
               unsigned axes, const Positions* within = nullptr) {
    Box kids[8];
    int nk = split(b, kids, axes);
    if (within) {
      const Grid& g = *p.grid;
      int kept = 0;
      for (int c = 0; c < nk; ++c)
        if (g.x_lo(kids[c].i0) <= within->x.sup() && g.x_hi(kids[c].i1) >= within->x.inf() &&
            g.y_lo(kids[c].j0) <= within->y.sup() && g.y_hi(kids[c].j1) >= within->y.inf())
          kids[kept++] = kids[c];
      nk = kept;
    }
    const long volume = static_cast<long>(b.i1 - b.i0) * (b.j1 - b.j0) * (b.k1 - b.k0);
    if (volume > 512) {
      detail::parallel_for(0, nk, [&](int c) {
        RoundingGuard guard;
        run(kids[c], lists, has_lists, excluded);
      });
    } else {
      for (int c = 0; c < nk; ++c) run(kids[c], lists, has_lists, excluded);
    }
  }
};

// `boxes` counts down the classifications left; at 0 the answer is "survives", which is sound.
bool survives(const Problem& p, const Box& b, const std::vector<const std::vector<std::uint32_t>*>& in,
              std::uint32_t excluded, long& boxes) {
  if (--boxes < 0) return true;
  std::vector<std::vector<std::uint32_t>> lists;
  if (!classify_box(p, b, in, lists, excluded, nullptr, !b.leaf())) return false;
  if (b.leaf()) return true;
  std::vector<const std::vector<std::uint32_t>*> mine(lists.size());
  for (std::size_t i = 0; i < lists.size(); ++i) mine[i] = &lists[i];
  Box kids[8];
  const int nk = split(b, kids);
  for (int c = 0; c < nk; ++c)
    if (survives(p, kids[c], mine, excluded, boxes)) return true;
  return false;
}

// The widest boxes (cells an axis) whose fans the index's coarsest level (`fine`: its finest)
// holds for every measurement: a cell of that level (n / 2^l cells, rounded down; its headings fit
// a sector), when the motions' offsets and the position tolerance stay within a fifth of the cell
// (its block is widened by a quarter). 0: none.
int index_widest(const Problem& p, bool fine) {
  if (!p.prune || !p.list_index || p.list_index->empty()) return 0;
  const int level = fine ? p.list_index->last_level() : p.list_index->first_level();
  const int cells = p.grid->n() >> level;
  if (cells < 2) return 0;
  const BBox2& box = p.grid->box();
  const double slack = 0.2 * std::min(box.width(), box.height()) / (1 << level);
  for (const MeasurementSpec& ms : p.measurements) {
    double reach = p.pos_tol;
    if (ms.table.has_offset) {
      const auto [xl, xh] = ms.table.offset_x.query(0, ms.table.n - 1);
      const auto [yl, yh] = ms.table.offset_y.query(0, ms.table.n - 1);
      reach += std::max({std::abs(xl), std::abs(xh), std::abs(yl), std::abs(yh)});
    }
    if (!(reach < slack)) return 0;
  }
  return cells;
}

}  // namespace

bool box_lists(const Problem& p, const Box& b, BoxLists& out) {
  RoundingGuard guard;
  out.excluded = 0;
  return classify_box(p, b, std::vector<const std::vector<std::uint32_t>*>(p.lists(), nullptr), out.lists,
                      out.excluded, nullptr);
}

bool any_survivor(const Problem& p, const Box& root, long max_boxes, const BoxLists* within) {
  RoundingGuard guard;
  std::vector<const std::vector<std::uint32_t>*> in(p.lists(), nullptr);
  if (within)
    for (std::size_t i = 0; i < in.size(); ++i) in[i] = &within->lists[i];
  return survives(p, root, in, within ? within->excluded : 0, max_boxes);
}

std::vector<std::uint64_t> refine(const Problem& p, const RefineLimits& limits, RefineStats& stats) {
  FDML_ASSERT(p.measurements.size() <= 32 && p.lists() <= 64);
  Refiner r{p, limits, {}, {}, {}};
  {
    RoundingGuard guard;
    const int n = p.grid->n();
    r.widest = index_widest(p, false);
    r.widths = cell_widths(p);
    if (const int fine = index_widest(p, true); fine > 0) r.split_from = std::max(2, fine / 2);
    if (p.reach) {
      r.sector_first.resize(p.measurements.size());
      r.sector_last.resize(p.measurements.size());
      for (std::size_t i = 0; i < p.measurements.size(); ++i) {
        const HeadingTable& t = p.measurements[i].table;
        r.window[i] = p.reach->bins(p.measurements[i].reading.lo, p.measurements[i].reading.hi);
        for (int k = 0; k < t.n; ++k) {
          r.sector_first[i].push_back(p.reach->sector_first(t.cw[k]));
          r.sector_last[i].push_back(p.reach->sector_last(t.ccw[k]));
        }
      }
    }
    r.run(Box{0, n, 0, n, 0, n}, {}, false, 0);
  }
  std::vector<std::uint64_t> keys;
  for (auto& v : r.found) keys.insert(keys.end(), v.begin(), v.end());
  std::sort(keys.begin(), keys.end());
  stats = {};
  for (const RefineStats& s : r.stats) {
    stats.boxes += s.boxes;
    stats.edge_tests += s.edge_tests;
  }
  stats.budget_exceeded = r.abort.load();
  return keys;
}

}  // namespace fdml::detail
