// fdml_node: certified global localization for a ROS 1 robot, the answer AMCL cannot give at
// start-up or after a kidnapping. A thin adapter: ROS messages and tf in, fdml::Session (through
// ros/bridge.hpp) in the middle, a PoseArray of every hypothesis and, when the answer is unique,
// an initialpose for AMCL out. C++17, because ROS 1's message headers are.
#include <geometry_msgs/PoseArray.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <nav_msgs/OccupancyGrid.h>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/Range.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_msgs/String.h>
#include <std_srvs/Trigger.h>
#include <tf2/utils.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <optional>

#include "ros/bridge.hpp"
#include "ros/ros_pose.hpp"

namespace {

using fdml::ros_bridge::Pose2;

using fdml::ros_bridge::pose_of;

geometry_msgs::Pose to_msg(const Pose2& p) {
  geometry_msgs::Pose m;
  m.position.x = p.x;
  m.position.y = p.y;
  m.orientation.z = std::sin(p.theta / 2);
  m.orientation.w = std::cos(p.theta / 2);
  return m;
}

struct Reading {
  Pose2 odom, mounting;
  double beam_angle = 0, range = 0, range_max = 0;
  ros::Time stamp;
};

class FdmlNode {
 public:
  FdmlNode() : listener_(tf_) {
    pnh_.param<std::string>("mode", mode_, "scan");
    pnh_.param("beams", beams_, 6);
    pnh_.param("beam_indices", beam_indices_, std::vector<int>{});  // scan mode: these beams instead of `beams` spread evenly
    pnh_.param("turn_step", turn_step_, M_PI / 4);
    pnh_.param("collect_timeout", collect_timeout_, 60.0);
    pnh_.param<std::string>("base_frame", base_frame_, "base_link");
    pnh_.param<std::string>("odom_frame", odom_frame_, "odom");
    pnh_.param("publish_initialpose", publish_initialpose_, true);
    pnh_.param("resolution", settings_.resolution, 256);
    pnh_.param("tolerance", settings_.tolerance, 0.02);
    pnh_.param<std::string>("unknown", settings_.unknown, "may-be-free");
    pnh_.param<std::string>("thin_walls", settings_.thin_walls, "may-have-gaps");
    pnh_.param("clearance", settings_.clearance, 0.0);
    pnh_.param("max_outliers", settings_.max_outliers, 0);
    pnh_.param("time_budget_ms", settings_.time_budget_ms, 20000.0);
    pnh_.param("map_index_cache", map_index_cache_, std::string());  // a file for the map's index: read, or built and saved
    pnh_.param("occupied_thresh", occupied_thresh_, 1.0);  // map_server publishes 100 for occupied pixels
    pnh_.param("free_thresh", free_thresh_, 0.0);          // and 0 for free ones
    if (!(free_thresh_ >= 0 && free_thresh_ < occupied_thresh_ && occupied_thresh_ <= 1)) {
      ROS_FATAL("fdml_node: need 0 <= ~free_thresh < ~occupied_thresh <= 1, found %g and %g", free_thresh_, occupied_thresh_);
      ros::shutdown();
      return;
    }
    if (mode_ != "scan" && mode_ != "turn") {
      ROS_FATAL("fdml_node: ~mode must be scan or turn, found '%s'", mode_.c_str());
      ros::shutdown();
      return;
    }
    hypotheses_pub_ = pnh_.advertise<geometry_msgs::PoseArray>("hypotheses", 1, true);
    boxes_pub_ = pnh_.advertise<std_msgs::Float64MultiArray>("hypothesis_boxes", 1, true);
    status_pub_ = pnh_.advertise<std_msgs::String>("status", 1, true);
    initialpose_pub_ = nh_.advertise<geometry_msgs::PoseWithCovarianceStamped>("initialpose", 1);
    map_sub_ = nh_.subscribe("map", 1, &FdmlNode::on_map, this);
    scan_sub_ = nh_.subscribe("scan", 5, &FdmlNode::on_scan, this);
    range_sub_ = nh_.subscribe("range", 5, &FdmlNode::on_range, this);
    // Private: AMCL advertises its own global_localization (which scatters its particles).
    service_ = pnh_.advertiseService("global_localization", &FdmlNode::on_service, this);
    publish_status("waiting for a map");
  }

 private:
  void publish_status(const std::string& s) {
    std_msgs::String m;
    m.data = s;
    status_pub_.publish(m);
    ROS_INFO("fdml_node: %s", s.c_str());
  }

  void on_map(const nav_msgs::OccupancyGrid::ConstPtr& msg) {
    fdml::ros_bridge::GridMessage g;
    g.width = static_cast<int>(msg->info.width);
    g.height = static_cast<int>(msg->info.height);
    g.resolution = msg->info.resolution;
    g.origin = pose_of(msg->info.origin);
    g.data = msg->data;
    g.name = "map (" + msg->header.frame_id + ")";
    g.occupied_thresh = occupied_thresh_;
    g.free_thresh = free_thresh_;
    try {
      auto loc = std::make_unique<fdml::ros_bridge::Localization>(g, settings_);
      const std::string prepared = loc->prepare(map_index_cache_);
      std::lock_guard<std::mutex> lock(localizer_mutex_);
      localization_ = std::move(loc);
      map_frame_ = msg->header.frame_id.empty() ? "map" : msg->header.frame_id;
      publish_status("map " + std::to_string(g.width) + " x " + std::to_string(g.height) + " at " +
                     std::to_string(g.resolution) + " m; positions: " + localization_->positions() + "; " + prepared);
    } catch (const std::exception& e) {
      publish_status(std::string("map refused: ") + e.what());
    }
  }

  std::optional<Pose2> lookup(const std::string& target, const std::string& source, const ros::Time& stamp) {
    try {
      return pose_of(tf_.lookupTransform(target, source, stamp, ros::Duration(0.5)).transform);
    } catch (const tf2::TransformException& e) {
      ROS_WARN_THROTTLE(5, "fdml_node: no transform %s -> %s: %s", target.c_str(), source.c_str(), e.what());
      return std::nullopt;
    }
  }

  // In turn mode a reading is kept when the base has turned by turn_step since the last one kept.
  bool keep_turn_reading(const Pose2& odom) {
    return readings_.empty() || fdml::ros_bridge::turned_by(readings_.back().odom.theta, odom.theta, turn_step_);
  }

  void on_scan(const sensor_msgs::LaserScan::ConstPtr& s) {
    std::unique_lock<std::mutex> lock(collect_mutex_);
    if (!collecting_) return;
    const auto mounting = lookup(base_frame_, s->header.frame_id, s->header.stamp);
    if (!mounting) return;
    const int n = static_cast<int>(s->ranges.size());
    // A scanner sweeps while the base moves: each beam takes the odometry of its own time.
    const auto beam_time = [&](int j) {
      return s->header.stamp + ros::Duration(fdml::ros_bridge::beam_delay(s->time_increment, j));
    };
    if (mode_ == "scan") {
      const auto wanted = beam_indices_.empty() ? fdml::ros_bridge::pick_beams(n, beams_) : beam_indices_;
      std::vector<Reading> taken;
      for (const int j : fdml::ros_bridge::usable_beams(s->ranges, s->range_min, wanted)) {
        const auto odom = lookup(odom_frame_, base_frame_, beam_time(j));
        if (!odom) return;  // the next scan, then
        taken.push_back({*odom, *mounting, s->angle_min + j * s->angle_increment, s->ranges[j], s->range_max, beam_time(j)});
      }
      readings_ = std::move(taken);
      collecting_ = false;
    } else {
      const int j = fdml::ros_bridge::usable_beam_ahead(s->ranges, s->range_min, s->angle_min, s->angle_increment);
      if (j < 0) return;
      const auto odom = lookup(odom_frame_, base_frame_, beam_time(j));
      if (!odom || !keep_turn_reading(*odom)) return;
      readings_.push_back({*odom, *mounting, s->angle_min + j * s->angle_increment, s->ranges[j], s->range_max, beam_time(j)});
      if (static_cast<int>(readings_.size()) >= beams_) collecting_ = false;
    }
    if (!collecting_) collected_.notify_all();
  }

  void on_range(const sensor_msgs::Range::ConstPtr& r) {
    std::unique_lock<std::mutex> lock(collect_mutex_);
    if (!collecting_ || mode_ != "turn" || !fdml::ros_bridge::usable_range(r->range, r->min_range)) return;
    const auto mounting = lookup(base_frame_, r->header.frame_id, r->header.stamp);
    const auto odom = lookup(odom_frame_, base_frame_, r->header.stamp);
    if (!mounting || !odom || !keep_turn_reading(*odom)) return;
    readings_.push_back({*odom, *mounting, 0.0, r->range, r->max_range, r->header.stamp});
    if (static_cast<int>(readings_.size()) >= beams_) {
      collecting_ = false;
      collected_.notify_all();
    }
  }

  bool on_service(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    std::unique_lock<std::mutex> busy(localizer_mutex_, std::try_to_lock);
    if (!busy.owns_lock()) {
      res.success = false;
      res.message = "a global localization is already running";
      return true;
    }
    if (!localization_) {
      res.success = false;
      res.message = "no map received on " + map_sub_.getTopic();
      publish_status(res.message);
      return true;
    }
    std::vector<Reading> got;
    {
      std::unique_lock<std::mutex> lock(collect_mutex_);
      readings_.clear();
      collecting_ = true;
      publish_status(mode_ == "scan" ? "waiting for a scan" : "collecting readings while the robot turns");
      collected_.wait_for(lock, std::chrono::duration<double>(collect_timeout_), [&] { return !collecting_; });
      collecting_ = false;
      got.swap(readings_);
    }
    if (got.empty() || (mode_ == "turn" && static_cast<int>(got.size()) < beams_)) {
      res.success = false;
      res.message = "timed out after " + std::to_string(collect_timeout_) + " s with " + std::to_string(got.size()) +
                    " readings (is the robot turning, and are scan/range and tf published?)";
      publish_status(res.message);
      return true;
    }
    try {
      localization_->start(got.front().mounting);
      for (const Reading& r : got) localization_->add_beam(r.odom, r.beam_angle, r.range, r.range_max);
      const fdml::ros_bridge::Answer a = localization_->localize();
      publish_answer(a, got.back());
      res.success = a.status == "unique" || a.status == "ambiguous";
      res.message = a.summary;
    } catch (const std::exception& e) {
      res.success = false;
      res.message = e.what();
    }
    publish_status(res.message);
    return true;
  }

  // Hypotheses are of the base at the latest reading, in the map frame; `odom` is at that reading.
  void publish_answer(const fdml::ros_bridge::Answer& a, const Reading& last) {
    geometry_msgs::PoseArray poses;
    poses.header.frame_id = map_frame_;
    poses.header.stamp = last.stamp;
    for (const auto& h : a.hypotheses) poses.poses.push_back(to_msg(h.pose));
    hypotheses_pub_.publish(poses);
    // One row per hypothesis, in the PoseArray's order: the box that holds the base for every pose
    // of the component's certified box (PoseArray has no room for it).
    std_msgs::Float64MultiArray boxes;
    boxes.layout.dim.resize(2);
    boxes.layout.dim[0].label = "hypotheses";
    boxes.layout.dim[0].size = static_cast<std::uint32_t>(a.hypotheses.size());
    boxes.layout.dim[0].stride = static_cast<std::uint32_t>(6 * a.hypotheses.size());
    boxes.layout.dim[1].label = "xmin,xmax,ymin,ymax,thetamin,thetamax";
    boxes.layout.dim[1].size = boxes.layout.dim[1].stride = 6;
    for (const auto& h : a.hypotheses) boxes.data.insert(boxes.data.end(), h.box.begin(), h.box.end());
    boxes_pub_.publish(boxes);
    if (a.status != "unique" || !publish_initialpose_ || a.hypotheses.empty()) return;
    geometry_msgs::PoseWithCovarianceStamped init;
    init.header = poses.header;
    init.pose.pose = poses.poses.front();
    const auto& c = a.hypotheses.front().covariance;  // (x, y, θ) into (x, y, z, roll, pitch, yaw)
    const int at[3] = {0, 1, 5};
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) init.pose.covariance[6 * at[r] + at[k]] = c[3 * r + k];
    initialpose_pub_.publish(init);
  }

  ros::NodeHandle nh_, pnh_{"~"};
  tf2_ros::Buffer tf_;
  tf2_ros::TransformListener listener_;
  ros::Publisher hypotheses_pub_, boxes_pub_, status_pub_, initialpose_pub_;
  ros::Subscriber map_sub_, scan_sub_, range_sub_;
  ros::ServiceServer service_;

  std::string mode_, base_frame_, odom_frame_, map_frame_ = "map";
  int beams_ = 6;
  std::vector<int> beam_indices_;
  double turn_step_ = M_PI / 4, collect_timeout_ = 60, occupied_thresh_ = 1.0, free_thresh_ = 0.0;
  std::string map_index_cache_;
  bool publish_initialpose_ = true;
  fdml::ros_bridge::Settings settings_;

  std::mutex localizer_mutex_;  // the map's localizer: one global localization at a time
  std::unique_ptr<fdml::ros_bridge::Localization> localization_;
  std::mutex collect_mutex_;
  std::condition_variable collected_;
  bool collecting_ = false;
  std::vector<Reading> readings_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "fdml_node");
  FdmlNode node;
  ros::AsyncSpinner spinner(3);  // scans arrive while the service waits for them
  spinner.start();
  ros::waitForShutdown();
  return 0;
}
