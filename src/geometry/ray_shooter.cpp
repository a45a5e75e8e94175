#include "fdml/geometry/ray_shooter.hpp"

#include <gmpxx.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "common/visit_marks.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/predicates.hpp"

namespace fdml {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
// Forward error bound factor for a 2×2 cross product of differences of doubles (each difference,
// product and the final subtraction rounds once); 8 leaves a wide margin over the 3–4 needed.
constexpr double kCrossErr = 8 * kEps;

// |u|: a square root where the squares can neither overflow nor underflow (the unit directions of
// shoot(origin, theta)), std::hypot otherwise; both within an ulp or two.
double norm(Point2 u) {
  const double m = std::max(std::abs(u.x), std::abs(u.y));
  return m > 1e-150 && m < 1e150 ? std::sqrt(u.x * u.x + u.y * u.y) : std::hypot(u.x, u.y);
}

enum class Test { Miss, Hit, Uncertain };

struct Candidate {
  int edge;
  double t_lo, t_hi;
};

// Exact first-hit parameter t of the ray o + t·u on the closed segment [a, b], or false.
bool exact_hit(Point2 o, Point2 u, Point2 a, Point2 b, mpq_class& t) {
  const mpq_class ox(o.x), oy(o.y), ux(u.x), uy(u.y);
  const mpq_class ex = mpq_class(b.x) - mpq_class(a.x), ey = mpq_class(b.y) - mpq_class(a.y);
  const mpq_class wx = mpq_class(a.x) - ox, wy = mpq_class(a.y) - oy;
  const mpq_class den = ux * ey - uy * ex;
  const mpq_class sn = wx * uy - wy * ux;
  if (sgn(den) == 0) {
    if (sgn(sn) != 0) return false;  // parallel, not collinear
    const mpq_class uu = ux * ux + uy * uy;
    const mpq_class ta = (wx * ux + wy * uy) / uu;
    const mpq_class tb = ((mpq_class(b.x) - ox) * ux + (mpq_class(b.y) - oy) * uy) / uu;
    const mpq_class lo = std::min(ta, tb), hi = std::max(ta, tb);
    if (sgn(hi) < 0) return false;
    t = sgn(lo) < 0 ? mpq_class(0) : lo;
    return true;
  }
  const mpq_class tn = wx * ey - wy * ex;
  t = tn / den;
  if (sgn(t) < 0) return false;
  const mpq_class s = sn / den;
  return sgn(s) >= 0 && s <= 1;
}

}  // namespace

struct RayShooter::Impl {
  std::vector<Edge> edges;
  BBox2 box;  // padded grid box
  int g = 1;
  double cell_w = 1, cell_h = 1;
  std::vector<std::uint32_t> cell_start;  // CSR over g*g cells
  std::vector<std::uint32_t> cell_edges;
  mutable std::atomic<long> fallbacks{0};

  Test test(int e, Point2 o, Point2 u, double& t, double& terr) const {
    const Edge& ed = edges[e];
    const double ex = ed.b.x - ed.a.x, ey = ed.b.y - ed.a.y;
    const double wx = ed.a.x - o.x, wy = ed.a.y - o.y;
    // Both endpoints certainly on one side of the ray's line, or certainly behind the origin:
    // a miss whatever den is (this keeps parallel walls off the exact path).
    const double bx = ed.b.x - o.x, by = ed.b.y - o.y;
    const double sa = wx * u.y - wy * u.x, sb = bx * u.y - by * u.x;
    const double esa = kCrossErr * (std::abs(wx * u.y) + std::abs(wy * u.x));
    const double esb = kCrossErr * (std::abs(bx * u.y) + std::abs(by * u.x));
    if ((sa > esa && sb > esb) || (sa < -esa && sb < -esb)) return Test::Miss;
    const double da = wx * u.x + wy * u.y, db = bx * u.x + by * u.y;
    const double eda = kCrossErr * (std::abs(wx * u.x) + std::abs(wy * u.y));
    const double edb = kCrossErr * (std::abs(bx * u.x) + std::abs(by * u.y));
    if (da < -eda && db < -edb) return Test::Miss;
    double den = u.x * ey - u.y * ex;
    double tn = wx * ey - wy * ex;
    double sn = sa;
    const double eden = kCrossErr * (std::abs(u.x * ey) + std::abs(u.y * ex));
    const double etn = kCrossErr * (std::abs(wx * ey) + std::abs(wy * ex));
    const double esn = esa;
    if (den < 0) {
      den = -den;
      tn = -tn;
      sn = -sn;
    }
    if (tn < -etn || sn < -esn || sn - den > esn + eden) {
      // Certain misses still need den's sign to be certain, except for the t<0 / s<0 tests
      // that do not depend on a tiny den flipping: a flipped den flips tn and sn together.
      if (den > eden) return Test::Miss;
    }
    if (den <= eden) {
      t = 0;
      terr = std::numeric_limits<double>::infinity();
      return Test::Uncertain;
    }
    t = tn / den;
    terr = std::abs(t) * (etn / std::max(std::abs(tn), std::numeric_limits<double>::min()) +
                          eden / den + 2 * kEps) +
           std::numeric_limits<double>::min();  // smallest normal: a subnormal operand costs a microcode assist per ray
    if (tn > etn && sn > esn && den - sn > esn + eden) return Test::Hit;
    return Test::Uncertain;
  }

  RayHit exact_among(Point2 o, Point2 u, const Candidate* c, std::size_t nc) const {
    fallbacks.fetch_add(1, std::memory_order_relaxed);
    RayHit best;
    mpq_class best_t, t;
    for (std::size_t i = 0; i < nc; ++i) {
      if (!exact_hit(o, u, edges[c[i].edge].a, edges[c[i].edge].b, t)) continue;
      if (!best.hit || t < best_t || (t == best_t && c[i].edge < best.edge)) {
        best.hit = true;
        best.edge = c[i].edge;
        best_t = t;
      }
    }
    if (best.hit) best.distance = best_t.get_d() * norm(u);
    return best;
  }
};

RayShooter::RayShooter(const Workspace& w) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.edges = w.edges();
  const BBox2 b = w.bbox();
  const double pad = 1e-6 * std::max({b.width(), b.height(), std::abs(b.xmin), std::abs(b.ymin),
                                      std::abs(b.xmax), std::abs(b.ymax), 1e-300});
  m.box = {b.xmin - pad, b.ymin - pad, b.xmax + pad, b.ymax + pad};
  m.g = std::clamp(static_cast<int>(std::ceil(1.5 * std::sqrt(static_cast<double>(m.edges.size())))), 1, 1024);
  m.cell_w = m.box.width() / m.g;
  m.cell_h = m.box.height() / m.g;
  const int g = m.g;
  std::vector<std::vector<std::uint32_t>> cells(static_cast<std::size_t>(g) * g);
  // Edges go into every cell their bounding box meets, widened by a small margin so that the
  // rounding of the traversal below can never skip an edge near a cell corner.
  const double mx = 1e-7 * m.cell_w, my = 1e-7 * m.cell_h;
  for (std::uint32_t e = 0; e < m.edges.size(); ++e) {
    const Edge& ed = m.edges[e];
    auto ci = [&](double x) { return cell_index((x - m.box.xmin) / m.cell_w, g); };
    auto cj = [&](double y) { return cell_index((y - m.box.ymin) / m.cell_h, g); };
    const int i0 = ci(std::min(ed.a.x, ed.b.x) - mx), i1 = ci(std::max(ed.a.x, ed.b.x) + mx);
    const int j0 = cj(std::min(ed.a.y, ed.b.y) - my), j1 = cj(std::max(ed.a.y, ed.b.y) + my);
    const double ex = ed.b.x - ed.a.x, ey = ed.b.y - ed.a.y;
    const double len = std::hypot(ex, ey);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        // Skip cells of the bounding box that the segment's line clearly misses.
        const double cx = m.box.xmin + (i + 0.5) * m.cell_w, cy = m.box.ymin + (j + 0.5) * m.cell_h;
        const double dist = std::abs(ex * (cy - ed.a.y) - ey * (cx - ed.a.x)) / len;
        if (dist > 0.75 * (m.cell_w + m.cell_h)) continue;
        cells[static_cast<std::size_t>(j) * g + i].push_back(e);
      }
  }
  m.cell_start.assign(cells.size() + 1, 0);
  for (std::size_t c = 0; c < cells.size(); ++c) m.cell_start[c + 1] = m.cell_start[c] + cells[c].size();
  m.cell_edges.reserve(m.cell_start.back());
  for (const auto& c : cells) m.cell_edges.insert(m.cell_edges.end(), c.begin(), c.end());
}

RayShooter::~RayShooter() = default;
RayShooter::RayShooter(RayShooter&&) noexcept = default;
RayShooter& RayShooter::operator=(RayShooter&&) noexcept = default;

Location RayShooter::locate(Point2 p) const {
  const Impl& m = *impl_;
  if (!(p.x >= m.box.xmin && p.x <= m.box.xmax && p.y >= m.box.ymin && p.y <= m.box.ymax)) return Location::Outside;
  // An edge that the ray from p to +x crosses passes through its crossing point (x*, p.y),
  // x* ≥ p.x: a cell of p's row at or right of p's, where the edge is listed.
  const int g = m.g;
  const int i0 = cell_index((p.x - m.box.xmin) / m.cell_w, g), j = cell_index((p.y - m.box.ymin) / m.cell_h, g);
  thread_local detail::VisitMarks seen;
  seen.begin(m.edges.size());
  bool inside = false;
  for (int i = i0; i < g; ++i) {
    const std::size_t c = static_cast<std::size_t>(j) * g + i;
    for (std::uint32_t k = m.cell_start[c]; k < m.cell_start[c + 1]; ++k) {
      const std::uint32_t e = m.cell_edges[k];
      if (!seen.first(e)) continue;
      // Workspace::locate's rule, edge by edge over every ring at once.
      if (on_edge_or_crossing(p, m.edges[e].a, m.edges[e].b, inside)) return Location::Boundary;
    }
  }
  return inside ? Location::Inside : Location::Outside;
}

double RayShooter::distance_to_boundary(Point2 p) const {
  const Impl& m = *impl_;
  const int g = m.g;
  const int ci = cell_index((p.x - m.box.xmin) / m.cell_w, g), cj = cell_index((p.y - m.box.ymin) / m.cell_h, g);
  double best = std::numeric_limits<double>::infinity();
  auto visit = [&](int i, int j) {
    const std::size_t c = static_cast<std::size_t>(j) * g + i;
    for (std::uint32_t k = m.cell_start[c]; k < m.cell_start[c + 1]; ++k) {
      const Edge& e = m.edges[m.cell_edges[k]];
      best = std::min(best, distance_to_segment(p, e.a, e.b));
    }
  };
  // Every point of an edge lies in a cell that lists it, so an edge not met yet lies wholly
  // outside the square of cells visited, at least `reach` from p.
  for (int r = 0;; ++r) {
    const int i0 = ci - r, i1 = ci + r, j0 = cj - r, j1 = cj + r;
    for (int j = std::max(j0, 0); j <= std::min(j1, g - 1); ++j) {
      if (j == j0 || j == j1) {
        for (int i = std::max(i0, 0); i <= std::min(i1, g - 1); ++i) visit(i, j);
      } else {
        if (i0 >= 0) visit(i0, j);
        if (i1 < g && i1 != i0) visit(i1, j);
      }
    }
    if (i0 <= 0 && j0 <= 0 && i1 >= g - 1 && j1 >= g - 1) return best;
    double reach = std::numeric_limits<double>::infinity();
    if (i0 > 0) reach = std::min(reach, p.x - (m.box.xmin + i0 * m.cell_w));
    if (i1 < g - 1) reach = std::min(reach, m.box.xmin + (i1 + 1) * m.cell_w - p.x);
    if (j0 > 0) reach = std::min(reach, p.y - (m.box.ymin + j0 * m.cell_h));
    if (j1 < g - 1) reach = std::min(reach, m.box.ymin + (j1 + 1) * m.cell_h - p.y);
    if (best < reach * (1 - 1e-9)) return best;  // the margin covers the rounding of `reach`
  }
}

long RayShooter::exact_fallbacks() const { return impl_->fallbacks.load(std::memory_order_relaxed); }

RayHit RayShooter::shoot(Point2 origin, double theta) const {
  return shoot(origin, Point2{std::cos(theta), std::sin(theta)});
}

RayHit RayShooter::shoot(Point2 o, Point2 u) const {
  const Impl& m = *impl_;
  FDML_ASSERT(u.x != 0 || u.y != 0);
  // A NaN direction would step through no cell and never leave the traversal.
  FDML_ASSERT(std::isfinite(o.x) && std::isfinite(o.y) && std::isfinite(u.x) && std::isfinite(u.y));
  // Clip the ray to the grid box (slab method).
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  const double lo[2] = {m.box.xmin, m.box.ymin}, hi[2] = {m.box.xmax, m.box.ymax};
  const double oc[2] = {o.x, o.y}, uc[2] = {u.x, u.y};
  for (int a = 0; a < 2; ++a) {
    if (uc[a] == 0) {
      if (oc[a] < lo[a] || oc[a] > hi[a]) return {};
      continue;
    }
    double ta = (lo[a] - oc[a]) / uc[a], tb = (hi[a] - oc[a]) / uc[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) return {};

  // Amanatides–Woo traversal from the entry point.
  const double px = o.x + t0 * u.x, py = o.y + t0 * u.y;
  int i = cell_index((px - m.box.xmin) / m.cell_w, m.g);
  int j = cell_index((py - m.box.ymin) / m.cell_h, m.g);
  const int si = u.x > 0 ? 1 : (u.x < 0 ? -1 : 0), sj = u.y > 0 ? 1 : (u.y < 0 ? -1 : 0);
  const double inf = std::numeric_limits<double>::infinity();
  auto next_boundary = [&](int c, int s, double base, double w, double oc_, double uc_) {
    if (s == 0) return inf;
    return (base + (c + (s > 0 ? 1 : 0)) * w - oc_) / uc_;
  };
  double tmx = next_boundary(i, si, m.box.xmin, m.cell_w, o.x, u.x);
  double tmy = next_boundary(j, sj, m.box.ymin, m.cell_h, o.y, u.y);
  const double tdx = si ? m.cell_w / std::abs(u.x) : inf, tdy = sj ? m.cell_h / std::abs(u.y) : inf;

  Candidate local[64];
  std::vector<Candidate> spill;
  std::size_t nc = 0;
  auto push = [&](Candidate c) {
    if (nc < 64) local[nc] = c;
    else {
      if (spill.empty()) spill.assign(local, local + 64);
      spill.push_back(c);
    }
    ++nc;
  };
  double best_hi = inf;
  int best_edge = -1;
  double best_t = 0;
  bool uncertain = false;
  for (;;) {
    const std::size_t c = static_cast<std::size_t>(j) * m.g + i;
    for (std::uint32_t k = m.cell_start[c]; k < m.cell_start[c + 1]; ++k) {
      const int e = static_cast<int>(m.cell_edges[k]);
      double t, terr;
      const Test r = m.test(e, o, u, t, terr);
      if (r == Test::Miss) continue;
      const double tlo = t - terr, thi = t + terr;
      if (tlo > best_hi) continue;
      // Edges repeated across cells are pushed again; the exact pass tolerates duplicates.
      push({e, tlo, thi});
      if (r == Test::Uncertain) uncertain = true;
      else if (thi < best_hi || (thi == best_hi && e < best_edge)) {
        best_hi = thi;
        best_edge = e;
        best_t = t;
      }
    }
    const double t_exit = std::min(tmx, tmy);
    if (best_hi < t_exit || t_exit > t1) break;
    if (tmx < tmy) {
      i += si;
      tmx += tdx;
      if (i < 0 || i >= m.g) break;
    } else {
      j += sj;
      tmy += tdy;
      if (j < 0 || j >= m.g) break;
    }
  }
  const Candidate* cs = nc <= 64 ? local : spill.data();
  if (!uncertain) {
    if (best_edge < 0) return {};
    // The winner is certain unless another distinct candidate's interval reaches below its top.
    bool tie = false;
    for (std::size_t k = 0; k < nc && !tie; ++k)
      tie = cs[k].edge != best_edge && cs[k].t_lo <= best_hi;
    if (!tie) {
      // The edge is certain; its double t may not be (a nearly parallel edge): when its bound
      // exceeds RayHit's 1e-13 (400 ε), t is redone exactly.
      if (best_hi - best_t > 400 * kEps * best_t) {
        mpq_class t;
        FDML_ASSERT(exact_hit(o, u, m.edges[best_edge].a, m.edges[best_edge].b, t));
        best_t = t.get_d();
      }
      return {true, best_t * norm(u), best_edge};
    }
  }
  std::vector<Candidate> keep;
  for (std::size_t k = 0; k < nc; ++k)
    if (cs[k].t_lo <= best_hi) keep.push_back(cs[k]);
  return m.exact_among(o, u, keep.data(), keep.size());
}

RayHit RayShooter::shoot_exact_brute_force(Point2 o, Point2 u) const {
  FDML_ASSERT(std::isfinite(o.x) && std::isfinite(o.y) && std::isfinite(u.x) && std::isfinite(u.y));
  std::vector<Candidate> all;
  for (int e = 0; e < static_cast<int>(impl_->edges.size()); ++e) all.push_back({e, 0, 0});
  return impl_->exact_among(o, u, all.data(), all.size());
}

}  // namespace fdml
