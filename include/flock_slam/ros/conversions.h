// Conversions between ROS messages and the core's types (src/ros is the only
// place that knows both). Stamps become integer nanoseconds, transforms and
// poses become SE(2) (roll, pitch and z are dropped).
#pragma once

#include <geometry_msgs/Pose.h>
#include <geometry_msgs/Transform.h>
#include <ros/time.h>
#include <sensor_msgs/LaserScan.h>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/geometry/pose2.h"

namespace flock_slam::ros_bridge {

inline geometry::StampNs to_stamp(const ros::Time& time) {
  return static_cast<geometry::StampNs>(time.toNSec());
}
inline ros::Time to_ros_time(geometry::StampNs stamp_ns) {
  ros::Time time;
  time.fromNSec(static_cast<std::uint64_t>(stamp_ns));
  return time;
}

geometry::Pose2 to_pose2(const geometry_msgs::Transform& transform);
geometry::Pose2 to_pose2(const geometry_msgs::Pose& pose);
geometry_msgs::Transform to_transform(const geometry::Pose2& pose);
geometry_msgs::Pose to_pose_msg(const geometry::Pose2& pose);

// The one layout check of a LaserScan message (geometry::check_scan_layout),
// for every entry point: kNone, or the defect with its sentence in *why.
geometry::ScanDefect check_scan(const sensor_msgs::LaserScan& msg, std::string* why);

// Throws std::invalid_argument (with the frame id) on inconsistent limits;
// NaN/inf/out-of-range beams are kept and classified, never dropped.
geometry::LaserScan from_msg(const sensor_msgs::LaserScan& msg, const geometry::Pose2& mount);

}  // namespace flock_slam::ros_bridge
