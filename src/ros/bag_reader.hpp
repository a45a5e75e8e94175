#pragma once
/// \file
/// Readings and motions from a recorded ROS 1 bag (`fdml localize --bag`), in types of the
/// standard library only (the reader itself is C++17, as ROS 1's headers are; see bridge.hpp).
#include <cstddef>
#include <string>
#include <vector>

#include "ros/bridge.hpp"

namespace fdml::ros_bridge {

struct BagOptions {
  std::string scan_topic = "/scan";  ///< sensor_msgs/LaserScan
  std::string odom_topic;            ///< nav_msgs/Odometry; empty: odom → base from /tf
  std::string base_frame = "base_link", odom_frame = "odom";
  /// scan: `beams` beams of one scan (the `scan_index`-th with a transform); turn: the beam
  /// straight ahead of each scan after the base has turned by `turn_step`, `beams` of them.
  std::string mode = "scan";
  int beams = 6;
  std::vector<int> beam_indices;  ///< scan mode: these beams instead of `beams` spread evenly
  int scan_index = 0;
  double turn_step = 0.7853981633974483;
};

struct BagReading {
  Pose2 odom;  ///< odom → base at the scan's stamp
  double beam_angle = 0, range = 0, range_max = 0;
  double stamp = 0;  ///< seconds
};

struct BagReadings {
  Pose2 mounting;  ///< base → sensor
  std::string sensor_frame;
  std::vector<BagReading> readings;
  std::size_t scans = 0;  ///< scans on the topic
};

/// \throws std::runtime_error naming the file and what is missing (topic, transform, readings).
BagReadings read_bag(const std::string& path, const BagOptions& options);

}  // namespace fdml::ros_bridge
