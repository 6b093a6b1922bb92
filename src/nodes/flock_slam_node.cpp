// flock_slam_node: single-agent SLAM for one robot on a live ROS system.
#include <ros/ros.h>

#include "flock_slam/ros/node_main.h"
#include "flock_slam/ros/slam_node.h"

int main(int argc, char** argv) {
  return flock_slam::ros_bridge::run_node(argc, argv, "flock_slam", "flock_slam_node", [] {
    flock_slam::ros_bridge::SlamNode node{ros::NodeHandle(), ros::NodeHandle("~")};
    ros::spin();
  });
}
