#pragma once
/// \file
/// Readings as a robot takes them (DESIGN §1 in the robot's terms): odometry poses of the base
/// and a fixed sensor mounting in, hypotheses of the base out. What a ROS node (or any other
/// driver) calls; REP-103 frames and units: metres, radians, x forward, y left, θ
/// counter-clockwise.
#include <array>
#include <cstddef>
#include <limits>
#include <vector>

#include "fdml/geometry/pose.hpp"
#include "fdml/localize/localizer.hpp"

namespace fdml {

/// SE(2) product a·b: the pose b, given in a's frame, in a's parent frame (= compose(a, b)).
Pose<double> compose_poses(const Pose<double>& a, const Pose<double>& b);
/// The inverse transform: compose_poses(a, inverse(a)) is the identity (up to rounding).
Pose<double> inverse(const Pose<double>& a);
/// a⁻¹·b: the pose b in a's frame (so compose_poses(a, between(a, b)) = b).
Pose<double> between(const Pose<double>& a, const Pose<double>& b);

/// One hypothesis of the robot base: a component of the certified cloud, carried to the base.
struct BaseHypothesis {
  Pose<double> pose;  ///< the component's estimate, as the base's pose in the map now
  /// A box that holds the base's pose now for every sensor pose of the component's certified
  /// box: x, y ranges and a θ range (θ max may exceed π when it wraps).
  std::array<double, 6> box{};
  /// Row-major 3 × 3 covariance of (x, y, θ): the sensor pose uniform over its certified box,
  /// carried to the base to first order.
  std::array<double, 9> covariance{};
  double loss = 0;
  std::size_t voxels = 0;
};

struct SessionAnswer {
  Result result;  ///< of the sensor's pose at the first reading
  std::vector<BaseHypothesis> hypotheses;  ///< in the order of result.estimates
};

/// Collects readings with the odometry of the base at each, and localizes the base.
/// The odometry frame is arbitrary (only motions between readings count); the answer gives the
/// base's pose in the map at the latest reading.
class Session {
 public:
  /// `mounting`: the sensor's pose in the base frame (base_link → sensor).
  explicit Session(const Localizer& localizer, Pose<double> mounting = {});

  /// A reading taken with the base at `odom` (odom → base_link). `range` in metres, or NaN or
  /// ±∞ for no return (then `max_range` is the sensor's range, as ROS's range_max). A tolerance
  /// of NaN takes LocalizeOptions::tolerance.
  /// \throws InvalidMeasurement for a pose that is not finite or a range ≤ 0.
  void add(const Pose<double>& odom, double range, double tolerance = std::numeric_limits<double>::quiet_NaN(),
           double max_range = std::numeric_limits<double>::infinity());
  /// A reading along a beam at `beam_angle` (radians, counter-clockwise) from the sensor's
  /// heading, as one of a LaserScan's beams (angle_min + i·angle_increment); otherwise as add.
  void add_beam(const Pose<double>& odom, double beam_angle, double range,
                double tolerance = std::numeric_limits<double>::quiet_NaN(),
                double max_range = std::numeric_limits<double>::infinity());
  std::size_t size() const { return odom_.size(); }
  const Localizer& localizer() const { return *localizer_; }
  void clear();
  /// The readings as the localizer takes them: each motion from the sensor's pose at the first
  /// reading, in its frame.
  std::vector<Measurement> measurements() const;
  /// \throws InvalidMeasurement when there is no reading, as Localizer::localize otherwise.
  SessionAnswer localize(const LocalizeOptions& options) const;

 private:
  const Localizer* localizer_;
  Pose<double> mounting_;
  std::vector<Pose<double>> odom_;
  std::vector<Pose<double>> beam_;  // the beam's pose in the base frame: mounting · rotation
  std::vector<Measurement> readings_;
};

}  // namespace fdml
