#include "ros/bag_reader.hpp"
#include "ros/ros_pose.hpp"

#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2/buffer_core.h>
#include <tf2/exceptions.h>
#include <tf2/utils.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

namespace fdml::ros_bridge {
namespace {

double wrapped(double a) { return std::atan2(std::sin(a), std::cos(a)); }  // for interpolation

struct OdomSample {
  double t;
  Pose2 pose;
};

// Odometry at time t, linear between the samples around it (angles the short way).
std::optional<Pose2> odom_at(const std::vector<OdomSample>& s, double t) {
  if (s.empty() || t < s.front().t || t > s.back().t) return std::nullopt;
  const auto hi = std::lower_bound(s.begin(), s.end(), t, [](const OdomSample& a, double v) { return a.t < v; });
  if (hi->t == t || hi == s.begin()) return hi->pose;
  const auto lo = hi - 1;
  const double u = (t - lo->t) / (hi->t - lo->t);
  return Pose2{lo->pose.x + u * (hi->pose.x - lo->pose.x), lo->pose.y + u * (hi->pose.y - lo->pose.y),
               wrapped(lo->pose.theta + u * wrapped(hi->pose.theta - lo->pose.theta))};
}

}  // namespace

BagReadings read_bag(const std::string& path, const BagOptions& o) {
  if (o.mode != "scan" && o.mode != "turn") throw std::runtime_error(path + ": bag mode must be scan or turn, found '" + o.mode + "'");
  if (o.beams < 1) throw std::runtime_error(path + ": at least one beam is needed");
  rosbag::Bag bag;
  try {
    bag.open(path, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(path + ": not a readable ROS 1 bag: " + e.what());
  }
  // Every transform of the bag, then the scans against them.
  tf2::BufferCore tf(ros::Duration(1e6));
  std::vector<OdomSample> odom;
  std::size_t transforms = 0;
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    if (m.getTopic() == "/tf" || m.getTopic() == "/tf_static") {
      if (const auto t = m.instantiate<tf2_msgs::TFMessage>())
        for (const auto& x : t->transforms) {
          tf.setTransform(x, "bag", m.getTopic() == "/tf_static");
          ++transforms;
        }
    } else if (!o.odom_topic.empty() && m.getTopic() == o.odom_topic) {
      if (const auto od = m.instantiate<nav_msgs::Odometry>())
        odom.push_back({od->header.stamp.toSec(), pose_of(od->pose.pose)});
    }
  }
  std::sort(odom.begin(), odom.end(), [](const OdomSample& a, const OdomSample& b) { return a.t < b.t; });
  if (!o.odom_topic.empty() && odom.empty()) throw std::runtime_error(path + ": no nav_msgs/Odometry on " + o.odom_topic);

  BagReadings out;
  int with_transform = 0;
  std::string why;
  for (const rosbag::MessageInstance& m : rosbag::View(bag, rosbag::TopicQuery(o.scan_topic))) {
    const auto s = m.instantiate<sensor_msgs::LaserScan>();
    if (!s) throw std::runtime_error(path + ": " + o.scan_topic + " does not hold sensor_msgs/LaserScan");
    ++out.scans;
    if (o.mode == "scan" && !out.readings.empty()) continue;
    // The scanner sweeps while the base moves: each beam takes the odometry of its own time.
    const auto beam_time = [&](int j) { return s->header.stamp + ros::Duration(beam_delay(s->time_increment, j)); };
    const auto base_at = [&](const ros::Time& t) -> std::optional<Pose2> {
      try {
        if (o.odom_topic.empty()) return pose_of(tf.lookupTransform(o.odom_frame, o.base_frame, t).transform);
        if (auto b = odom_at(odom, t.toSec())) return b;
        why = "the scan at " + std::to_string(t.toSec()) + " s is outside the odometry's time span";
      } catch (const tf2::TransformException& e) {
        why = e.what();
      }
      return std::nullopt;
    };
    std::optional<Pose2> mounting;
    try {
      mounting = pose_of(tf.lookupTransform(o.base_frame, s->header.frame_id, s->header.stamp).transform);
    } catch (const tf2::TransformException& e) {
      why = e.what();
    }
    if (!mounting || !base_at(s->header.stamp)) continue;
    const int n = static_cast<int>(s->ranges.size());
    std::vector<BagReading> taken;
    if (o.mode == "scan") {
      if (with_transform++ < o.scan_index) continue;
      const std::vector<int> wanted = o.beam_indices.empty() ? pick_beams(n, o.beams) : o.beam_indices;
      for (const int i : wanted)
        if (i < 0 || i >= n) throw std::runtime_error(path + ": beam index " + std::to_string(i) + " is outside the scan's " +
                                                      std::to_string(n) + " beams");
      const std::vector<int> usable = usable_beams(s->ranges, s->range_min, wanted);
      for (const int j : usable) {
        const auto base = base_at(beam_time(j));
        if (!base) break;
        taken.push_back({*base, s->angle_min + j * s->angle_increment, s->ranges[j], s->range_max, beam_time(j).toSec()});
      }
      if (taken.size() < usable.size()) continue;  // a beam outside the odometry: the next scan
    } else {
      const int j = usable_beam_ahead(s->ranges, s->range_min, s->angle_min, s->angle_increment);
      if (j < 0) continue;
      const auto base = base_at(beam_time(j));
      if (!base || (!out.readings.empty() && !turned_by(out.readings.back().odom.theta, base->theta, o.turn_step))) continue;
      taken.push_back({*base, s->angle_min + j * s->angle_increment, s->ranges[j], s->range_max, beam_time(j).toSec()});
    }
    if (out.readings.empty()) {
      out.mounting = *mounting;
      out.sensor_frame = s->header.frame_id;
    }
    out.readings.insert(out.readings.end(), taken.begin(), taken.end());
    if (o.mode == "turn" && static_cast<int>(out.readings.size()) == o.beams) break;
  }
  if (out.scans == 0) throw std::runtime_error(path + ": no message on " + o.scan_topic);
  if (out.readings.empty())
    throw std::runtime_error(path + ": no scan on " + o.scan_topic + " with its transforms (" + std::to_string(transforms) +
                             " transforms in /tf and /tf_static)" + (why.empty() ? "" : ": " + why));
  return out;
}

}  // namespace fdml::ros_bridge
