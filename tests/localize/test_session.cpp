// The robot-side API: SE(2) algebra, readings with odometry and a sensor mounting, hypotheses of
// the base. The truth is simulated in the map frame; the session sees only odometry in a frame of
// its own and must still put the base's true pose inside a hypothesis' certified box.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/io/map.hpp"
#include "fdml/localize/session.hpp"

namespace fdml {
namespace {

constexpr double kPi = std::numbers::pi;

void expect_near(const Pose<double>& a, const Pose<double>& b, double tol, const char* what) {
  EXPECT_NEAR(a.x, b.x, tol) << what;
  EXPECT_NEAR(a.y, b.y, tol) << what;
  EXPECT_NEAR(angle_difference(a.theta, b.theta), 0.0, tol) << what;
}

TEST(Session, Se2AlgebraOnRandomPoses) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-50, 50), t(-kPi, kPi);
  for (int i = 0; i < 1000; ++i) {
    const Pose<double> a{u(rng), u(rng), t(rng)}, b{u(rng), u(rng), t(rng)}, c{u(rng), u(rng), t(rng)};
    expect_near(between(a, compose_poses(a, b)), b, 1e-9, "a^-1 (a b) = b");
    expect_near(compose_poses(a, inverse(a)), {0, 0, 0}, 1e-9, "a a^-1 = 1");
    expect_near(inverse(inverse(a)), a, 1e-9, "(a^-1)^-1 = a");
    expect_near(compose_poses(compose_poses(a, b), c), compose_poses(a, compose_poses(b, c)), 1e-9, "associative");
    // A point of b's frame at (1, 0) lands where a rotation and a translation put it.
    const Pose<double> p = compose_poses(b, {1, 0, 0});
    EXPECT_NEAR(p.x, b.x + std::cos(b.theta), 1e-12);
    EXPECT_NEAR(p.y, b.y + std::sin(b.theta), 1e-12);
  }
}

bool in_box(const BaseHypothesis& h, const Pose<double>& q) {
  if (q.x < h.box[0] || q.x > h.box[1] || q.y < h.box[2] || q.y > h.box[3]) return false;
  for (int k = -2; k <= 2; ++k) {
    const double th = q.theta + 2 * kPi * k;
    if (th >= h.box[4] && th <= h.box[5]) return true;
  }
  return false;
}

// Turning in place with the sensor mounted off the axis: the sensor moves on a circle, which the
// session must compose from odometry and the mounting alone.
TEST(Session, TheTrueBaseIsInAHypothesisWhateverTheOdometryFrameAndMounting) {
  const Localizer L(load_map(FDML_DATA_DIR "/maps/lab_lidar.poly"));
  const BBox2 b = L.workspace().bbox();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> ux(b.xmin, b.xmax), uy(b.ymin, b.ymax), t(-kPi, kPi), off(-0.25, 0.25),
      far(-100, 100), noise(-5e-4, 5e-4);
  int trials = 0, unique = 0;
  while (trials < 25) {
    const Pose<double> mounting{off(rng), off(rng), t(rng)}, odom_frame{far(rng), far(rng), t(rng)};
    const Pose<double> base0{ux(rng), uy(rng), t(rng)};
    Session session(L, mounting);
    std::vector<Pose<double>> sensors;
    Pose<double> base = base0;
    bool ok = true;
    for (int i = 0; i < 6 && ok; ++i) {
      base = compose_poses(base0, {i == 5 ? 0.05 : 0.0, 0, i * kPi / 4});  // turns, then a short move
      const Pose<double> sensor = compose_poses(base, mounting);
      const double d = L.predicted_reading(sensor, {0, 0, 0});
      ok = std::isfinite(d) && d > 0.01 && L.workspace().locate({base.x, base.y}) == Location::Inside;
      if (ok) session.add(compose_poses(odom_frame, base), d + noise(rng), 1e-3);
      sensors.push_back(sensor);
    }
    if (!ok) continue;
    ++trials;
    // The motions are those between the true sensor poses, whatever the odometry frame.
    const std::vector<Measurement> ms = session.measurements();
    for (std::size_t i = 0; i < ms.size(); ++i) {
      const Pose<double> g = between(sensors[0], sensors[i]);
      expect_near({ms[i].motion.dx, ms[i].motion.dy, ms[i].motion.dtheta}, g, 1e-9, "motion");
    }
    LocalizeOptions o;
    o.resolution = 128;
    const SessionAnswer a = session.localize(o);
    ASSERT_EQ(a.hypotheses.size(), a.result.estimates.size());
    const Grid g(L.workspace().bbox(), o.resolution);
    EXPECT_TRUE(a.result.cloud.contains(g.cell_x(sensors[0].x), g.cell_y(sensors[0].y), g.cell_theta(sensors[0].theta)));
    bool held = false;
    for (const BaseHypothesis& h : a.hypotheses) held = held || in_box(h, base);
    EXPECT_TRUE(held) << "trial " << trials << ": the base's true pose is in no hypothesis' box";
    if (a.result.status == Status::Unique) {
      ++unique;
      const BaseHypothesis& h = a.hypotheses.front();
      EXPECT_NEAR(h.pose.x, base.x, 0.1);
      EXPECT_NEAR(h.pose.y, base.y, 0.1);
      EXPECT_NEAR(angle_difference(h.pose.theta, base.theta), 0, 0.1);
      for (int r = 0; r < 3; ++r) {
        EXPECT_GT(h.covariance[4 * r], 0) << "variance " << r;
        for (int c = 0; c < 3; ++c) EXPECT_EQ(h.covariance[3 * r + c], h.covariance[3 * c + r]) << "symmetric";
      }
    }
  }
  EXPECT_GT(unique, 5) << "too few unique answers to check the estimates";
}

// One LaserScan's beams: no motion of the base, each beam rotated from the sensor's heading.
TEST(Session, BeamsOfOneScanLocalizeTheBase) {
  const Localizer L(load_map(FDML_DATA_DIR "/maps/lab_lidar.poly"));
  const BBox2 b = L.workspace().bbox();
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> ux(b.xmin, b.xmax), uy(b.ymin, b.ymax), t(-kPi, kPi), off(-0.2, 0.2);
  int trials = 0;
  while (trials < 15) {
    const Pose<double> mounting{off(rng), off(rng), t(rng)}, base{ux(rng), uy(rng), t(rng)};
    if (L.workspace().locate({base.x, base.y}) != Location::Inside) continue;
    const Pose<double> sensor = compose_poses(base, mounting);
    if (L.workspace().locate({sensor.x, sensor.y}) != Location::Inside) continue;
    Session session(L, mounting);
    const double angle_min = -3 * kPi / 4, step = kPi / 4;  // 6 of the beams, as a node picks them
    std::vector<Pose<double>> beams;
    bool ok = true;
    for (int i = 0; i < 6 && ok; ++i) {
      const double a = angle_min + i * step;
      const double d = L.predicted_reading(compose_poses(sensor, {0, 0, a}), {0, 0, 0});
      ok = std::isfinite(d) && d > 0.01;
      session.add_beam({1, 2, 3}, a, d, 1e-3);
      beams.push_back(compose_poses(sensor, {0, 0, a}));
    }
    if (!ok) continue;
    ++trials;
    const std::vector<Measurement> ms = session.measurements();
    for (std::size_t i = 0; i < ms.size(); ++i)
      expect_near({ms[i].motion.dx, ms[i].motion.dy, ms[i].motion.dtheta}, between(beams[0], beams[i]), 1e-9, "beam");
    LocalizeOptions o;
    o.resolution = 128;
    const SessionAnswer a = session.localize(o);
    bool held = false;
    for (const BaseHypothesis& h : a.hypotheses) held = held || in_box(h, base);
    EXPECT_TRUE(held) << "trial " << trials << ": the base's true pose is in no hypothesis' box";
  }
  Session s(L);
  EXPECT_THROW(s.add_beam({0, 0, 0}, std::nan(""), 1), InvalidMeasurement);
}

TEST(Session, BadReadingsAreRefusedAndNoReturnIsKept) {
  const Localizer L(Workspace::from_rings({{{0, 0}, {4, 0}, {4, 4}, {0, 4}}}));
  EXPECT_THROW(Session(L, {std::nan(""), 0, 0}), InvalidMeasurement);
  Session s(L);
  EXPECT_THROW(s.localize({}), InvalidMeasurement);
  EXPECT_THROW(s.add({0, 0, std::nan("")}, 1), InvalidMeasurement);
  EXPECT_THROW(s.add({0, 0, 0}, -1), InvalidMeasurement);
  EXPECT_THROW(s.add({0, 0, 0}, 0), InvalidMeasurement);
  s.add({0, 0, 0}, std::numeric_limits<double>::infinity(), 0.01, 3);
  s.add({0, 0, 0}, std::nan(""), 0.01, 3);
  ASSERT_EQ(s.size(), 2u);
  for (const Measurement& m : s.measurements()) {
    EXPECT_TRUE(m.no_return());
    EXPECT_EQ(m.max_range, 3);
  }
  s.clear();
  EXPECT_EQ(s.size(), 0u);
}

}  // namespace
}  // namespace fdml
