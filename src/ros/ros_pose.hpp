#pragma once
// Poses of ROS messages in the plane (C++17, for the node and the bag reader).
#include <geometry_msgs/Pose.h>
#include <geometry_msgs/Transform.h>
#include <tf2/utils.h>

#include "ros/bridge.hpp"

namespace fdml::ros_bridge {

inline Pose2 pose_of(const geometry_msgs::Transform& t) { return {t.translation.x, t.translation.y, tf2::getYaw(t.rotation)}; }
inline Pose2 pose_of(const geometry_msgs::Pose& p) { return {p.position.x, p.position.y, tf2::getYaw(p.orientation)}; }

}  // namespace fdml::ros_bridge
