#include "fdml/interval/trig_table.hpp"

#include <mpfi.h>

#include <algorithm>
#include <bit>
#include <cmath>

#include "fdml/error.hpp"
#include "interval/interval.hpp"

namespace fdml {

RangeHull::RangeHull(std::vector<double> lo, std::vector<double> hi) {
  const std::size_t n = lo.size();
  lo_.push_back(std::move(lo));
  hi_.push_back(std::move(hi));
  for (std::size_t len = 2; len <= n; len *= 2) {
    const auto& pl = lo_.back();
    const auto& ph = hi_.back();
    std::vector<double> l(n - len + 1), h(n - len + 1);
    for (std::size_t i = 0; i + len <= n; ++i) {
      l[i] = std::min(pl[i], pl[i + len / 2]);
      h[i] = std::max(ph[i], ph[i + len / 2]);
    }
    lo_.push_back(std::move(l));
    hi_.push_back(std::move(h));
  }
}

std::pair<double, double> RangeHull::query(int a, int b) const {
  const unsigned len = static_cast<unsigned>(b - a + 1);
  const int level = std::bit_width(len) - 1;
  const int b2 = b - (1 << level) + 1;
  return {std::min(lo_[level][a], lo_[level][b2]), std::max(hi_[level][a], hi_[level][b2])};
}

namespace {

constexpr mpfr_prec_t kPrec = 96;
constexpr int kAnchorEvery = 32;  // re-anchor the rotation recurrence on MPFI this often
constexpr double kConeWiden = 1e-10;

class Mpfi {
 public:
  Mpfi() { mpfi_init2(v_, kPrec); }
  ~Mpfi() { mpfi_clear(v_); }
  Mpfi(const Mpfi&) = delete;
  Mpfi& operator=(const Mpfi&) = delete;
  mpfi_ptr get() { return v_; }
  mpfi_srcptr get() const { return v_; }

  Interval to_interval() const {
    mpfr_t l, r;
    mpfr_init2(l, kPrec);
    mpfr_init2(r, kPrec);
    mpfi_get_left(l, v_);
    mpfi_get_right(r, v_);
    const Interval out(mpfr_get_d(l, MPFR_RNDD), mpfr_get_d(r, MPFR_RNDU));
    mpfr_clear(l);
    mpfr_clear(r);
    return out;
  }

 private:
  mpfi_t v_;
};

struct CosSin {
  Interval c, s;
};

// Enclosures of cos and sin of a0 + k·step for k = 0..count−1. a0 = −π + shift (+ extra·step).
// Between MPFI anchors, an interval rotation recurrence; its width grows by a few ulps per step.
std::vector<CosSin> angle_sequence(int count, int n, double shift, double shift2, int first_k,
                                   const Mpfi* phase) {
  Mpfi step, a0, ang, tmp, ch, sh;
  mpfi_const_pi(step.get());
  mpfi_mul_si(step.get(), step.get(), 2);
  mpfi_div_si(step.get(), step.get(), n);
  mpfi_const_pi(a0.get());
  mpfi_neg(a0.get(), a0.get());
  mpfi_add_d(a0.get(), a0.get(), shift);
  mpfi_add_d(a0.get(), a0.get(), shift2);
  if (phase) mpfi_add(a0.get(), a0.get(), phase->get());
  mpfi_cos(ch.get(), step.get());
  mpfi_sin(sh.get(), step.get());
  const Interval ich = ch.to_interval(), ish = sh.to_interval();
  std::vector<CosSin> out(count);
  for (int k = 0; k < count; ++k) {
    if (k % kAnchorEvery == 0) {
      mpfi_mul_si(ang.get(), step.get(), first_k + k);
      mpfi_add(ang.get(), ang.get(), a0.get());
      mpfi_cos(tmp.get(), ang.get());
      out[k].c = tmp.to_interval();
      mpfi_sin(tmp.get(), ang.get());
      out[k].s = tmp.to_interval();
    } else {
      const CosSin& p = out[k - 1];
      out[k].c = p.c * ich - p.s * ish;
      out[k].s = p.s * ich + p.c * ish;
    }
    // |cos|, |sin| ≤ 1 always: intersect to keep the recurrence from drifting outward.
    out[k].c = Interval(std::max(out[k].c.inf(), -1.0), std::min(out[k].c.sup(), 1.0));
    out[k].s = Interval(std::max(out[k].s.inf(), -1.0), std::min(out[k].s.sup(), 1.0));
  }
  return out;
}

// A double vector strictly rotated from the direction enclosed by `u` by about ±kConeWiden,
// with the side checked rigorously: sign = −1 gives clockwise, +1 counter-clockwise.
Point2 widened_direction(const CosSin& u, int sign) {
  const double c = 0.5 * (u.c.inf() + u.c.sup()), s = 0.5 * (u.s.inf() + u.s.sup());
  const double e = sign * kConeWiden;
  const Point2 v{c - e * s, s + e * c};
  const Interval cross = u.c * Interval(v.y) - u.s * Interval(v.x);
  const Interval dot = u.c * Interval(v.x) + u.s * Interval(v.y);
  // Strictly on the required side, and by less than 3·kConeWiden (nested cones, proofs 05 A1).
  const Interval norm = CGAL::sqrt(Interval(v.x) * v.x + Interval(v.y) * v.y);
  const Interval limit = norm * (3 * kConeWiden);
  const bool ok = sign < 0 ? (cross.sup() < 0 && cross.inf() > -limit.inf()) : (cross.inf() > 0 && cross.sup() < limit.inf());
  if (!ok || !(dot.inf() > 0)) throw InternalError("heading table: cone direction check failed");
  return v;
}

// Range of cos and sin over the cell between boundary angles with enclosures lo and hi.
// Cells are at most π/2 wide, so an extremum inside a cell shows as a sign change of the other
// function, and the extreme value has the sign of the ends.
void cell_range(const CosSin& lo, const CosSin& hi, Interval& c, Interval& s) {
  c = Interval(std::min(lo.c.inf(), hi.c.inf()), std::max(lo.c.sup(), hi.c.sup()));
  s = Interval(std::min(lo.s.inf(), hi.s.inf()), std::max(lo.s.sup(), hi.s.sup()));
  auto may_change_sign = [](const Interval& a, const Interval& b) {
    return !(a.inf() > 0 && b.inf() > 0) && !(a.sup() < 0 && b.sup() < 0);
  };
  const Interval c0 = c, s0 = s;
  if (may_change_sign(lo.s, hi.s)) {  // cos extremum (±1) possible
    if (c0.sup() > 0) c = Interval(c.inf(), 1.0);
    if (c0.inf() < 0) c = Interval(-1.0, c.sup());
  }
  if (may_change_sign(lo.c, hi.c)) {
    if (s0.sup() > 0) s = Interval(s.inf(), 1.0);
    if (s0.inf() < 0) s = Interval(-1.0, s.sup());
  }
}

}  // namespace

HeadingTable make_heading_table(int n, double dx, double dy, double dtheta, double dtheta_tol) {
  FDML_ASSERT(n >= 4 && dtheta_tol >= 0);
  RoundingGuard guard;
  HeadingTable t;
  t.n = n;
  t.cell_angle = 2 * M_PI / n * (1 + 1e-12) + 2 * dtheta_tol + 4 * kConeWiden;
  const std::vector<CosSin> lower = angle_sequence(n, n, dtheta, -dtheta_tol, 0, nullptr);
  const std::vector<CosSin> upper = angle_sequence(n, n, dtheta, dtheta_tol, 1, nullptr);
  t.cw.resize(n);
  t.ccw.resize(n);
  for (int k = 0; k < n; ++k) {
    t.cw[k] = widened_direction(lower[k], -1);
    t.ccw[k] = widened_direction(upper[k], +1);
  }
  if (dx != 0 || dy != 0) {
    t.has_offset = true;
    Mpfi phase, mx, my;
    mpfi_set_d(mx.get(), dx);
    mpfi_set_d(my.get(), dy);
    mpfi_atan2(phase.get(), my.get(), mx.get());
    const Interval r = CGAL::sqrt(Interval(dx) * Interval(dx) + Interval(dy) * Interval(dy));
    const std::vector<CosSin> b = angle_sequence(n + 1, n, 0.0, 0.0, 0, &phase);
    std::vector<double> xl(n), xh(n), yl(n), yh(n);
    for (int k = 0; k < n; ++k) {
      Interval c, s;
      cell_range(b[k], b[k + 1], c, s);
      const Interval ox = r * c, oy = r * s;
      xl[k] = ox.inf();
      xh[k] = ox.sup();
      yl[k] = oy.inf();
      yh[k] = oy.sup();
    }
    t.offset_x = RangeHull(std::move(xl), std::move(xh));
    t.offset_y = RangeHull(std::move(yl), std::move(yh));
  }
  return t;
}

HeadingTable combine_heading_tables(const HeadingTable& directions, const HeadingTable& offsets) {
  FDML_ASSERT(directions.n == offsets.n);
  HeadingTable t = directions;
  t.has_offset = offsets.has_offset;
  t.offset_x = offsets.offset_x;
  t.offset_y = offsets.offset_y;
  return t;
}

}  // namespace fdml
