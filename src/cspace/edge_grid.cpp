#include "cspace/edge_grid.hpp"

#include <algorithm>
#include <cmath>

#include "common/visit_marks.hpp"

namespace fdml::detail {
namespace {

// [lo, hi] ⊇ {v.x : v a unit vector between cw and ccw}, for a cone narrower than π/2; `along`
// picks the component (0: x, 1: y). Generous by 1e-6: only containment matters.
void cone_range(Point2 cw, Point2 ccw, int along, double& lo, double& hi) {
  const double ncw = std::hypot(cw.x, cw.y), nccw = std::hypot(ccw.x, ccw.y);
  const double a = (along == 0 ? cw.x : cw.y) / ncw, b = (along == 0 ? ccw.x : ccw.y) / nccw;
  lo = std::min(a, b) - 1e-6;
  hi = std::max(a, b) + 1e-6;
  // The axis direction e = +1 or −1 along this component lies in the cone when cross(cw, e) ≥ 0
  // and cross(e, ccw) ≥ 0 (up to the slack).
  auto holds = [&](double ex, double ey) {
    return cw.x * ey - cw.y * ex >= -1e-6 && ex * ccw.y - ey * ccw.x >= -1e-6 && ex * (cw.x + ccw.x) + ey * (cw.y + ccw.y) > 0;
  };
  if (along == 0 ? holds(1, 0) : holds(0, 1)) hi = 1;
  if (along == 0 ? holds(-1, 0) : holds(0, -1)) lo = -1;
}

}  // namespace

EdgeGrid::EdgeGrid(const std::vector<EdgeData>& a, const std::vector<EdgeData>* b) {
  for (const auto* v : {&a, b})
    if (v)
      for (const EdgeData& e : *v)
        if (e.gate == 0) edges_.push_back(&e);
  if (edges_.empty()) return;
  double x1 = -INFINITY, y1 = -INFINITY;
  x0_ = y0_ = INFINITY;
  for (const EdgeData* e : edges_) {
    x0_ = std::min({x0_, e->ax, e->bx});
    y0_ = std::min({y0_, e->ay, e->by});
    x1 = std::max({x1, e->ax, e->bx});
    y1 = std::max({y1, e->ay, e->by});
  }
  const double w = std::max(x1 - x0_, 1e-9), h = std::max(y1 - y0_, 1e-9);
  // About one edge a cell, and at most 2048 cells a side.
  cell_ = std::max(std::sqrt(w * h / static_cast<double>(edges_.size())), std::max(w, h) / 2048);
  nx_ = static_cast<int>(w / cell_) + 1;
  ny_ = static_cast<int>(h / cell_) + 1;
  auto cells_of = [&](const EdgeData& e, auto&& visit) {
    // A hundredth of a cell more on each side absorbs the rounding of the cell indices.
    const double pad = 0.01 * cell_;
    const int i0 = std::max(0, static_cast<int>((std::min(e.ax, e.bx) - pad - x0_) / cell_));
    const int i1 = std::min(nx_ - 1, static_cast<int>((std::max(e.ax, e.bx) + pad - x0_) / cell_));
    const int j0 = std::max(0, static_cast<int>((std::min(e.ay, e.by) - pad - y0_) / cell_));
    const int j1 = std::min(ny_ - 1, static_cast<int>((std::max(e.ay, e.by) + pad - y0_) / cell_));
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) visit(static_cast<std::size_t>(j) * nx_ + i);
  };
  start_.assign(static_cast<std::size_t>(nx_) * ny_ + 1, 0);
  for (const EdgeData* e : edges_) cells_of(*e, [&](std::size_t c) { ++start_[c + 1]; });
  for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
  ids_.resize(start_.back());
  std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
  for (std::uint32_t id = 0; id < edges_.size(); ++id) cells_of(*edges_[id], [&](std::size_t c) { ids_[fill[c]++] = id; });
}

bool EdgeGrid::annulus_clear(const Fan& f, const Reading& r, long max_cells, std::uint64_t* edge_tests) const {
  if (!f.narrow || !(r.hi < INFINITY)) return false;
  const double r_lo2 = squared_lo(r), r_hi2 = squared_hi(r);
  double cx0, cx1, cy0, cy1;
  cone_range(f.cw, f.ccw, 0, cx0, cx1);
  cone_range(f.cw, f.ccw, 1, cy0, cy1);
  // The annulus's box: P plus t·c for t in [lo, hi] and c in each component's range.
  auto reach = [&](double c0, double c1, double& lo, double& hi) {
    lo = std::min(c0 * r.lo, c0 * r.hi);
    hi = std::max(c1 * r.lo, c1 * r.hi);
  };
  double dx0, dx1, dy0, dy1;
  reach(cx0, cx1, dx0, dx1);
  reach(cy0, cy1, dy0, dy1);
  const double pad = 0.01 * cell_;
  const double xa = f.px.inf() + dx0 - pad, xb = f.px.sup() + dx1 + pad;
  const double ya = f.py.inf() + dy0 - pad, yb = f.py.sup() + dy1 + pad;
  const double gx = x0_ + nx_ * cell_, gy = y0_ + ny_ * cell_;
  if (xb < x0_ || yb < y0_ || xa > gx || ya > gy) return true;  // no edge that far
  auto index = [this](double v, int n) { return static_cast<int>(std::clamp(std::floor(v / cell_), 0.0, n - 1.0)); };
  const int i0 = index(xa - x0_, nx_), i1 = index(xb - x0_, nx_);
  const int j0 = index(ya - y0_, ny_), j1 = index(yb - y0_, ny_);
  if (static_cast<long>(i1 - i0 + 1) * (j1 - j0 + 1) > max_cells) return false;
  thread_local VisitMarks seen;
  seen.begin(edges_.size());
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const std::size_t c = static_cast<std::size_t>(j) * nx_ + i;
      for (std::uint32_t k = start_[c]; k < start_[c + 1]; ++k) {
        const std::uint32_t id = ids_[k];
        if (!seen.first(id)) continue;
        if (edge_tests) ++*edge_tests;
        if (may_meet_annulus(*edges_[id], f, r_lo2, r_hi2)) return false;
      }
    }
  return true;
}

}  // namespace fdml::detail
