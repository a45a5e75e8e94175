// Verification under the hypotheses of proofs/04 Theorem C, one at a time, each with ε > 0 and
// readings from a ray caster written here (brute force in long double, or exact where the ray
// grazes a vertex), not from fdml's geometry: outliers whose motion is wrong, no-return
// readings, motion tolerance, and grazing readings of the true pose itself.
#include <gmpxx.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <optional>

#include "fdml/cspace/grid.hpp"
#include "localize/reading_interval.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

constexpr double kPi = std::numbers::pi;
using Real = long double;

// First hit of the ray p + t·(dx, dy), t > 0, on any edge of w: t (in units of |(dx, dy)|), or ∞.
Real cast(const Workspace& w, Real px, Real py, Real dx, Real dy) {
  Real best = INFINITY;
  for (const Edge& e : w.edges()) {
    const Real ex = Real(e.b.x) - e.a.x, ey = Real(e.b.y) - e.a.y;
    const Real den = dx * ey - dy * ex;
    if (den == 0) continue;
    const Real qx = Real(e.a.x) - px, qy = Real(e.a.y) - py;
    const Real t = (qx * ey - qy * ex) / den, s = (qx * dy - qy * dx) / den;
    if (t >= 0 && s >= 0 && s <= 1) best = std::min(best, t);
  }
  return best;
}

// h(x, y, θ) by the caster above.
Real h_of(const Workspace& w, Real x, Real y, Real theta) {
  return cast(w, x, y, std::cos(theta), std::sin(theta));
}

// The reading of pose (x, y, θ) after motion g, in long double.
Real reading(const Workspace& w, Real x, Real y, Real theta, const Motion<double>& g) {
  const Real c = std::cos(theta), s = std::sin(theta);
  return h_of(w, x + g.dx * c - g.dy * s, y + g.dx * s + g.dy * c, theta + g.dtheta);
}

struct Cell {
  int i, j, k;
};

// The truth's voxel, or nothing when its position or heading lies too near a cell boundary for
// these doubles to name the cell.
std::optional<Cell> cell_of(const Grid& g, Real x, Real y, Real theta) {
  const BBox2& b = g.box();
  const Real u = (x - b.xmin) / b.width() * g.n(), v = (y - b.ymin) / b.height() * g.n();
  Real th = std::fmod(theta + kPi, 2 * std::numbers::pi_v<Real>);
  if (th < 0) th += 2 * std::numbers::pi_v<Real>;
  const Real t = th / (2 * std::numbers::pi_v<Real>) * g.n();
  for (const Real c : {u, v, t})
    if (std::abs(c - std::round(c)) < 1e-6) return std::nullopt;
  return Cell{static_cast<int>(u), static_cast<int>(v), static_cast<int>(t) % g.n()};
}

// Localizes; whether the truth's voxel is in the certified cloud, or nothing when the voxel cannot
// be named (the pose lies too near a cell boundary) or the budget ran out (then also a failure).
std::optional<bool> truth_kept(const Localizer& loc, Real x, Real y, Real theta, const std::vector<Measurement>& ms,
                               const LocalizeOptions& o) {
  const auto cell = cell_of(Grid(loc.workspace().bbox(), o.resolution), x, y, theta);
  if (!cell) return std::nullopt;
  const Result r = loc.localize(ms, o);
  EXPECT_NE(r.status, Status::BudgetExceeded);
  if (r.status == Status::BudgetExceeded) return std::nullopt;
  return r.cloud.contains(cell->i, cell->j, cell->k);
}

std::string describe(const Workspace& w, Real x, Real y, Real theta) {
  return w.name() + " pose " + std::to_string(double(x)) + " " + std::to_string(double(y)) + " " +
         std::to_string(double(theta));
}

TEST(Hypotheses, ReadingIntervalIsRoundedOutward) {
  Rng rng(31);
  for (int t = 0; t < 20000; ++t) {
    Measurement m;
    LocalizeOptions o;
    if (t % 2) {
      m.distance = std::pow(10.0, rng.uniform(-3, 3));
      m.tolerance = std::pow(10.0, rng.uniform(-6, 1));
      o.relative_tolerance = t % 4 == 1 ? 0.0 : std::pow(10.0, rng.uniform(-6, 0));
    } else {
      // Adversarial: ε_rel·d rounds down to a multiple of d's ulp, so that d ± ε is exact and only
      // ε's own rounding can lose the reading's end.
      m.distance = std::array{3.0, 1.5, 6.0, 0.75, 5.0, 7.0}[rng.next() % 6];
      m.tolerance = 0;
      const double ulp = std::nextafter(m.distance, INFINITY) - m.distance;
      const double target = ulp * static_cast<double>(1 + rng.next() % (1ull << 40));
      double rel = target / m.distance;
      for (int step = 0; step < 8; ++step, rel = std::nextafter(rel, INFINITY)) {
        volatile double product = rel * m.distance;  // rounded to nearest, as ε was before
        if (mpq_class(rel) * mpq_class(m.distance) > mpq_class(product) &&
            mpq_class(product) + mpq_class(m.distance) == mpq_class(product + m.distance))
          break;
      }
      o.relative_tolerance = rel;
    }
    const detail::Reading r = detail::reading_interval(m, o);
    const mpq_class d(m.distance), eps = mpq_class(m.tolerance) + mpq_class(o.relative_tolerance) * d;
    ASSERT_LE(mpq_class(r.lo), d - eps) << m.distance << " " << m.tolerance << " " << o.relative_tolerance;
    ASSERT_GE(mpq_class(r.hi), d + eps) << m.distance << " " << m.tolerance << " " << o.relative_tolerance;
  }
  Measurement none;
  none.max_range = 3.3;
  none.tolerance = 0.1;
  const detail::Reading r = detail::reading_interval(none, LocalizeOptions{});
  EXPECT_LE(mpq_class(r.lo), mpq_class(3.3) - mpq_class(0.1));
  EXPECT_TRUE(std::isinf(r.hi));
}

struct Trial {
  const Workspace* w;
  Real x, y, theta;
};

Trial random_pose(const Workspace& w, Rng& rng) {
  const Point2 p = test::random_point_in(w, rng);
  return {&w, p.x, p.y, rng.uniform(-kPi, kPi)};
}

// Turns in place by i·π/4 with readings from the caster, noise in [−0.9σ, 0.9σ].
std::vector<Measurement> turn_readings(const Trial& q, int k, double sigma, Rng& rng) {
  std::vector<Measurement> ms;
  for (int i = 0; i < k; ++i) {
    Measurement m;
    m.motion = {0, 0, wrap_angle(i * kPi / 4)};
    m.distance = static_cast<double>(reading(*q.w, q.x, q.y, q.theta, m.motion)) + 0.9 * rng.uniform(-sigma, sigma);
    ms.push_back(m);
  }
  return ms;
}

// Whether every reading is a proper distance (the caster found a wall, not degenerate).
bool usable(const std::vector<Measurement>& ms) {
  for (const Measurement& m : ms)
    if (!m.no_return() && !(m.distance > 1e-4 && std::isfinite(m.distance))) return false;
  return true;
}

// Finding 1 of the soundness review: an outlier's motion may put its sensor outside W, which
// must count against that reading, not discard the box.
TEST(Hypotheses, AnOutlierWithAWrongMotionKeepsTheTruth) {
  Rng rng(101);
  long trials = 0, sensor_outside = 0;
  for (const Workspace& w : test::test_scenes()) {
    const Localizer loc(w);
    const BBox2& b = w.bbox();
    const double size = std::max(b.width(), b.height());
    for (int rep = 0; rep < test::scaled(25, 3); ++rep) {
      const Trial q = random_pose(w, rng);
      const double sigma = rng.uniform(0.001, 0.01);
      std::vector<Measurement> ms = turn_readings(q, 5, sigma, rng);
      Measurement bad;
      bad.motion = {rng.uniform(-1.5, 1.5) * size, rng.uniform(-1.5, 1.5) * size, rng.uniform(-kPi, kPi)};
      bad.distance = rng.uniform(0.05, 1.0) * size;
      const Real c = std::cos(q.theta), s = std::sin(q.theta);
      sensor_outside += w.locate({double(q.x + bad.motion.dx * c - bad.motion.dy * s),
                                  double(q.y + bad.motion.dx * s + bad.motion.dy * c)}) == Location::Outside;
      ms.insert(ms.begin() + static_cast<long>(rng.next() % (ms.size() + 1)), bad);
      if (!usable(ms)) continue;
      LocalizeOptions o;
      o.resolution = test::resolution(64, 24);
      o.tolerance = sigma;
      o.max_outliers = 1;
      const auto kept = truth_kept(loc, q.x, q.y, q.theta, ms, o);
      if (!kept) continue;
      ASSERT_TRUE(*kept) << describe(w, q.x, q.y, q.theta) << " outlier motion " << bad.motion.dx << " "
                                      << bad.motion.dy;
      ++trials;
    }
  }
  EXPECT_GE(trials, test::scaled(120, 15));
  EXPECT_GE(sensor_outside, trials / 4);  // the case that the classifier used to discard
}

// A reading whose ray is longer than the sensor's range reads "no return" (h > max_range).
TEST(Hypotheses, NoReturnReadingsKeepTheTruth) {
  Rng rng(102);
  long trials = 0, no_returns = 0;
  for (const Workspace& w : test::test_scenes()) {
    const Localizer loc(w);
    for (int rep = 0; rep < test::scaled(12, 3); ++rep) {
      const Trial q = random_pose(w, rng);
      const double sigma = rng.uniform(0.0005, 0.01);
      std::vector<Measurement> ms = turn_readings(q, 6, sigma, rng);
      if (!usable(ms)) continue;
      const double range = 0.5 * ms[rng.next() % ms.size()].distance + 0.1;
      for (Measurement& m : ms) {
        m.max_range = range;
        if (m.distance > range + sigma) {
          m.distance = std::numeric_limits<double>::quiet_NaN();
          ++no_returns;
        } else if (m.distance > range - sigma) {
          m.max_range = m.distance + 2 * sigma;  // a reading this near the range is not taken
        }
      }
      LocalizeOptions o;
      o.resolution = test::resolution(48, 24);
      o.tolerance = sigma;
      const auto kept = truth_kept(loc, q.x, q.y, q.theta, ms, o);
      if (!kept) continue;
      ASSERT_TRUE(*kept) << describe(w, q.x, q.y, q.theta) << " max range " << range;
      ++trials;
    }
  }
  EXPECT_GE(trials, test::scaled(50, 10));
  EXPECT_GE(no_returns, trials);
}

// Odometry that is off by up to δxy and δθ per motion, covered by the motion tolerance.
TEST(Hypotheses, MotionErrorsWithinTheToleranceKeepTheTruth) {
  Rng rng(103);
  long trials = 0;
  for (const Workspace& w : test::test_scenes()) {
    const Localizer loc(w);
    const BBox2& b = w.bbox();
    const double size = std::max(b.width(), b.height());
    for (int rep = 0; rep < test::scaled(20, 3); ++rep) {
      const Trial q = random_pose(w, rng);
      const double dxy = 0.01 * size, dth = 0.02, sigma = 0.002 * size;
      std::vector<Measurement> ms;
      bool inside = true;
      for (int i = 0; i < 5; ++i) {
        Measurement m;
        m.motion = {i ? rng.uniform(-0.05, 0.05) * size : 0.0, i ? rng.uniform(-0.05, 0.05) * size : 0.0,
                    wrap_angle(i * kPi / 4)};
        const double a = rng.uniform(-kPi, kPi), len = dxy * std::sqrt(rng.uniform());
        const Motion<double> actual{m.motion.dx + len * std::cos(a), m.motion.dy + len * std::sin(a),
                                    m.motion.dtheta + rng.uniform(-dth, dth)};
        const Real c = std::cos(q.theta), s = std::sin(q.theta);
        inside = inside && w.locate({double(q.x + actual.dx * c - actual.dy * s),
                                     double(q.y + actual.dx * s + actual.dy * c)}) == Location::Inside;
        m.distance = static_cast<double>(reading(w, q.x, q.y, q.theta, actual)) + 0.9 * rng.uniform(-sigma, sigma);
        ms.push_back(m);
      }
      if (!inside || !usable(ms)) continue;
      LocalizeOptions o;
      o.resolution = test::resolution(64, 24);
      o.tolerance = sigma;
      o.motion_tolerance_xy = dxy;
      o.motion_tolerance_theta = dth;
      const auto kept = truth_kept(loc, q.x, q.y, q.theta, ms, o);
      if (!kept) continue;
      ASSERT_TRUE(*kept) << describe(w, q.x, q.y, q.theta);
      ++trials;
    }
  }
  EXPECT_GE(trials, test::scaled(80, 10));
}

// The true pose's first ray passes exactly through a reflex vertex: p + s·(a, b) = v exactly for
// integers a, b and the heading θ* = atan2(b, a) (a real number), so h(q*) = |v − p| while the
// poses beside it read the wall behind. That reading, of q* itself, must keep q*'s voxel.
TEST(Hypotheses, AReadingThatGrazesAReflexVertexKeepsTheTruth) {
  Rng rng(104);
  long trials = 0;
  for (const Workspace& w : test::test_scenes()) {
    const std::vector<Point2> reflex = test::reflex_vertices(w);
    if (reflex.empty()) continue;
    const Localizer loc(w);
    const BBox2& b = w.bbox();
    const double size = std::max(b.width(), b.height());
    int found = 0;
    for (int tries = 0; tries < 4000 && found < test::scaled(30, 4); ++tries) {
      const Point2 v = reflex[rng.next() % reflex.size()];
      const int a = static_cast<int>(rng.next() % 41) - 20, c = static_cast<int>(rng.next() % 41) - 20;
      if (a == 0 && c == 0) continue;
      const double norm = std::hypot(a, c);
      const double s = std::ldexp(std::round(rng.uniform(0.02, 0.6) * size / norm * 1024), -10);
      if (s <= 0) continue;
      const Point2 p{v.x - s * a, v.y - s * c};
      if (mpq_class(p.x) + mpq_class(s) * a != mpq_class(v.x) || mpq_class(p.y) + mpq_class(s) * c != mpq_class(v.y))
        continue;  // p is not exactly on the ray to v
      if (w.locate(p) != Location::Inside) continue;
      // Nothing strictly before v, and the ray goes on past v into free space (a graze, not a hit
      // of a wall that ends at v): the far side is farther.
      const Real before = cast(w, p.x, p.y, a, c);
      if (!(before >= s * (1 - 1e-12L))) continue;
      const Real theta = std::atan2(Real(c), Real(a));
      const Real eps_dir = 1e-9L;
      const Real left = h_of(w, p.x, p.y, theta + eps_dir), right = h_of(w, p.x, p.y, theta - eps_dir);
      const Real hv = s * std::sqrt(Real(a) * a + Real(c) * c);
      if (!(std::max(left, right) > hv * (1 + 1e-3L))) continue;
      const double sigma = std::array{1e-6, 0.002, 0.01}[rng.next() % 3];
      const Trial q{&w, p.x, p.y, theta};
      std::vector<Measurement> ms = turn_readings(q, 1 + static_cast<int>(rng.next() % 6), sigma, rng);
      ms[0].distance = static_cast<double>(hv) + 0.9 * rng.uniform(-sigma, sigma);
      if (!usable(ms)) continue;
      LocalizeOptions o;
      o.resolution = test::resolution(ms.size() < 3 ? 48 : 96, 24);
      o.tolerance = sigma;
      const auto kept = truth_kept(loc, q.x, q.y, q.theta, ms, o);
      if (!kept) continue;
      ASSERT_TRUE(*kept) << describe(w, q.x, q.y, q.theta) << " grazing " << v.x << " " << v.y
                                      << " readings " << ms.size() << " sigma " << sigma;
      ++found;
      ++trials;
    }
  }
  EXPECT_GE(trials, test::scaled(100, 12));
}

}  // namespace
}  // namespace fdml
