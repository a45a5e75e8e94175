#pragma once
/// \file
/// What the ROS 1 node and the bag reader need of fdml, in types of the standard library only:
/// ROS 1's generated message headers do not compile as C++20 (std::allocator<void>::rebind), so
/// the files that include them are C++17 and reach fdml through this header. A ROS 2 node would
/// call fdml::Session directly.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace fdml::ros_bridge {

struct Pose2 {
  double x = 0, y = 0, theta = 0;
};

/// A nav_msgs/OccupancyGrid's content: `data` row-major from the cell at the origin, rows along
/// +y (ROS order), values −1 (unknown) or 0–100 (occupancy in percent).
struct GridMessage {
  int width = 0, height = 0;
  double resolution = 0;
  Pose2 origin;
  std::vector<std::int8_t> data;
  std::string name = "map";
  /// A cell is free at or below free_thresh·100, occupied at or above occupied_thresh·100, and
  /// unknown otherwise and at −1. The defaults read what map_server publishes from a YAML (0 for
  /// its free pixels, 100 for its occupied ones, −1 or 1–99 for the rest) as the YAML reader reads
  /// that YAML; a SLAM map of probabilities may want others (map_server's 0.196 and 0.65).
  double occupied_thresh = 1.0, free_thresh = 0.0;
};

struct Settings {
  int resolution = 256;
  double tolerance = 0.02;  ///< metres, each reading
  std::string unknown = "may-be-free";
  std::string thin_walls = "may-have-gaps";
  /// Metres the sensor keeps from every obstacle: the robot's radius less the sensor's offset
  /// from the base's centre (OccupancyOptions::clearance); 0: no bound.
  double clearance = 0;
  int max_outliers = 0;
  double time_budget_ms = 20000;
};

struct Hypothesis {
  Pose2 pose;                       ///< the base in the map frame, at the latest reading
  std::array<double, 9> covariance{};  ///< row-major (x, y, θ)
  /// The certified box of the base now: x, y and θ ranges (θ max may exceed π when it wraps).
  std::array<double, 6> box{};
  double loss = 0;
  std::size_t voxels = 0;
};

struct Answer {
  std::string status;  ///< unique, ambiguous, inconsistent, budget_exceeded
  std::vector<Hypothesis> hypotheses;
  double ms = 0;
  std::string summary;  ///< one line for logs and ~status
};

/// A map, and the readings of one localization. \throws std::runtime_error with fdml's message.
class Localization {
 public:
  Localization(const GridMessage& map, const Settings& settings);
  /// A map file (.yaml, .poly, .wkt, or a bundled scene's name), as the command line reads it.
  Localization(const std::string& map_file, const Settings& settings);
  ~Localization();
  Localization(Localization&&) noexcept;
  Localization& operator=(Localization&&) noexcept;

  /// Forgets the readings; `mounting` is the sensor's pose in the base frame.
  void start(const Pose2& mounting);
  /// A beam at `beam_angle` from the sensor's heading, the base at `odom`; a range of +∞ or
  /// above range_max is no return (REP 117). \throws std::runtime_error for NaN or a range ≤ 0
  /// (the caller drops REP 117's invalid beams).
  void add_beam(const Pose2& odom, double beam_angle, double range, double range_max);
  std::size_t size() const;
  Answer localize() const;
  /// Where the answers assume the robot stands, in words.
  std::string positions() const;
  /// Builds what the first answer would otherwise wait for (the map's index of edge lists, or
  /// reads it from `cache`: a file, "" for none, Localizer::map_index; and the cell masks at the
  /// node's resolution, Localizer::prepare), and says what the index cost.
  std::string prepare(const std::string& cache = "") const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// k beam indices spread evenly over a scan of n beams (fewer when n < k); first at index 0.
std::vector<int> pick_beams(int n, int k);

/// REP 117: a range is a reading when it is +∞ (no return) or at least range_min; −∞ and NaN
/// are not readings.
bool usable_range(float range, float range_min);
/// The beams of a scan to read for the indices `wanted` (any order; those outside the scan are
/// skipped): each, in increasing order, becomes the first usable beam at or after it and after the
/// beam taken before it. Fewer when the scan runs out.
std::vector<int> usable_beams(const std::vector<float>& ranges, float range_min, std::vector<int> wanted);
/// The index of the beam straight ahead (angle nearest 0) if it is a usable reading, else −1.
int usable_beam_ahead(const std::vector<float>& ranges, float range_min, double angle_min, double angle_increment);
/// Whether the heading `to` is at least `step` away from `from`, the short way round.
bool turned_by(double from, double to, double step);
/// Seconds after a LaserScan's stamp at which beam j was measured: j·time_increment, as the
/// scanner sweeps (REP-117); 0 for a time_increment that is not a positive number, and at most
/// 60 s, so that a malformed message cannot overflow a ros::Duration.
double beam_delay(double time_increment, int j);

}  // namespace fdml::ros_bridge
