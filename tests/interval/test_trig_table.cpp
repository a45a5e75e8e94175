// Rigour of the interval layer, checked against exact rationals (GMP) and 256-bit MPFR.
#include <gmpxx.h>
#include <gtest/gtest.h>
#include <mpfr.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <chrono>
#include <numbers>

#include "test_support.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/scene_generator.hpp"
#include "interval/interval.hpp"
#include "fdml/interval/trig_table.hpp"

namespace fdml {
namespace {

class Mp {
 public:
  Mp() { mpfr_init2(v, 256); }
  explicit Mp(double d) : Mp() { mpfr_set_d(v, d, MPFR_RNDN); }
  ~Mp() { mpfr_clear(v); }
  Mp(const Mp&) = delete;
  mpfr_t v;
};

bool contains(const Interval& i, const mpq_class& x) { return mpq_class(i.inf()) <= x && x <= mpq_class(i.sup()); }

TEST(Rounding, SelfTestPassesOnEveryWorkerThread) {
  EXPECT_NO_THROW(rounding_self_test());
  tbb::parallel_for(0, 64, [](int) { rounding_self_test(); });
}

// Workers that joined the arena before the first check, and those that join after, have all run
// the self-test by the time they run a task (proofs/01 F3: a parallel_for of a few indices need
// not reach each worker).
TEST(Rounding, EveryThreadThatRunsATaskHasPassedTheSelfTest) {
  std::atomic<int> busy{0};
  auto spread = [&] {  // tasks that last long enough for every worker to take some
    tbb::parallel_for(0, 256, [&](int) {
      ++busy;
      const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(200);
      while (std::chrono::steady_clock::now() < until) {
      }
    });
  };
  spread();
  check_rounding_on_every_thread();
  std::atomic<int> unchecked{0}, tasks{0};
  tbb::parallel_for(0, 2048, [&](int) {
    ++tasks;
    if (!rounding_checked_on_this_thread()) ++unchecked;
    const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(50);
    while (std::chrono::steady_clock::now() < until) {
    }
  });
  EXPECT_EQ(tasks.load(), 2048);
  EXPECT_EQ(unchecked.load(), 0);
  EXPECT_GT(busy.load(), 0);
}

TEST(Rounding, GuardRestoresTheCallersMode) {
  const int before = std::fegetround();
  {
    RoundingGuard g;
    EXPECT_EQ(std::fegetround(), FE_UPWARD);
  }
  EXPECT_EQ(std::fegetround(), before);
}

TEST(Interval, ArithmeticEnclosesExactRationals) {
  RoundingGuard guard;
  Rng rng(3);
  auto rnd = [&] {
    const double mag = std::ldexp(1.0, static_cast<int>(rng.uniform(-40, 40)));
    return rng.uniform(-1, 1) * mag;
  };
  for (int i = 0; i < test::scaled(100000); ++i) {
    const double a0 = rnd(), b0 = rnd(), c0 = rnd(), d0 = rnd();
    const Interval a(std::min(a0, b0), std::max(a0, b0)), b(std::min(c0, d0), std::max(c0, d0));
    // Exact values at the corners: the interval result must contain each of them.
    for (double x : {a.inf(), a.sup()})
      for (double y : {b.inf(), b.sup()}) {
        const mpq_class qx(x), qy(y);
        ASSERT_TRUE(contains(a + b, qx + qy));
        ASSERT_TRUE(contains(a - b, qx - qy));
        ASSERT_TRUE(contains(a * b, qx * qy));
        if (b.inf() > 0 || b.sup() < 0) ASSERT_TRUE(contains(a / b, qx / qy));
      }
    const Interval s = CGAL::sqrt(Interval(std::abs(a0)));
    ASSERT_LE(mpq_class(s.inf()) * mpq_class(s.inf()), mpq_class(std::abs(a0)));
    ASSERT_GE(mpq_class(s.sup()) * mpq_class(s.sup()), mpq_class(std::abs(a0)));
  }
}

// Whether lo and hi are the doubles next to the exact real x, below and above (equal when x is one).
bool rounded_down_and_up(double lo, double hi, const mpq_class& x) {
  const mpq_class l(lo), h(hi);
  return l <= x && x <= h && (l == x || mpq_class(std::nextafter(lo, INFINITY)) > x) &&
         (h == x || mpq_class(std::nextafter(hi, -INFINITY)) < x) && (l == x) == (h == x);
}

// Boundary i of a grid is x0 + i·(x1 − x0)/n rounded down and up, for boxes of every magnitude
// and sign, far from the origin, through zero, and at one or thousands of cells.
TEST(GridBoundaries, AreTheExactBoundariesRoundedDownAndUp) {
  Rng rng(5);
  long checked = 0;
  for (int trial = 0; trial < test::scaled(200, 40); ++trial) {
    auto coordinate = [&] {
      switch (rng.next() % 5) {
        case 0: return 0.0;
        case 1: return rng.uniform(-10, 10);
        case 2: return 1e6 + rng.uniform(-1, 1);  // far from the origin: most bits are shared
        case 3: return (rng.next() % 2 ? 1 : -1) * std::pow(10.0, rng.uniform(-300, 300));
        default: return std::ldexp(static_cast<double>(rng.next() % 4096), static_cast<int>(rng.next() % 40) - 20);
      }
    };
    double a = coordinate(), b = coordinate(), c = coordinate(), d = coordinate();
    if (a == b || c == d) continue;
    if (a > b) std::swap(a, b);
    if (c > d) std::swap(c, d);
    const int n = trial % 4 == 0 ? 1 + static_cast<int>(rng.next() % 5) : 1 + static_cast<int>(rng.next() % 2000);
    const Grid g(BBox2{a, c, b, d}, n);
    for (int i = 0; i <= n; ++i) {
      const mpq_class x = mpq_class(a) + (mpq_class(b) - mpq_class(a)) * i / n;
      const mpq_class y = mpq_class(c) + (mpq_class(d) - mpq_class(c)) * i / n;
      ASSERT_TRUE(rounded_down_and_up(g.x_lo(i), g.x_hi(i), x)) << a << " " << b << " n " << n << " i " << i;
      ASSERT_TRUE(rounded_down_and_up(g.y_lo(i), g.y_hi(i), y)) << c << " " << d << " n " << n << " i " << i;
      ++checked;
    }
  }
  EXPECT_GT(checked, test::scaled(100000, 5000));
}

TEST(RangeHull, MatchesBruteForce) {
  Rng rng(4);
  for (int n : {1, 2, 3, 7, 64, 100}) {
    std::vector<double> lo(n), hi(n);
    for (int i = 0; i < n; ++i) {
      lo[i] = rng.uniform(-1, 1);
      hi[i] = lo[i] + rng.uniform(0, 1);
    }
    const RangeHull h(lo, hi);
    for (int a = 0; a < n; ++a)
      for (int b = a; b < n; ++b) {
        const auto [l, u] = h.query(a, b);
        EXPECT_EQ(l, *std::min_element(lo.begin() + a, lo.begin() + b + 1));
        EXPECT_EQ(u, *std::max_element(hi.begin() + a, hi.begin() + b + 1));
      }
  }
}

// The localizer builds a turn-and-move table from its two parts; it must be the same table.
TEST(HeadingTable, CombinedFromItsPartsEqualsTheDirectTable) {
  Rng rng(41);
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 4 + static_cast<int>(rng.uniform(0, 300));
    const double dx = rng.uniform(-1, 1), dy = trial % 3 == 0 ? 0.0 : rng.uniform(-1, 1);
    const double dtheta = rng.uniform(-std::numbers::pi, std::numbers::pi), tol = trial % 2 ? 0.0 : rng.uniform(0, 0.1);
    const HeadingTable direct = make_heading_table(n, dx, dy, dtheta, tol);
    const HeadingTable combined =
        combine_heading_tables(make_heading_table(n, 0, 0, dtheta, tol), make_heading_table(n, dx, dy, 0, 0));
    ASSERT_EQ(combined.n, direct.n);
    EXPECT_EQ(combined.cell_angle, direct.cell_angle);
    ASSERT_TRUE(combined.has_offset);
    for (int k = 0; k < n; ++k) {
      ASSERT_EQ(combined.cw[k].x, direct.cw[k].x) << k;
      ASSERT_EQ(combined.cw[k].y, direct.cw[k].y) << k;
      ASSERT_EQ(combined.ccw[k].x, direct.ccw[k].x) << k;
      ASSERT_EQ(combined.ccw[k].y, direct.ccw[k].y) << k;
    }
    for (int t = 0; t < 50; ++t) {
      int a = std::min(n - 1, static_cast<int>(rng.uniform(0, n))), b = std::min(n - 1, static_cast<int>(rng.uniform(0, n)));
      if (a > b) std::swap(a, b);
      ASSERT_EQ(combined.offset_x.query(a, b), direct.offset_x.query(a, b));
      ASSERT_EQ(combined.offset_y.query(a, b), direct.offset_y.query(a, b));
    }
  }
}

// For ≥ 100,000 random boxes of heading cells, every heading of the box (sampled in 256-bit
// arithmetic, end points included) lies strictly inside Cone(cw[k0], ccw[k1]), and the rotated
// offset R(θ)(dx, dy) lies inside the tabulated hull.
TEST(HeadingTable, EnclosesEveryHeadingAndOffsetOfRandomBoxes) {
  Rng rng(5);
  int boxes = 0;
  Mp pi, theta, phi, c, s, tmp, cross, ox, oy;
  mpfr_const_pi(pi.v, MPFR_RNDN);
  while (boxes < test::scaled(100000)) {
    const int n = std::array{4, 5, 8, 24, 50, 200, 1024}[rng.next() % 7];
    const double dx = rng.uniform() < 0.3 ? 0.0 : rng.uniform(-0.5, 0.5);
    const double dy = rng.uniform() < 0.3 ? 0.0 : rng.uniform(-0.5, 0.5);
    const double dth = rng.uniform(-7, 7), tol = rng.uniform() < 0.5 ? 0.0 : rng.uniform(0, 0.05);
    const HeadingTable t = make_heading_table(n, dx, dy, dth, tol);
    for (int trial = 0; trial < 500; ++trial, ++boxes) {
      const int k0 = static_cast<int>(rng.next() % n);
      const int len = 1 + static_cast<int>(rng.next() % std::max(1, n / 5));
      const int k1 = std::min(n - 1, k0 + len - 1);
      const bool narrow = (k1 - k0 + 1) * t.cell_angle < std::numbers::pi;
      const auto [xl, xh] = t.has_offset ? t.offset_x.query(k0, k1) : std::pair{0.0, 0.0};
      const auto [yl, yh] = t.has_offset ? t.offset_y.query(k0, k1) : std::pair{0.0, 0.0};
      for (int sample = 0; sample < 4; ++sample) {
        // θ = −π + (k0 + r·(k1 + 1 − k0))·2π/n, with r = 0 and 1 among the samples.
        const double r = sample == 0 ? 0.0 : sample == 1 ? 1.0 : rng.uniform();
        mpfr_set_d(tmp.v, k0 + r * (k1 + 1 - k0), MPFR_RNDN);
        mpfr_mul(theta.v, pi.v, tmp.v, MPFR_RNDN);
        mpfr_mul_ui(theta.v, theta.v, 2, MPFR_RNDN);
        mpfr_div_si(theta.v, theta.v, n, MPFR_RNDN);
        mpfr_sub(theta.v, theta.v, pi.v, MPFR_RNDN);
        if (t.has_offset) {
          mpfr_cos(c.v, theta.v, MPFR_RNDN);
          mpfr_sin(s.v, theta.v, MPFR_RNDN);
          Mp mdx(dx), mdy(dy);
          mpfr_mul(ox.v, c.v, mdx.v, MPFR_RNDN);
          mpfr_mul(tmp.v, s.v, mdy.v, MPFR_RNDN);
          mpfr_sub(ox.v, ox.v, tmp.v, MPFR_RNDN);
          mpfr_mul(oy.v, s.v, mdx.v, MPFR_RNDN);
          mpfr_mul(tmp.v, c.v, mdy.v, MPFR_RNDN);
          mpfr_add(oy.v, oy.v, tmp.v, MPFR_RNDN);
          ASSERT_TRUE(mpfr_cmp_d(ox.v, xl) >= 0 && mpfr_cmp_d(ox.v, xh) <= 0) << n << " " << k0 << " " << k1;
          ASSERT_TRUE(mpfr_cmp_d(oy.v, yl) >= 0 && mpfr_cmp_d(oy.v, yh) <= 0) << n << " " << k0 << " " << k1;
        }
        if (!narrow) continue;
        const double delta = tol * (rng.uniform() < 0.5 ? -1 : 1) * (sample < 2 ? 1.0 : rng.uniform());
        Mp mdth(dth), mdelta(delta);
        mpfr_add(phi.v, theta.v, mdth.v, MPFR_RNDN);
        mpfr_add(phi.v, phi.v, mdelta.v, MPFR_RNDN);
        mpfr_cos(c.v, phi.v, MPFR_RNDN);
        mpfr_sin(s.v, phi.v, MPFR_RNDN);
        // cross(cw, u) > 0 and cross(u, ccw) > 0: u strictly inside the cone.
        const Point2 a = t.cw[k0], b = t.ccw[k1];
        Mp ax(a.x), ay(a.y), bx(b.x), by(b.y);
        mpfr_mul(cross.v, ax.v, s.v, MPFR_RNDN);
        mpfr_mul(tmp.v, ay.v, c.v, MPFR_RNDN);
        mpfr_sub(cross.v, cross.v, tmp.v, MPFR_RNDN);
        ASSERT_GT(mpfr_sgn(cross.v), 0) << "heading clockwise of cw[" << k0 << "], n = " << n;
        mpfr_mul(cross.v, c.v, by.v, MPFR_RNDN);
        mpfr_mul(tmp.v, s.v, bx.v, MPFR_RNDN);
        mpfr_sub(cross.v, cross.v, tmp.v, MPFR_RNDN);
        ASSERT_GT(mpfr_sgn(cross.v), 0) << "heading counter-clockwise of ccw[" << k1 << "], n = " << n;
      }
    }
  }
}

}  // namespace
}  // namespace fdml
