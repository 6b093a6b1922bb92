// scan_filter_node: the correlation filter in front of any SLAM (gmapping,
// Cartographer, slam_toolbox): relays scan_in to scan_out, dropping redundant
// scans, and publishes its statistics. Travel per scan comes from tf
// odom -> base_link when available (for the automatic window).
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <std_msgs/String.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <cstdio>

#include "flock_slam/filter/correlation_filter.h"
#include "flock_slam/ros/conversions.h"
#include "flock_slam/ros/node_main.h"
#include "flock_slam/slam/config.h"

namespace {

using flock_slam::geometry::Pose2;

class ScanFilterNode {
 public:
  ScanFilterNode(ros::NodeHandle nh, ros::NodeHandle pnh) : listener_(buffer_) {
    std::string config_file;
    pnh.param("config_file", config_file, config_file);
    pnh.param("odom_frame", odom_frame_, std::string("odom"));
    pnh.param("base_frame", base_frame_, std::string("base_link"));
    const flock_slam::slam::SlamConfig config =
        config_file.empty() ? flock_slam::slam::SlamConfig() : flock_slam::slam::load_slam_config(config_file);
    filter_ = std::make_unique<flock_slam::filter::CorrelationFilter>(config.correlation_filter);
    out_ = nh.advertise<sensor_msgs::LaserScan>("scan_out", 10);
    stats_ = pnh.advertise<std_msgs::String>("statistics", 1, true);
    decisions_ = pnh.advertise<std_msgs::String>("decisions", 50);
    sub_ = nh.subscribe("scan_in", 50, &ScanFilterNode::on_scan, this);
    ROS_INFO("scan_filter: %s -> %s, %s histogram, %d bins, window %d, P_pair %.3f, P_common %.3f",
             sub_.getTopic().c_str(), out_.getTopic().c_str(), flock_slam::filter::to_string(config.correlation_filter.kind),
             config.correlation_filter.bins, config.correlation_filter.window, config.correlation_filter.p_pair,
             config.correlation_filter.p_common);
  }

 private:
  void on_scan(const sensor_msgs::LaserScan::ConstPtr& msg) {
    // The same layout check as the SLAM node's and the bag reader's: a scan
    // it refuses is passed through untouched (the filter is no judge of what
    // the SLAM downstream accepts) and counted.
    std::string why;
    const flock_slam::geometry::ScanDefect defect = flock_slam::ros_bridge::check_scan(*msg, &why);
    if (defect != flock_slam::geometry::ScanDefect::kNone) {
      refused_.add(defect, why);
      ROS_WARN_THROTTLE(2.0, "scan_filter: scan passed through unfiltered (%s): %s", flock_slam::geometry::to_string(defect),
                        why.c_str());
      out_.publish(msg);
      return;
    }
    const flock_slam::geometry::LaserScan scan = flock_slam::ros_bridge::from_msg(*msg, Pose2());
    double travel = -1.0;
    double turn = 0.0;
    // Never wait for tf: under sim time a wait with a timeout lasts until the
    // clock moves on, and when a bag ends it never does (the last scan would
    // hang). Odometry at the scan's stamp if it is in, else the latest.
    ros::Time at = msg->header.stamp;
    if (!buffer_.canTransform(odom_frame_, base_frame_, at)) at = ros::Time(0);
    if (buffer_.canTransform(odom_frame_, base_frame_, at)) {
      const Pose2 odom = flock_slam::ros_bridge::to_pose2(buffer_.lookupTransform(odom_frame_, base_frame_, at).transform);
      if (have_odom_) {
        const Pose2 step = last_odom_.between(odom);
        travel = step.translation_norm();
        turn = step.theta();
      }
      last_odom_ = odom;
      have_odom_ = true;
    }
    const flock_slam::filter::Decision d = filter_->decide(scan, travel, turn);
    ++seen_;
    if (d.keep) {
      out_.publish(msg);
    } else {
      ++dropped_;
    }
    char text[256];
    std::snprintf(text, sizeof(text), "%u.%09u %s %s (min P_pair %.4f, P_common %.4f, corridor %.2f, k %d)",
                  msg->header.stamp.sec, msg->header.stamp.nsec, d.keep ? "kept" : "dropped", d.rule.c_str(), d.min_pair, d.common,
                  d.corridor, d.window);
    std_msgs::String decision;
    decision.data = text;
    decisions_.publish(decision);
    if (seen_ % 20 == 0) {
      std_msgs::String stats;
      std::snprintf(text, sizeof(text), "seen %zu, dropped %zu (%.1f %%)", seen_, dropped_, 100.0 * dropped_ / seen_);
      stats.data = text;
      if (refused_.total() > 0) stats.data += "; passed through unchecked: " + refused_.summary();
      stats_.publish(stats);
    }
  }

  tf2_ros::Buffer buffer_;
  tf2_ros::TransformListener listener_;
  std::unique_ptr<flock_slam::filter::CorrelationFilter> filter_;
  ros::Publisher out_, stats_, decisions_;
  ros::Subscriber sub_;
  std::string odom_frame_, base_frame_;
  Pose2 last_odom_;
  bool have_odom_ = false;
  std::size_t seen_ = 0, dropped_ = 0;
  flock_slam::geometry::ScanDefectLog refused_;
};

}  // namespace

int main(int argc, char** argv) {
  return flock_slam::ros_bridge::run_node(argc, argv, "scan_filter", "scan_filter_node", [] {
    ScanFilterNode node{ros::NodeHandle(), ros::NodeHandle("~")};
    ros::spin();
  });
}
