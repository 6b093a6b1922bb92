#include "flock_slam/ros/conversions.h"

#include <cmath>

namespace flock_slam::ros_bridge {
namespace {

geometry_msgs::Quaternion yaw_quaternion(double yaw_rad) {
  geometry_msgs::Quaternion q;
  q.z = std::sin(0.5 * yaw_rad);
  q.w = std::cos(0.5 * yaw_rad);
  return q;
}

}  // namespace

geometry::Pose2 to_pose2(const geometry_msgs::Transform& transform) {
  const auto& q = transform.rotation;
  return geometry::Pose2(transform.translation.x, transform.translation.y,
                         geometry::yaw_from_quaternion(q.x, q.y, q.z, q.w));
}

geometry::Pose2 to_pose2(const geometry_msgs::Pose& pose) {
  const auto& q = pose.orientation;
  return geometry::Pose2(pose.position.x, pose.position.y,
                         geometry::yaw_from_quaternion(q.x, q.y, q.z, q.w));
}

geometry_msgs::Transform to_transform(const geometry::Pose2& pose) {
  geometry_msgs::Transform transform;
  transform.translation.x = pose.x();
  transform.translation.y = pose.y();
  transform.rotation = yaw_quaternion(pose.theta());
  return transform;
}

geometry_msgs::Pose to_pose_msg(const geometry::Pose2& pose) {
  geometry_msgs::Pose msg;
  msg.position.x = pose.x();
  msg.position.y = pose.y();
  msg.orientation = yaw_quaternion(pose.theta());
  return msg;
}

geometry::ScanDefect check_scan(const sensor_msgs::LaserScan& msg, std::string* why) {
  geometry::ScanLayout layout;
  layout.frame_id = msg.header.frame_id;
  layout.angle_min_rad = msg.angle_min;
  layout.angle_max_rad = msg.angle_max;
  layout.angle_increment_rad = msg.angle_increment;
  layout.range_min_m = msg.range_min;
  layout.range_max_m = msg.range_max;
  layout.beams = msg.ranges.size();
  return geometry::check_scan_layout(layout, why);
}

geometry::LaserScan from_msg(const sensor_msgs::LaserScan& msg, const geometry::Pose2& mount) {
  return geometry::make_scan(to_stamp(msg.header.stamp), msg.header.frame_id, msg.angle_min,
                             msg.angle_increment, msg.range_min, msg.range_max, msg.ranges, mount);
}

}  // namespace flock_slam::ros_bridge
