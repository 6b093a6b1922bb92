// flock_dds_link: one robot's bridge between its ROS master and the flock's
// DDS domain (ros/dds_link.h).
#include <ros/ros.h>

#include "flock_slam/ros/dds_link.h"
#include "flock_slam/ros/node_main.h"

int main(int argc, char** argv) {
  return flock_slam::ros_bridge::run_node(argc, argv, "flock_dds_link", "flock_dds_link", [] {
    ros::NodeHandle pnh("~");
    flock_slam::ros_bridge::DdsLink link(ros::NodeHandle(), pnh, flock_slam::ros_bridge::read_dds_link_params(pnh));
    ros::AsyncSpinner spinner(2);  // a map being handed to DDS does not hold up the heartbeats
    spinner.start();
    ros::waitForShutdown();
  });
}
