#pragma once
// The bridge's reading of a nav_msgs/OccupancyGrid (C++20 side, for bridge.cpp and its test).
#include "fdml/geometry/map_interval.hpp"
#include "ros/bridge.hpp"

namespace fdml::ros_bridge {

/// The message's cells as fdml reads a map_server grid: row 0 at the top, cells classified by
/// the message's thresholds (GridMessage). \throws std::runtime_error for a malformed message.
OccupancyGrid to_occupancy_grid(const GridMessage& m);

}  // namespace fdml::ros_bridge
