// rostest: the shipped simulated bag played by `rosbag play --clock` gives a
// live system what a robot would: scans with the documented beam count and
// a tf tree in which every scan can be placed in its odom frame at its stamp.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <vector>

#include "rostest_util.h"

TEST(Playback, ScansHaveATransformToOdomAtTheirStamps) {
  ros::NodeHandle nh;
  tf2_ros::Buffer buffer;
  tf2_ros::TransformListener listener(buffer);
  std::vector<sensor_msgs::LaserScan::ConstPtr> scans;
  ros::Subscriber sub = nh.subscribe<sensor_msgs::LaserScan>(
      "/robot1/scan", 100, [&scans](const sensor_msgs::LaserScan::ConstPtr& msg) { scans.push_back(msg); });
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(60.0);
  while (scans.size() < 60 && ros::WallTime::now() < deadline) {
    ros::spinOnce();
    ros::WallDuration(0.01).sleep();
  }
  ASSERT_GE(scans.size(), 60u) << "no scans from the played bag";
  EXPECT_TRUE(ros::Time::isSimTime()) << "use_sim_time should be on while a bag plays with --clock";
  int placed = 0;
  // The newest scans may be ahead of the odometry the listener has seen: skip them.
  for (std::size_t i = 10; i + 10 < scans.size(); ++i) {
    const auto& scan = scans[i];
    EXPECT_EQ(scan->ranges.size(), 1040u);
    EXPECT_EQ(scan->header.frame_id, "robot1/laser");
    std::string error;
    if (buffer.canTransform("robot1/odom", scan->header.frame_id, scan->header.stamp, ros::Duration(1.0), &error)) {
      ++placed;
    } else {
      ADD_FAILURE() << "scan at " << scan->header.stamp << ": " << error;
    }
  }
  EXPECT_GE(placed, 30);
}

int main(int argc, char** argv) { return flock_slam::testing::run_rostest(argc, argv, "playback_test"); }
