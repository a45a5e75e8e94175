#include "fdml/localize/session.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "fdml/error.hpp"

namespace fdml {

Pose<double> compose_poses(const Pose<double>& a, const Pose<double>& b) { return compose(a, Motion<double>{b.x, b.y, b.theta}); }

Pose<double> inverse(const Pose<double>& a) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {-c * a.x - s * a.y, s * a.x - c * a.y, wrap_angle(-a.theta)};
}

Pose<double> between(const Pose<double>& a, const Pose<double>& b) { return compose_poses(inverse(a), b); }

namespace {

bool finite(const Pose<double>& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.theta); }

// The bounding box [xlo, xhi] × [ylo, yhi] of R(θ)·c for θ in [t0, t1]: the arc's end points and
// the points where it crosses an axis direction.
std::array<double, 4> arc_box(double cx, double cy, double t0, double t1) {
  const double r = std::hypot(cx, cy), phi = std::atan2(cy, cx);
  auto at = [&](double t) { return std::pair{r * std::cos(phi + t), r * std::sin(phi + t)}; };
  auto [x0, y0] = at(t0);
  auto [x1, y1] = at(t1);
  std::array<double, 4> b{std::min(x0, x1), std::max(x0, x1), std::min(y0, y1), std::max(y0, y1)};
  if (t1 - t0 >= 2 * std::numbers::pi) return {-r, r, -r, r};
  const double quarter = std::numbers::pi / 2;
  for (double k = std::ceil((phi + t0) / quarter); k * quarter <= phi + t1; k += 1) {
    const int q = static_cast<int>(std::fmod(std::fmod(k, 4) + 4, 4));
    if (q == 0) b[1] = r;
    if (q == 1) b[3] = r;
    if (q == 2) b[0] = -r;
    if (q == 3) b[2] = -r;
  }
  // The arc's points are rounded: widen by far more than that.
  const double slack = 1e-9 * (r + 1);
  return {b[0] - slack, b[1] + slack, b[2] - slack, b[3] + slack};
}

}  // namespace

Session::Session(const Localizer& localizer, Pose<double> mounting) : localizer_(&localizer), mounting_(mounting) {
  if (!finite(mounting)) throw InvalidMeasurement("session: the sensor mounting is not finite");
}

void Session::add(const Pose<double>& odom, double range, double tolerance, double max_range) {
  add_beam(odom, 0, range, tolerance, max_range);
}

void Session::add_beam(const Pose<double>& odom, double beam_angle, double range, double tolerance, double max_range) {
  if (!finite(odom)) throw InvalidMeasurement("session: an odometry pose is not finite");
  if (!std::isfinite(beam_angle)) throw InvalidMeasurement("session: a beam angle is not finite");
  Measurement m;
  if (std::isnan(range) || std::isinf(range)) {
    m.distance = std::numeric_limits<double>::quiet_NaN();  // no return
  } else if (!(range > 0)) {
    throw InvalidMeasurement("session: a range must be > 0, or NaN/inf for no return; found " + std::to_string(range));
  } else {
    m.distance = range;
  }
  m.tolerance = tolerance;
  m.max_range = max_range;
  odom_.push_back(odom);
  beam_.push_back(compose_poses(mounting_, {0, 0, wrap_angle(beam_angle)}));
  readings_.push_back(m);
}

void Session::clear() {
  odom_.clear();
  beam_.clear();
  readings_.clear();
}

std::vector<Measurement> Session::measurements() const {
  std::vector<Measurement> out = readings_;
  if (out.empty()) return out;
  const Pose<double> first = compose_poses(odom_.front(), beam_.front());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Pose<double> g = between(first, compose_poses(odom_[i], beam_[i]));
    out[i].motion = {g.x, g.y, g.theta};
  }
  out.front().motion = {0, 0, 0};
  return out;
}

SessionAnswer Session::localize(const LocalizeOptions& options) const {
  if (readings_.empty()) throw InvalidMeasurement("session: no reading yet");
  SessionAnswer a;
  a.result = localizer_->localize(measurements(), options);
  // The base now, from the sensor's pose at the first reading.
  const Pose<double> to_base = between(compose_poses(odom_.front(), beam_.front()), odom_.back());
  for (const Estimate& e : a.result.estimates) {
    BaseHypothesis h;
    h.pose = compose_poses(e.pose, to_base);
    h.loss = e.loss;
    h.voxels = e.voxels;
    const auto& b = e.box;  // x0, x1, y0, y1, θ0, θ1 of the sensor at the first reading
    const std::array<double, 4> arc = arc_box(to_base.x, to_base.y, b[4], b[5]);
    h.box = {b[0] + arc[0], b[1] + arc[1], b[2] + arc[2], b[3] + arc[3], b[4] + to_base.theta, b[5] + to_base.theta};
    const double vx = (b[1] - b[0]) * (b[1] - b[0]) / 12, vy = (b[3] - b[2]) * (b[3] - b[2]) / 12,
                 vt = (b[5] - b[4]) * (b[5] - b[4]) / 12;
    const double c = std::cos(e.pose.theta), s = std::sin(e.pose.theta);
    const double jx = -s * to_base.x - c * to_base.y, jy = c * to_base.x - s * to_base.y;  // d(R(θ)·t)/dθ
    h.covariance = {vx + jx * jx * vt, jx * jy * vt, jx * vt, jx * jy * vt, vy + jy * jy * vt, jy * vt, jx * vt, jy * vt, vt};
    a.hypotheses.push_back(h);
  }
  return a;
}

}  // namespace fdml
