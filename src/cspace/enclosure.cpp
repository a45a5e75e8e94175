#include "cspace/enclosure.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <tuple>

namespace fdml::detail {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTurn = 4;  // a full turn in diamond angles (direction_arc)

Interval hull(const Interval& a, const Interval& b) {
  return {std::min(a.inf(), b.inf()), std::max(a.sup(), b.sup())};
}

// Lower bound of the gap between two intervals (0 if they may overlap).
double gap(const Interval& a, const Interval& b) {
  const double g1 = (Interval(b.inf()) - Interval(a.sup())).inf();
  const double g2 = (Interval(a.inf()) - Interval(b.sup())).inf();
  return std::max({0.0, g1, g2});
}

// Upper bound of the largest |p − q| over p ∈ a, q ∈ b (one axis).
double spread(const Interval& a, const Interval& b) {
  return std::max((Interval(b.sup()) - Interval(a.inf())).sup(), (Interval(a.sup()) - Interval(b.inf())).sup());
}

// Clips s ∈ [s0, s1] of the segment a + s(b − a) to {f ≥ 0} for f affine along it, given
// enclosures fa ∋ f(a) and fb ∋ f(b). Returns false if the clipped part is certainly empty.
[[gnu::always_inline]] inline bool clip_affine(const Interval& fa, const Interval& fb, double& s0, double& s1) {
  if (fa.sup() < 0 && fb.sup() < 0) return false;
  if (fa.inf() >= 0 && fb.inf() >= 0) return true;
  // f(s) = fa + s(fb − fa). With fa certainly negative, f(s) ≥ 0 needs s ≥ |fa|/(|fa| + fb),
  // which is smallest for the least |fa| and the largest fb; symmetrically at the other end.
  // Both ends are handled independently, so a narrower box can only clip more (proofs 05).
  if (fa.sup() < 0) {
    const Interval na(-fa.sup());
    s0 = std::max(s0, (na / (na + fb.sup())).inf());
  }
  if (fb.sup() < 0) {
    const Interval nb(-fb.sup());
    s1 = std::min(s1, (Interval(fa.sup()) / (Interval(fa.sup()) + nb)).sup());
  }
  return s0 <= s1;
}

// The half-plane {E : n·E ≥ c}, which contains the fan.
bool clip(double ax, double ay, double bx, double by, Point2 n, double c, double& s0, double& s1) {
  return clip_affine(Interval(n.x) * ax + Interval(n.y) * ay - c, Interval(n.x) * bx + Interval(n.y) * by - c, s0, s1);
}

// cross(b − a, E − a) for w's end points a, b: E is on the closed left side of w's line iff ≥ 0.
Interval left_of(const EdgeData& w, double x, double y) {
  return (Interval(w.bx) - w.ax) * (Interval(y) - w.ay) - (Interval(w.by) - w.ay) * (Interval(x) - w.ax);
}

// The closed left side of the line through w's end points.
bool clip_left_of(const EdgeData& w, double ax, double ay, double bx, double by, double& s0, double& s1) {
  return clip_affine(left_of(w, ax, ay), left_of(w, bx, by), s0, s1);
}

// A monotone stand-in for the angle of (x, y) ≠ 0, in [0, 4): the position along the diamond
// |x| + |y| = 1, counter-clockwise from (1, 0). Over an arc it grows by at most the arc's angle
// (dp/dφ = 1/(|cos φ| + |sin φ|)² ∈ [1/2, 1]), and opposite directions differ by 2. Divisions
// only: no libm call, whatever the rounding mode.
double diamond(double x, double y) {
  const double s = std::abs(x) + std::abs(y);
  if (y >= 0) return x >= 0 ? y / s : 1 - x / s;
  return x < 0 ? 2 - y / s : 3 + x / s;
}

// An arc [from, from + width] of diamond angles that holds the direction from every point within
// r of c to every point of e; width 4 (any direction) when that disc comes near e. Doubles, not
// intervals: each rounding is bounded by `err` and the arc is widened by more.
// Proof: proofs/03-enclosure.md (E10).
std::pair<double, double> direction_arc(double cx, double cy, double r, const EdgeData& e) {
  constexpr std::pair<double, double> any{0.0, kTurn};
  const double scale = std::max({std::abs(e.ax), std::abs(e.ay), std::abs(e.bx), std::abs(e.by), std::abs(cx), std::abs(cy)});
  const double err = 8 * std::numeric_limits<double>::epsilon() * scale;  // of each difference below
  const double ax = e.ax - cx, ay = e.ay - cy, bx = e.bx - cx, by = e.by - cy;
  // Every point of e is at least d from c: the gap to e's bounding box.
  const double gx = std::max({0.0, std::min(ax, bx), -std::max(ax, bx)});
  const double gy = std::max({0.0, std::min(ay, by), -std::max(ay, by)});
  const double g = std::max(gx, gy) < 1e150 ? std::sqrt(gx * gx + gy * gy) : std::hypot(gx, gy);
  const double d = g * (1 - 1e-12) - 2 * err;
  const double reach = r * (1 + 1e-12) + 2 * err;
  if (!(d > 2 * reach)) return any;
  const double pa = diamond(ax, ay), pb = diamond(bx, by);
  // Seen from c, off e's line by at least d > 0, e spans the shorter arc between its ends.
  double sweep = pb - pa;
  if (sweep > 2) sweep -= kTurn;
  if (sweep < -2) sweep += kTurn;
  const double from = sweep >= 0 ? pa : pb, width = std::abs(sweep);
  // From p within r of c, the direction to a point X of e turns by at most
  // asin(r / |X − c|) ≤ 1.05 r / d radians (r / d < 1/2), and the diamond angle by no more.
  const double widen = 1.05 * reach / d + 4 * err / d + 1e-9;
  if (width > 2 - 1e-6 || width + 2 * widen >= kTurn) return any;
  return {from - widen, width + 2 * widen};
}

// Whether the diamond arcs [a, a + wa] and [b, b + wb] share a direction (a, b in (−2, 6),
// widths in [0, 4]).
bool arcs_meet(double a, double wa, double b, double wb) {
  if (wa >= kTurn || wb >= kTurn) return true;
  double d = b - a;
  if (d < 0) d += kTurn;
  if (d < 0) d += kTurn;
  if (d >= kTurn) d -= kTurn;
  if (d >= kTurn) d -= kTurn;
  return d <= wa || d >= kTurn - wb;
}

// The edge from a to b, free side on its left, with its neighbours on its chain.
EdgeData edge_from(Point2 a, Point2 b, std::uint32_t prev, std::uint32_t next) {
  const Interval ex = Interval(b.x) - a.x, ey = Interval(b.y) - a.y;
  const Interval len = CGAL::sqrt(ex * ex + ey * ey);
  const Interval nx = -ey / len, ny = ex / len;  // left normal: free space side
  return {a.x, a.y, b.x, b.y, nx, ny, nx * a.x + ny * a.y, prev, next};
}

}  // namespace

std::vector<EdgeData> make_edge_data(const Workspace& w) {
  std::vector<EdgeData> out;
  out.reserve(w.edges().size());
  for (const Edge& e : w.edges()) out.push_back(edge_from(e.a, e.b, 0, 0));
  // Workspace::edges() lists each ring's edges in order, ring after ring.
  const auto& we = w.edges();
  for (std::size_t first = 0; first < we.size();) {
    std::size_t last = first;
    while (last + 1 < we.size() && we[last + 1].ring == we[first].ring) ++last;
    for (std::size_t k = first; k <= last; ++k) {
      out[k].prev = static_cast<std::uint32_t>(k == first ? last : k - 1);
      out[k].next = static_cast<std::uint32_t>(k == last ? first : k + 1);
    }
    first = last + 1;
  }
  return out;
}

void append_two_sided(const std::vector<Edge>& walls, std::vector<EdgeData>& out) {
  for (const Edge& w : walls)
    for (const auto& [a, b] : {std::pair{w.a, w.b}, std::pair{w.b, w.a}}) {
      const auto self = static_cast<std::uint32_t>(out.size());
      out.push_back(edge_from(a, b, self, self));
    }
}

void append_strips(const std::vector<WallStrip>& strips, std::vector<EdgeData>& out) {
  for (const WallStrip& s : strips) {
    const auto self = static_cast<std::uint32_t>(out.size());
    out.push_back(edge_from(s.face.a, s.face.b, self, self));
    out.back().gate = s.depth;
  }
}

void fan_positions(const HeadingTable& t, int k0, int k1, double pos_tol, Interval& x, Interval& y) {
  if (t.has_offset) {
    const auto [xl, xh] = t.offset_x.query(k0, k1);
    const auto [yl, yh] = t.offset_y.query(k0, k1);
    x = x + Interval(xl, xh);
    y = y + Interval(yl, yh);
  }
  if (pos_tol > 0) {
    x = x + Interval(-pos_tol, pos_tol);
    y = y + Interval(-pos_tol, pos_tol);
  }
}

Fan make_fan(const HeadingTable& t, Interval x, Interval y, int k0, int k1, double pos_tol) {
  Fan f;
  fan_positions(t, k0, k1, pos_tol, x, y);
  f.px = x;
  f.py = y;
  f.narrow = fan_narrow(t, k0, k1);
  if (f.narrow) f.set_cone(t.cw[k0], t.ccw[k1]);
  return f;
}

void Fan::set_cone(Point2 cw_, Point2 ccw_) {
  narrow = true;
  cw = cw_;
  ccw = ccw_;
  // Fan ⊆ {E : n·E ≥ min over P of n·p} for each half-plane normal n of the cone.
  nr = {-cw.y, cw.x};
  nl = {ccw.y, -ccw.x};
  cr = (Interval(nr.x) * px + Interval(nr.y) * py).inf();
  cl = (Interval(nl.x) * px + Interval(nl.y) * py).inf();
  // The box faces whose normals lie in the polar cone: with the two cone edges, these are all
  // the facets of P ⊕ Cone.
  face_x0 = cw.x >= 0 && ccw.x >= 0;
  face_x1 = cw.x <= 0 && ccw.x <= 0;
  face_y0 = cw.y >= 0 && ccw.y >= 0;
  face_y1 = cw.y <= 0 && ccw.y <= 0;
}

namespace {

// Encloses the end points of e's part inside the fan (and, with `wall`, on wall's closed free
// side); false if that part is certainly empty.
struct Piece {
  Interval x0, y0, x1, y1;
};

// Whether e lies wholly outside one of a narrow fan's two cone half-planes: clip_to_fan's first
// two clips, in plain doubles. Under upward rounding each sum is no less than its exact value,
// so the test is no more eager than clip()'s (fa.sup() < 0 iff n·a rounded up < c); it only
// skips the intervals for the many edges of an inherited list that lie beside the cone.
[[gnu::always_inline]] inline bool beside_cone(const EdgeData& e, const Fan& f) {
  return (f.nr.x * e.ax + f.nr.y * e.ay < f.cr && f.nr.x * e.bx + f.nr.y * e.by < f.cr) ||
         (f.nl.x * e.ax + f.nl.y * e.ay < f.cl && f.nl.x * e.bx + f.nl.y * e.by < f.cl);
}

[[gnu::always_inline]] inline bool clip_to_fan(const EdgeData& e, const Fan& f, const EdgeData* wall, Piece& out) {
  double s0 = 0, s1 = 1;
  if (f.narrow) {
    // The clip to the cone's two half-planes and the box faces behind it (Fan::set_cone) is the
    // clip to the exact fan, so nested fans give nested clips.
    if (!clip(e.ax, e.ay, e.bx, e.by, f.nr, f.cr, s0, s1)) return false;
    if (!clip(e.ax, e.ay, e.bx, e.by, f.nl, f.cl, s0, s1)) return false;
    const double px0 = f.px.inf(), px1 = f.px.sup(), py0 = f.py.inf(), py1 = f.py.sup();
    // x ≥ px0 is the half-plane (1, 0)·E ≥ px0, and so on: one subtraction each.
    if (f.face_x0 && !clip_affine(Interval(e.ax) - px0, Interval(e.bx) - px0, s0, s1)) return false;
    if (f.face_x1 && !clip_affine(Interval(px1) - e.ax, Interval(px1) - e.bx, s0, s1)) return false;
    if (f.face_y0 && !clip_affine(Interval(e.ay) - py0, Interval(e.by) - py0, s0, s1)) return false;
    if (f.face_y1 && !clip_affine(Interval(py1) - e.ay, Interval(py1) - e.by, s0, s1)) return false;
  }
  if (wall && !clip_left_of(*wall, e.ax, e.ay, e.bx, e.by, s0, s1)) return false;
  // Enclose the clipped piece's end points.
  const Interval dx = Interval(e.bx) - e.ax, dy = Interval(e.by) - e.ay;
  out.x0 = s0 == 0 ? Interval(e.ax) : Interval(e.ax) + dx * s0;
  out.y0 = s0 == 0 ? Interval(e.ay) : Interval(e.ay) + dy * s0;
  out.x1 = s1 == 1 ? Interval(e.bx) : Interval(e.ax) + dx * s1;
  out.y1 = s1 == 1 ? Interval(e.by) : Interval(e.ay) + dy * s1;
  return true;
}

}  // namespace

bool bound_edge(const EdgeData& e, const Fan& f, EdgeBound& out, const EdgeData* wall) {
  if (f.narrow && beside_cone(e, f)) return false;
  // Back-face test: a ray from a point of W meets the boundary first on an edge whose closed
  // left side holds the ray's origin (at a vertex, on at least one of its two edges).
  const Interval side = e.nx * f.px + e.ny * f.py - e.c;
  if (side.sup() < 0) return false;
  // A strip bounds only rays from beyond its gate: no smaller box of these positions has one.
  if (e.gate > 0 && side.sup() <= e.gate) return false;
  out.may_meet_positions = e.gate == 0 && side.inf() <= 0 && std::min(e.ax, e.bx) <= f.px.sup() && std::max(e.ax, e.bx) >= f.px.inf() &&
                           std::min(e.ay, e.by) <= f.py.sup() && std::max(e.ay, e.by) >= f.py.inf();

  Piece piece;
  if (!clip_to_fan(e, f, wall, piece)) return false;
  const Interval &e0x = piece.x0, &e0y = piece.y0, &e1x = piece.x1, &e1y = piece.y1;
  const Interval ex = hull(e0x, e1x), ey = hull(e0y, e1y);

  // Lower bound: the larger of the box-to-box gap and the distance from P to the edge's line.
  const double gx = gap(f.px, ex), gy = gap(f.py, ey);
  const double box2 = (Interval(gx) * gx + Interval(gy) * gy).inf();
  const double line = std::max(0.0, side.inf());
  out.lo2 = std::max(box2, (Interval(line) * line).inf());
  // Upper bound: the farthest point of a segment from a box is at one of its ends.
  const double fx0 = spread(f.px, e0x), fy0 = spread(f.py, e0y);
  const double fx1 = spread(f.px, e1x), fy1 = spread(f.py, e1y);
  out.hi2 = std::max((Interval(fx0) * fx0 + Interval(fy0) * fy0).sup(),
                     (Interval(fx1) * fx1 + Interval(fy1) * fy1).sup());

  // Every ray of the fan certainly hits e: a on the right and b on the left of both cone edges
  // from every p ∈ P, and P on the free side (so the hit is ahead).
  out.certain_hit = false;
  auto crossed = [&f](const Interval& ax, const Interval& ay, const Interval& bx, const Interval& by) {
    const Interval axp = ax - f.px, ayp = ay - f.py, bxp = bx - f.px, byp = by - f.py;
    auto cross = [](Point2 u, const Interval& vx, const Interval& vy) { return vy * u.x - vx * u.y; };
    return cross(f.cw, axp, ayp).sup() < 0 && cross(f.ccw, axp, ayp).sup() < 0 && cross(f.cw, bxp, byp).inf() > 0 &&
           cross(f.ccw, bxp, byp).inf() > 0;
  };
  if (f.narrow && side.inf() >= 0) out.certain_hit = crossed(Interval(e.ax), Interval(e.ay), Interval(e.bx), Interval(e.by));
  if (out.certain_hit && e.gate > 0) {
    // A strip's face counts only for rays from beyond its gate (n̂·p − c > depth, n̂ enclosed,
    // so |n̂|² ≤ 1 + 1e-9) that cross the gate too: those span the strip from side to side.
    const Interval gx = e.nx * e.gate, gy = e.ny * e.gate;
    out.certain_hit = side.inf() > e.gate * (1 + 1e-9) &&
                      crossed(Interval(e.ax) + gx, Interval(e.ay) + gy, Interval(e.bx) + gx, Interval(e.by) + gy);
  }
  return true;
}

bool may_meet_annulus(const EdgeData& e, const Fan& f, double r_lo2, double r_hi2) {
  if (f.narrow && beside_cone(e, f)) return false;
  Piece piece;
  if (!clip_to_fan(e, f, nullptr, piece)) return false;
  const Interval ex = hull(piece.x0, piece.x1), ey = hull(piece.y0, piece.y1);
  // As bound_edge's bounds, with no back-face test: an annulus may meet an edge from either side.
  const Interval side = e.nx * f.px + e.ny * f.py - e.c;
  const double gx = gap(f.px, ex), gy = gap(f.py, ey);
  const double line = std::max({0.0, side.inf(), -side.sup()});
  const double lo2 = std::max((Interval(gx) * gx + Interval(gy) * gy).inf(), (Interval(line) * line).inf());
  if (lo2 > r_hi2) return false;
  const double fx0 = spread(f.px, piece.x0), fy0 = spread(f.py, piece.y0);
  const double fx1 = spread(f.px, piece.x1), fy1 = spread(f.py, piece.y1);
  return std::max((Interval(fx0) * fx0 + Interval(fy0) * fy0).sup(), (Interval(fx1) * fx1 + Interval(fy1) * fy1).sup()) >= r_lo2;
}

ChainMemo& ChainMemo::begin(std::size_t vertices, const Fan& f) {
  if (side_.size() < vertices) side_.resize(vertices), far2_.resize(vertices), stamp_.resize(vertices, 0);
  if (++epoch_ == 0) std::fill(stamp_.begin(), stamp_.end(), 0), epoch_ = 1;
  if (f.narrow) {
    // u·(v − p) = u·v − u·p and cross(u, v − p) = cross(u, v) − cross(u, p): the P parts once per fan.
    ahead_cw_ = (Interval(f.cw.x) * f.px + Interval(f.cw.y) * f.py).sup();
    ahead_ccw_ = (Interval(f.ccw.x) * f.px + Interval(f.ccw.y) * f.py).sup();
    cross_cw_ = Interval(f.cw.x) * f.py - Interval(f.cw.y) * f.px;
    cross_ccw_ = Interval(f.ccw.x) * f.py - Interval(f.ccw.y) * f.px;
  }
  return *this;
}

double chain_hit2(const std::vector<EdgeData>& edges, std::uint32_t e, const Fan& f, ChainMemo& memo, double below) {
  if (!f.narrow) return kInf;
  // Walls traced from scans are chains of edges a few centimetres long; beyond this many the
  // fan is too wide for a chain to pay.
  constexpr int kMaxWalk = 24;
  using Side = ChainMemo::Side;
  // Vertex v is edge v's first end point.
  auto side = [&](std::uint32_t v) {
    if (memo.stamp_[v] == memo.epoch_) return memo.side_[v];
    memo.stamp_[v] = memo.epoch_;
    const double x = edges[v].ax, y = edges[v].ay;
    Side s;
    if ((Interval(f.cw.x) * x + Interval(f.cw.y) * y).inf() <= memo.ahead_cw_ ||
        (Interval(f.ccw.x) * x + Interval(f.ccw.y) * y).inf() <= memo.ahead_ccw_) {
      s = Side::Behind;
    } else {
      // cross(u, v − p) > 0: v on the left of the cone edge u from p.
      const Interval lw = Interval(f.cw.x) * y - Interval(f.cw.y) * x, lc = Interval(f.ccw.x) * y - Interval(f.ccw.y) * x;
      s = lw.sup() < memo.cross_cw_.inf() && lc.sup() < memo.cross_ccw_.inf()   ? Side::Right
          : lw.inf() > memo.cross_cw_.sup() && lc.inf() > memo.cross_ccw_.sup() ? Side::Left
                                                                                : Side::Between;
      memo.far2_[v] = -1;  // computed when a chain needs it
    }
    return memo.side_[v] = s;
  };
  auto far2 = [&](std::uint32_t v) {
    if (memo.far2_[v] < 0) {
      const double sx = spread(f.px, Interval(edges[v].ax)), sy = spread(f.py, Interval(edges[v].ay));
      memo.far2_[v] = (Interval(sx) * sx + Interval(sy) * sy).sup();
    }
    return memo.far2_[v];
  };
  // A vertex as far as `below` already makes the chain's bound useless.
  std::uint32_t right = e;
  for (int s = 0;; ++s, right = edges[right].prev) {
    const Side at = side(right);
    if (s == kMaxWalk || at == Side::Behind || far2(right) >= below) return kInf;
    if (at == Side::Right) break;
  }
  std::uint32_t left = edges[e].next;
  for (int s = 0;; ++s, left = edges[left].next) {
    const Side at = side(left);
    if (s == kMaxWalk || at == Side::Behind || far2(left) >= below) return kInf;
    if (at == Side::Left) break;
  }
  double most = 0;
  for (std::uint32_t v = right;; v = edges[v].next) {
    most = std::max(most, far2(v));
    if (v == left) return most;
  }
}

Straddle straddled_wall(const EdgeData& e, const Fan& f, bool strict) {
  if (!f.narrow) return Straddle::None;
  const Interval nx = e.nx, ny = e.ny;
  bool free_corner = false;
  for (const double x : {f.px.inf(), f.px.sup()})
    for (const double y : {f.py.inf(), f.py.sup()}) free_corner = free_corner || (nx * x + ny * y - e.c).inf() > 0;
  if (!free_corner) return Straddle::None;
  // Along v = b − a, a point E of the line lies at (E − a)·v ∈ [0, |v|²] when it is on e.
  const Interval vx = Interval(e.bx) - e.ax, vy = Interval(e.by) - e.ay;
  const double len2 = (vx * vx + vy * vy).inf();
  const Interval along = (f.px - e.ax) * vx + (f.py - e.ay) * vy;
  auto on_edge = [&](const Interval& a) { return strict ? a.inf() > 0 && a.sup() < len2 : a.inf() >= 0 && a.sup() <= len2; };
  auto toward = [&](Point2 d) { return -(nx * d.x + ny * d.y); };
  const Interval tw = toward(f.cw), tc = toward(f.ccw);
  if (tw.sup() <= 0 && tc.sup() <= 0) return on_edge(along) ? Straddle::Away : Straddle::None;
  if (!(tw.inf() > 0 && tc.inf() > 0)) return Straddle::None;
  // A ray p + t·d from the free side meets the line at t = (n·p − c)/(−n·d), at (p − a)·v +
  // (n·p − c)·(v·d)/(−n·d) along v. Over the chord d = cw + λ(ccw − cw) the ratio is
  // linear-fractional with a positive denominator, so it lies between its values at the ends.
  const Interval ratio = hull((vx * f.cw.x + vy * f.cw.y) / tw, (vx * f.ccw.x + vy * f.ccw.y) / tc);
  const double depth = std::max(0.0, (nx * f.px + ny * f.py - e.c).sup());
  return on_edge(along + Interval(0, depth) * ratio) ? Straddle::Hit : Straddle::None;
}

namespace {

// What E8's clip to wall's closed free side does to e: nothing (a strip, whose bound holds whatever
// the wall, or an edge wholly on that side), removes it (wholly on the other), or cuts it.
enum class Clip { None, All, Part };
Clip clip_of(const EdgeData& e, const EdgeData& wall) {
  if (e.gate > 0) return Clip::None;
  const Interval la = left_of(wall, e.ax, e.ay), lb = left_of(wall, e.bx, e.by);
  if (la.inf() >= 0 && lb.inf() >= 0) return Clip::None;
  return la.sup() < 0 && lb.sup() < 0 ? Clip::All : Clip::Part;
}

// E8's bound of e clipped to the closed free side of `wall`; false when no piece of e is left.
bool bound_beyond_wall(const EdgeData& e, const EdgeData& wall, const Fan& fan, EdgeBound& b) {
  switch (clip_of(e, wall)) {
    case Clip::None:
      return bound_edge(e, fan, b);
    case Clip::All:
      return false;
    case Clip::Part:
      break;
  }
  return bound_edge(e, fan, b, &wall);
}

// E8: when exactly one edge may meet P and it decides the rays from P ∩ W, tightens the bounds:
// a certain hit on it, or every other edge clipped to its free side (then `*away` is that wall).
// An edge left without a piece keeps its place in the list with empty bounds, so that only
// pruning drops edges (Theorem A). `index` holds the edge numbers of `bounds`. Returns whether it
// changed them.
bool apply_straddled_wall(const std::vector<EdgeData>& edges, const std::uint32_t* index, std::vector<EdgeBound>& bounds,
                          const Fan& fan, const EdgeData** away = nullptr) {
  int only = -1;
  for (std::size_t k = 0; k < bounds.size(); ++k) {
    if (!bounds[k].may_meet_positions) continue;
    if (only >= 0) return false;
    only = static_cast<int>(k);
  }
  if (only < 0) return false;
  const EdgeData& wall = edges[index[only]];
  switch (straddled_wall(wall, fan)) {
    case Straddle::None:
      return false;
    case Straddle::Hit:
      if (bounds[only].certain_hit) return false;
      bounds[only].certain_hit = true;
      return true;
    case Straddle::Away:
      break;
  }
  for (std::size_t k = 0; k < bounds.size(); ++k) {
    if (static_cast<int>(k) == only) continue;
    const EdgeData& e = edges[index[k]];
    const Clip clip = clip_of(e, wall);
    if (clip == Clip::All || (clip == Clip::Part && !bound_edge(e, fan, bounds[k], &wall))) bounds[k] = EdgeBound{kInf, 0, false, false};
  }
  if (away) *away = &wall;
  return true;
}

// Pass 1 over one edge set: the reachable edges, their bounds, the largest upper bound and the
// nearest certain hit.
struct Scan {
  double max_hi2 = 0, cert_hi2 = kInf;
  const EdgeData* away = nullptr;  // E8's wall, when every other edge was clipped to its free side
};
// What the caller of scan() does with E9's chains: it needs only those below `limit2`, and none
// when the box is excluded without them (every upper bound below `excluded_below2`, or every
// lower bound above `excluded_above2`).
struct ChainUse {
  double limit2 = kInf, excluded_below2 = 0, excluded_above2 = kInf;
  bool all_edges = true;  // false: edges outside the list may be in reach, so its largest upper bound bounds nothing
};
// With `tighten`, E8 and E9 too (off, the enclosure is the plain monotone one of Theorem A).
Scan scan(const std::vector<EdgeData>& edges, const std::uint32_t* in, std::size_t n_in, std::vector<std::uint32_t>& out,
          std::vector<EdgeBound>& bounds, const Fan& fan, bool tighten, const ChainUse& use = {}) {
  Scan sc;
  bounds.clear();
  out.clear();
  double chain2 = kInf, min_lo2 = kInf;
  for (std::size_t k = 0; k < n_in; ++k) {
    EdgeBound b;
    if (!bound_edge(edges[in[k]], fan, b)) continue;
    out.push_back(in[k]);
    bounds.push_back(b);
    sc.max_hi2 = std::max(sc.max_hi2, b.hi2);
    min_lo2 = std::min(min_lo2, b.lo2);
    if (b.certain_hit) sc.cert_hi2 = std::min(sc.cert_hi2, b.hi2);
  }
  const double max_hi2 = use.all_edges ? sc.max_hi2 : kInf;
  if (tighten && fan.narrow && max_hi2 >= use.excluded_below2 && min_lo2 <= use.excluded_above2) {
    thread_local ChainMemo memo;
    memo.begin(edges.size(), fan);
    // A chain no lower than every edge's upper bound tightens nothing. The nearest edge's chain
    // first: it usually bounds the others' chains away.
    auto below = [&] { return std::min({sc.cert_hi2, chain2, use.limit2, max_hi2}); };
    auto worth = [&](std::size_t k) { return !bounds[k].certain_hit && edges[out[k]].gate == 0 && bounds[k].lo2 < below(); };
    std::size_t nearest = bounds.size();
    for (std::size_t k = 0; k < bounds.size(); ++k)
      if (worth(k) && (nearest == bounds.size() || bounds[k].lo2 < bounds[nearest].lo2)) nearest = k;
    if (nearest < bounds.size()) chain2 = chain_hit2(edges, out[nearest], fan, memo, below());
    for (std::size_t k = 0; k < bounds.size(); ++k)
      if (k != nearest && worth(k)) chain2 = std::min(chain2, chain_hit2(edges, out[k], fan, memo, below()));
  }
  if (const EdgeData* away = nullptr; tighten && apply_straddled_wall(edges, out.data(), bounds, fan, &away)) {
    sc = Scan{};
    sc.away = away;
    for (const EdgeBound& b : bounds) {
      sc.max_hi2 = std::max(sc.max_hi2, b.hi2);
      if (b.certain_hit) sc.cert_hi2 = std::min(sc.cert_hi2, b.hi2);
    }
  }
  sc.cert_hi2 = std::min(sc.cert_hi2, chain2);
  return sc;
}

// Pass 2: keeps the edges whose nearest point may lie within `limit` (squared); returns the least
// lower bound of the kept edges and updates the largest upper bound.
double keep_within(std::vector<std::uint32_t>& out, std::vector<EdgeBound>& bounds, double limit, bool prune,
                   double& max_hi2) {
  double lo2 = kInf;
  if (!prune) {
    for (const EdgeBound& b : bounds) lo2 = std::min(lo2, b.lo2);
    return lo2;
  }
  std::size_t kept = 0;
  max_hi2 = 0;
  for (std::size_t k = 0; k < out.size(); ++k) {
    if (bounds[k].lo2 > limit) continue;
    out[kept] = out[k];
    bounds[kept++] = bounds[k];
    max_hi2 = std::max(max_hi2, bounds[k].hi2);
    lo2 = std::min(lo2, bounds[k].lo2);
  }
  out.resize(kept);
  bounds.resize(kept);
  return lo2;
}

BoxClass decide(double lo2, double hu2, const Reading& r, double r_hi2, double* h_lo, double* h_hi) {
  if (h_lo) *h_lo = CGAL::sqrt(Interval(lo2)).inf();
  if (h_hi) *h_hi = CGAL::sqrt(Interval(hu2)).sup();
  if (lo2 > r_hi2) return BoxClass::Excluded;
  if (hu2 < squared_lo(r)) return BoxClass::Excluded;
  return BoxClass::Undecided;
}

// Chains (E9) only exclude a box when below the reading's lower end; without a reading (0 to ∞)
// every chain bounds h.
double chain_limit2(const Reading& r) { return r.lo > 0 ? (Interval(r.lo) * r.lo).sup() : r.hi == kInf ? kInf : 0.0; }

// classify() excludes the box, whatever the chains, when decide() would without them.
ChainUse chain_use(const Reading& r, double r_hi2) {
  return {chain_limit2(r), squared_lo(r), r_hi2};
}

// Whether some edge of W⁻ other than the one the band branch may set aside as no exit (it may
// meet P: one of at most one such) has a lower bound within `limit2`: then that branch's far
// exit is within it too. Stops at the first such edge.
bool near_exit_within(const EdgeList& inner, const Fan& fan, double limit2) {
  int cuts = 0;
  bool near_cut = false;
  for (std::size_t k = 0; k < inner.n_in; ++k) {
    EdgeBound b;
    if (!bound_edge((*inner.edges)[inner.in[k]], fan, b)) continue;
    const bool near = b.lo2 <= limit2;
    if (!b.may_meet_positions) {
      if (near) return true;
      continue;
    }
    near_cut = near_cut || near;
    if (++cuts >= 2 && near_cut) return true;  // two edges meet P: none is set aside
  }
  return false;
}

}  // namespace

UnitCone::UnitCone(const Fan& f) {
  const Interval nw = CGAL::sqrt(Interval(f.cw.x) * f.cw.x + Interval(f.cw.y) * f.cw.y);
  const Interval nc = CGAL::sqrt(Interval(f.ccw.x) * f.ccw.x + Interval(f.ccw.y) * f.ccw.y);
  cw_x = f.cw.x / nw, cw_y = f.cw.y / nw, ccw_x = f.ccw.x / nc, ccw_y = f.ccw.y / nc;
}

void edge_slab(const EdgeData& e, const Fan& f, const UnitCone& unit, const Reading& r, bool at_least, bool at_most,
               std::vector<Slab>& out) {
  at_least = at_least && r.lo > 0;
  at_most = at_most && r.hi < kInf;
  if (!f.narrow || (!at_least && !at_most)) return;
  // D at the cone's edges, for unit directions. On the cone (less than π/2 wide) D is a cosine:
  // its largest value is at an end unless the cone may hold −n, where it is |n|; where D is
  // positive at both ends, its least value is at an end.
  const Interval dw = -(e.nx * unit.cw_x + e.ny * unit.cw_y), dc = -(e.nx * unit.ccw_x + e.ny * unit.ccw_y);
  Slab s{e.nx, e.ny, -kInf, kInf};
  if (at_least) {
    // A ray that meets e's line from its free side has D > 0: 0 bounds D below in any case.
    const double d_lo = dw.inf() > 0 && dc.inf() > 0 ? std::min(dw.inf(), dc.inf()) : 0.0;
    s.lo = (e.c + Interval(r.lo) * d_lo).inf();
  }
  if (at_most) {
    const bool may_hold_normal = (Interval(f.cw.y) * e.nx - Interval(f.cw.x) * e.ny).sup() >= 0 &&
                                 (Interval(f.ccw.x) * e.ny - Interval(f.ccw.y) * e.nx).sup() >= 0;
    const double d_hi = may_hold_normal ? CGAL::sqrt(e.nx * e.nx + e.ny * e.ny).sup() : std::max(dw.sup(), dc.sup());
    s.hi = (e.c + Interval(r.hi) * d_hi).sup();
  }
  out.push_back(s);
}

bool contract_by_slabs(Interval& x, Interval& y, const std::vector<Slab>& slabs) {
  // Contraction: each slab bounds x given y and y given x; a clause keeps the hull of what its
  // slabs keep, and the box goes when a clause keeps nothing.
  constexpr double kBig = 1e300;
  auto narrow_by = [](Interval& v, const Interval& coef, const Interval& rest) {
    if (coef.inf() <= 0 && coef.sup() >= 0) return true;  // no bound on v from this slab
    const Interval w = rest / coef;
    const double lo = std::max(v.inf(), w.inf()), hi = std::min(v.sup(), w.sup());
    if (lo > hi) return false;
    v = Interval(lo, hi);
    return true;
  };
  for (int round = 0; round < 3; ++round)
    for (std::size_t first = 0; first < slabs.size();) {
      std::size_t last = first;
      while (slabs[last].or_next && last + 1 < slabs.size()) ++last;
      bool any = false;
      double x0 = kInf, x1 = -kInf, y0 = kInf, y1 = -kInf;
      for (std::size_t k = first; k <= last; ++k) {
        const Slab& s = slabs[k];
        const Interval range(std::max(s.lo, -kBig), std::min(s.hi, kBig));
        Interval xa = x, ya = y;
        if (!narrow_by(xa, s.nx, range - s.ny * ya) || !narrow_by(ya, s.ny, range - s.nx * xa)) continue;
        any = true;
        x0 = std::min(x0, xa.inf()), x1 = std::max(x1, xa.sup()), y0 = std::min(y0, ya.inf()), y1 = std::max(y1, ya.sup());
      }
      if (!any) return false;
      x = Interval(x0, x1);
      y = Interval(y0, y1);
      first = last + 1;
    }
  return true;
}

namespace {

// A clause of E12 (one slab per edge, `at_least` and `at_most` for each): the first hit, or the
// exit from W⁻, of a consistent pose lies on one of the edges.
void clause_of(const std::vector<EdgeData>& edges, const std::vector<std::uint32_t>& kept, const Fan& fan,
               const UnitCone& unit, const Reading& r, bool at_least, std::vector<Slab>& out) {
  if (kept.empty() || kept.size() > kSlabAlternatives) return;
  const std::size_t before = out.size();
  for (const std::uint32_t e : kept) {
    const std::size_t n = out.size();
    edge_slab(edges[e], fan, unit, r, at_least, true, out);
    if (out.size() == n) {  // an edge without a bound: the clause bounds nothing
      out.resize(before);
      return;
    }
    out.back().or_next = true;
  }
  out.back().or_next = false;
}

// The nearest of the scanned edges' certain hits (E12 (a) takes its slab): its place in
// `bounds`, or bounds.size() when no edge is one.
std::size_t nearest_certain_hit(const std::vector<EdgeBound>& bounds) {
  std::size_t nearest = bounds.size();
  for (std::size_t k = 0; k < bounds.size(); ++k)
    if (bounds[k].certain_hit && (nearest == bounds.size() || bounds[k].hi2 < bounds[nearest].hi2)) nearest = k;
  return nearest;
}

}  // namespace

BoxClass classify(const std::vector<EdgeData>& edges, const std::uint32_t* in, std::size_t n_in,
                  std::vector<std::uint32_t>& out, const Fan& fan, const Reading& r, bool prune,
                  double* h_lo, double* h_hi, std::vector<Slab>* slabs) {
  thread_local std::vector<EdgeBound> bounds;
  const double r_hi2 = squared_hi(r);
  const Scan sc = scan(edges, in, n_in, out, bounds, fan, prune, chain_use(r, r_hi2));
  // Pruning: an edge whose nearest point is beyond hU, or beyond the reading, cannot be the one
  // hit by a consistent pose.
  double max_hi2 = sc.max_hi2;
  const double lo2 = keep_within(out, bounds, std::min(std::min(sc.max_hi2, sc.cert_hi2), r_hi2), prune, max_hi2);
  if (out.empty()) {
    if (h_lo) *h_lo = kInf;
    if (h_hi) *h_hi = -kInf;
    return BoxClass::Excluded;
  }
  const BoxClass cls = decide(lo2, std::min(max_hi2, sc.cert_hi2), r, r_hi2, h_lo, h_hi);
  if (slabs && cls == BoxClass::Undecided && prune && fan.narrow) {
    // Every edge a consistent pose may hit first is kept: h = t_e for one of them.
    const UnitCone unit(fan);
    if (const std::size_t k = nearest_certain_hit(bounds); k < bounds.size())
      edge_slab(edges[out[k]], fan, unit, r, true, false, *slabs);
    clause_of(edges, out, fan, unit, r, true, *slabs);
  }
  return cls;
}

std::vector<EdgeData> reversed_edges(const std::vector<EdgeData>& edges) {
  std::vector<EdgeData> out;
  out.reserve(edges.size());
  for (const EdgeData& e : edges) out.push_back({e.bx, e.by, e.ax, e.ay, -e.nx, -e.ny, -e.c, e.next, e.prev});
  return out;
}

BoxClass classify_interval(const EdgeList& outer, const EdgeList& inner, bool may_meet_band, const Fan& fan,
                           const Reading& r, bool prune, double* h_lo, double* h_hi, const std::vector<EdgeData>* entry,
                           bool lists, std::vector<Slab>* slabs) {
  thread_local std::vector<EdgeBound> bo, bi;
  // W⁺'s far edges lie beyond the reading's far end, so their bounds change no class (C5 step
  // 1b): the scan asks them only whether one may be hit, and then the largest upper bound is
  // unknown.
  const Scan so = scan(*outer.edges, outer.in, outer.n_in, *outer.out, bo, fan, prune,
                       {.limit2 = chain_limit2(r), .all_edges = outer.n_far == 0});
  std::size_t far_from = outer.n_far;  // the first far edge in reach and not beyond a certain hit
  for (std::size_t k = 0; k < outer.n_far; ++k) {
    const EdgeData& e = (*outer.edges)[outer.far[k]];
    if (EdgeBound b; (so.away ? bound_beyond_wall(e, *so.away, fan, b) : bound_edge(e, fan, b)) && b.lo2 <= so.cert_hi2) {
      far_from = k;
      break;
    }
  }
  const bool far_in_reach = far_from < outer.n_far;
  const double r_hi2 = squared_hi(r);
  // Upper bounds come from W⁺ (the true hit is no farther than the exit from W⁺); a reading bound
  // may not prune them, since a consistent pose can see beyond the reading on W⁺.
  double max_hi2 = far_in_reach ? kInf : so.max_hi2;
  keep_within(*outer.out, bo, std::min(max_hi2, so.cert_hi2), prune, max_hi2);
  if (far_in_reach) max_hi2 = kInf;
  if (outer.out->empty() && !far_in_reach) {
    inner.out->clear();
    if (h_lo) *h_lo = kInf;
    if (h_hi) *h_hi = -kInf;
    return BoxClass::Excluded;  // no sensor position of the fan lies in W⁺
  }
  const double hu2 = std::min(max_hi2, so.cert_hi2);
  // W⁺'s nearest certain hit bounds h above for every position of the fan (E12); collected now,
  // before the children's list reorders W⁺'s edges. Kept only if the box stays undecided.
  const std::size_t slabs_before = slabs ? slabs->size() : 0;
  const bool want_slabs = slabs && prune && fan.narrow;
  std::optional<UnitCone> unit;  // made when first needed, for W⁺'s slab and W⁻'s clause alike
  auto unit_cone = [&]() -> const UnitCone& {
    if (!unit) unit.emplace(fan);
    return *unit;
  };
  if (want_slabs)
    if (const std::size_t k = nearest_certain_hit(bo); k < bo.size())
      edge_slab((*outer.edges)[(*outer.out)[k]], fan, unit_cone(), r, true, false, *slabs);
  auto excluded = [&] {
    if (slabs) slabs->resize(slabs_before);
    return BoxClass::Excluded;
  };
  if (lists && prune) {
    // The children's list: the edges within the reading's far end, then the mark and the rest.
    thread_local std::vector<std::uint32_t> far;
    far.clear();
    std::size_t kept = 0;
    for (std::size_t k = 0; k < bo.size(); ++k) {
      if (bo[k].lo2 <= r_hi2) (*outer.out)[kept++] = (*outer.out)[k];
      else far.push_back((*outer.out)[k]);
    }
    outer.out->resize(kept);
    if (!far.empty() || far_in_reach) {
      outer.out->push_back(kFarEdges);
      outer.out->insert(outer.out->end(), far.begin(), far.end());
      outer.out->insert(outer.out->end(), outer.far + far_from, outer.far + outer.n_far);
    }
  }
  if (may_meet_band && prune && entry) {
    // A position may lie outside W⁻, next to a wall face: h ∈ [0, T] ∪ [far, h_U], where T bounds
    // where every ray certainly enters W⁻ (a certain hit of a reversed W⁻ edge) and far the exit
    // from W⁻ after it (plain bounds: E8 assumes positions in W⁻). C5 step 2b.
    if (h_lo) *h_lo = 0;
    if (h_hi) *h_hi = CGAL::sqrt(Interval(hu2)).sup();
    const double r_lo2 = squared_lo(r);
    if (hu2 < r_lo2) return excluded();
    if (!lists && near_exit_within(inner, fan, std::min(hu2, r_hi2))) return BoxClass::Undecided;
    scan(*inner.edges, inner.in, inner.n_in, *inner.out, bi, fan, false, {.limit2 = 0});
    // One W⁻ edge e cuts P, and every ray from its outer side crosses e's interior into W⁻: then
    // T is the farthest point of e in the fan, and no ray leaves W⁻ through e (it crosses e's
    // line at most once, inward), so e is no exit. C5 step 2c.
    double entry2 = kInf;
    std::int64_t cut = -1;
    for (std::size_t k = 0; k < bi.size(); ++k)
      if (bi[k].may_meet_positions) cut = cut == -1 ? static_cast<std::int64_t>(k) : -2;
    std::uint32_t not_exit = UINT32_MAX;
    if (cut >= 0) {
      const EdgeData& e = (*entry)[(*inner.out)[static_cast<std::size_t>(cut)]];
      EdgeBound b;
      if (straddled_wall(e, fan, true) == Straddle::Hit && bound_edge(e, fan, b)) {
        entry2 = b.hi2;
        not_exit = (*inner.out)[static_cast<std::size_t>(cut)];
      }
    }
    double unused = 0;
    keep_within(*inner.out, bi, std::min(hu2, r_hi2), true, unused);
    double far2 = kInf;
    for (std::size_t k = 0; k < bi.size(); ++k)
      if ((*inner.out)[k] != not_exit) far2 = std::min(far2, bi[k].lo2);
    if (far2 <= r_hi2) return BoxClass::Undecided;  // T cannot matter: the reading may be beyond it
    // Only now the certain entries: the first within the reading's near end decides.
    for (std::size_t k = 0; k < inner.n_in && !(entry2 < r_lo2); ++k) {
      EdgeBound b;
      if (bound_edge((*entry)[inner.in[k]], fan, b) && b.certain_hit) entry2 = std::min(entry2, b.hi2);
    }
    return entry2 < r_lo2 ? excluded() : BoxClass::Undecided;
  }
  // Lower bounds come from W⁻ (the exit from W⁻ comes no later than the true hit), and only for
  // positions in W⁻: a fan that may reach W⁺ \ W⁻ may start next to an unmapped wall.
  const Scan si = scan(*inner.edges, inner.in, inner.n_in, *inner.out, bi, fan, prune, {.limit2 = 0});  // W⁻'s upper bounds go unused
  double inner_hi2 = si.max_hi2;
  double lo2 = keep_within(*inner.out, bi, std::min(hu2, r_hi2), prune, inner_hi2);
  if (may_meet_band) {
    lo2 = 0;
  } else if (inner.out->empty() || lo2 > hu2) {
    // Every position of the fan in W lies in W⁻, where the first W⁻ hit of a consistent pose is on
    // a kept edge and no farther than its W⁺ exit: there is none.
    if (h_lo) *h_lo = kInf;
    if (h_hi) *h_hi = -kInf;
    return excluded();
  }
  const BoxClass cls = decide(lo2, hu2, r, r_hi2, h_lo, h_hi);
  if (cls == BoxClass::Excluded) return excluded();
  // Every position of the fan in W lies in W⁻, where a consistent pose leaves W⁻ through a kept
  // edge no farther than h: t_e ≤ h for one of them.
  if (want_slabs && !may_meet_band) clause_of(*inner.edges, *inner.out, fan, unit_cone(), r, false, *slabs);
  return cls;
}

void edges_by_distance(const std::vector<EdgeData>& edges, const Interval& px, const Interval& py, EdgeOrder& out) {
  out.order.resize(edges.size());
  out.lb2.resize(edges.size());
  out.faces.resize(edges.size());
  out.arc_from.resize(edges.size());
  out.arc_width.resize(edges.size());
  const double cx = 0.5 * (px.inf() + px.sup()), cy = 0.5 * (py.inf() + py.sup());
  const double r = 0.5 * std::hypot(px.sup() - px.inf(), py.sup() - py.inf());  // every point of the box is this near c
  for (std::uint32_t e = 0; e < edges.size(); ++e) {
    const EdgeData& d = edges[e];
    const double gx = gap(px, Interval(std::min(d.ax, d.bx), std::max(d.ax, d.bx)));
    const double gy = gap(py, Interval(std::min(d.ay, d.by), std::max(d.ay, d.by)));
    // Shrunk: the clipped pieces bound_edge measures may poke out of the edge's box by roundings.
    out.lb2[e] = (Interval(gx) * gx + Interval(gy) * gy).inf() * (1 - 1e-9);
    out.order[e] = e;
    // bound_edge's back-face test over the box: over a smaller box the side is no larger.
    out.faces[e] = (d.nx * px + d.ny * py - d.c).sup() >= 0;
    std::tie(out.arc_from[e], out.arc_width[e]) = direction_arc(cx, cy, r, d);
  }
  // Only the nearest few are sorted: a scan mostly meets its certain hit among them.
  constexpr std::size_t kSorted = 48;
  out.sorted = std::min(kSorted, edges.size());
  auto nearer = [&](std::uint32_t a, std::uint32_t b) { return out.lb2[a] < out.lb2[b]; };
  std::partial_sort(out.order.begin(), out.order.begin() + static_cast<std::ptrdiff_t>(out.sorted), out.order.end(), nearer);
}

void acceptance(const std::vector<EdgeData>& edges, const Fan& fan, std::vector<std::pair<double, double>>& out,
                const EdgeOrder* by_distance) {
  thread_local std::vector<EdgeBound> bounds;
  thread_local std::vector<std::uint32_t> index;
  bounds.clear();
  index.clear();
  double cert_hi2 = kInf, chain2 = kInf;
  thread_local ChainMemo memo;
  memo.begin(edges.size(), fan);
  // A narrow fan's headings as an arc, to skip the edges that lie in no direction of it.
  double cone_from = 0, cone_width = kTurn;
  if (by_distance && fan.narrow) {
    cone_from = diamond(fan.cw.x, fan.cw.y);
    cone_width = diamond(fan.ccw.x, fan.ccw.y) - cone_from;
    if (cone_width < 0) cone_width += kTurn;
  }
  for (std::size_t t = 0; t < edges.size(); ++t) {
    const std::uint32_t e = by_distance ? by_distance->order[t] : static_cast<std::uint32_t>(t);
    if (by_distance) {
      if (by_distance->lb2[e] > cert_hi2) {
        // Beyond the nearest certain hit: never hit first, and in the sorted part nor is any after it.
        if (t < by_distance->sorted) break;
        continue;
      }
      if (!by_distance->faces[e] || !arcs_meet(cone_from, cone_width, by_distance->arc_from[e], by_distance->arc_width[e]))
        continue;
    }
    EdgeBound b;
    if (!bound_edge(edges[e], fan, b)) continue;
    bounds.push_back(b);
    index.push_back(e);
    if (b.certain_hit) cert_hi2 = std::min(cert_hi2, b.hi2);
    else if (b.lo2 < cert_hi2) chain2 = std::min(chain2, chain_hit2(edges, e, fan, memo, cert_hi2)), cert_hi2 = std::min(cert_hi2, chain2);
  }
  if (apply_straddled_wall(edges, index.data(), bounds, fan)) {
    cert_hi2 = chain2;
    for (const EdgeBound& b : bounds)
      if (b.certain_hit) cert_hi2 = std::min(cert_hi2, b.hi2);
  }
  out.clear();
  for (const EdgeBound& b : bounds)
    if (b.lo2 <= cert_hi2 && b.lo2 <= b.hi2)
      out.push_back({CGAL::sqrt(Interval(b.lo2)).inf(), CGAL::sqrt(Interval(std::min(b.hi2, cert_hi2))).sup()});
  merge_intervals(out);
}

void merge_intervals(std::vector<std::pair<double, double>>& v) {
  std::sort(v.begin(), v.end());
  std::size_t kept = 0;
  for (std::size_t k = 0; k < v.size(); ++k) {
    if (kept > 0 && v[k].first <= v[kept - 1].second) v[kept - 1].second = std::max(v[kept - 1].second, v[k].second);
    else v[kept++] = v[k];
  }
  v.resize(kept);
}

HBounds enclose(const std::vector<EdgeData>& edges, const Fan& fan) {
  std::vector<std::uint32_t> all(edges.size()), out;
  for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
  double lo, hi;
  classify(edges, all.data(), all.size(), out, fan, {0, kInf}, true, &lo, &hi);
  return {lo, hi};
}

}  // namespace fdml::detail
