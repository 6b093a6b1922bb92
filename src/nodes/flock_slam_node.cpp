// flock_slam_node: single-agent SLAM for one robot on a live ROS system.
#include <ros/ros.h>

#include "flock_slam/ros/slam_node.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "flock_slam");
  try {
    flock_slam::ros_bridge::SlamNode node{ros::NodeHandle(), ros::NodeHandle("~")};
    ros::spin();
  } catch (const std::exception& error) {
    ROS_FATAL("flock_slam: %s", error.what());
    return 1;
  }
  return 0;
}
