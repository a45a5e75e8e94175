#pragma once
/// \file
/// Poses, motions and their composition (DESIGN §1), templated on the scalar so that the same
/// code serves doubles and intervals.
#include <cmath>
#include <numbers>

namespace fdml {

/// Wraps an angle to [−π, π). Exact for |a| < 2^52·π up to the rounding of one fmod.
inline double wrap_angle(double a) {
  constexpr double pi = std::numbers::pi;
  constexpr double two_pi = 2.0 * std::numbers::pi;
  if (a >= -pi && a < pi) return a;
  double r = std::fmod(a + pi, two_pi);
  if (r < 0) r += two_pi;
  r -= pi;
  return r >= pi ? -pi : r;  // fmod can round up to exactly 2π
}

/// Smallest signed difference a − b, wrapped to [−π, π).
inline double angle_difference(double a, double b) { return wrap_angle(a - b); }  // O(1)

/// A planar pose: position (x, y) and heading theta, counter-clockwise from +x.
template <class T>
struct Pose {
  T x{}, y{}, theta{};
};

/// A rigid motion expressed in the robot's frame: translate by (dx, dy), then turn by dtheta.
template <class T>
struct Motion {
  T dx{}, dy{}, dtheta{};
};

/// q ⊕ g given cos and sin of q.theta (enclosures when T is an interval type). The heading is
/// not wrapped: an interval heading has no canonical wrap.
template <class T>
Pose<T> compose(const Pose<T>& q, const Motion<T>& g, const T& cos_theta, const T& sin_theta) {
  return {q.x + g.dx * cos_theta - g.dy * sin_theta, q.y + g.dx * sin_theta + g.dy * cos_theta,
          q.theta + g.dtheta};
}

/// q ⊕ g for doubles, with the heading wrapped to [−π, π) (DESIGN §1).
inline Pose<double> compose(const Pose<double>& q, const Motion<double>& g) {
  Pose<double> r = compose(q, g, std::cos(q.theta), std::sin(q.theta));
  r.theta = wrap_angle(r.theta);
  return r;
}

}  // namespace fdml
