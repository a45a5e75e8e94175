#include <gtest/gtest.h>

#include <numbers>

#include "fdml/geometry/pose.hpp"
#include "fdml/geometry/scene_generator.hpp"

namespace fdml {
namespace {

constexpr double pi = std::numbers::pi;

TEST(Pose, WrapAngleRange) {
  Rng rng(1);
  for (int i = 0; i < 100000; ++i) {
    const double a = rng.uniform(-1e4, 1e4);
    const double w = wrap_angle(a);
    ASSERT_GE(w, -pi);
    ASSERT_LT(w, pi);
    ASSERT_NEAR(std::remainder(a - w, 2 * pi), 0.0, 1e-9) << a;
  }
  EXPECT_EQ(wrap_angle(pi), -pi);
  EXPECT_EQ(wrap_angle(-pi), -pi);
  EXPECT_EQ(wrap_angle(0.0), 0.0);
  EXPECT_NEAR(wrap_angle(3 * pi), -pi, 1e-12);
}

TEST(Pose, AngleDifferenceIsShortest) {
  EXPECT_NEAR(angle_difference(pi - 0.1, -pi + 0.1), -0.2, 1e-12);
  EXPECT_NEAR(angle_difference(-pi + 0.1, pi - 0.1), 0.2, 1e-12);
}

TEST(Pose, ComposeMatchesDesign) {
  // DESIGN §1: (x + dx cosθ − dy sinθ, y + dx sinθ + dy cosθ, θ + dθ).
  const Pose<double> q{1, 2, pi / 2};
  const Pose<double> r = compose(q, Motion<double>{1, 0, pi / 2});
  EXPECT_NEAR(r.x, 1, 1e-15);
  EXPECT_NEAR(r.y, 3, 1e-15);
  EXPECT_NEAR(r.theta, -pi, 1e-15);  // π wraps to −π
  const Pose<double> s = compose(q, Motion<double>{0, 1, 0});
  EXPECT_NEAR(s.x, 0, 1e-15);
  EXPECT_NEAR(s.y, 2, 1e-15);
}

TEST(Pose, ComposePreservesDistancesAndInvertsRotation) {
  Rng rng(2);
  for (int i = 0; i < 10000; ++i) {
    const Pose<double> q{rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-pi, pi)};
    const Motion<double> g{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-pi, pi)};
    const Pose<double> r = compose(q, g);
    // Rigid: the sensor is |(dx, dy)| away from the pose.
    ASSERT_NEAR(std::hypot(r.x - q.x, r.y - q.y), std::hypot(g.dx, g.dy), 1e-12);
    ASSERT_NEAR(angle_difference(r.theta, q.theta + g.dtheta), 0, 1e-12);
    // A pure rotation followed by its inverse is the identity.
    const Pose<double> back = compose(compose(q, Motion<double>{0, 0, g.dtheta}), Motion<double>{0, 0, -g.dtheta});
    ASSERT_NEAR(angle_difference(back.theta, q.theta), 0, 1e-12);
    ASSERT_EQ(back.x, q.x);
  }
}

}  // namespace
}  // namespace fdml
