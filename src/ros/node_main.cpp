#include "flock_slam/ros/node_main.h"

#include <ros/ros.h>

#include <cstdio>
#include <exception>

namespace flock_slam::ros_bridge {

int run_node(int argc, char** argv, const std::string& node_name, const std::string& executable,
             const std::function<void()>& body) {
  ros::init(argc, argv, node_name);
  try {
    // Held until the error is out: rosconsole and rosout live as long as a
    // NodeHandle does.
    ros::NodeHandle keep_ros_up;
    try {
      body();
    } catch (const std::exception& error) {
      std::fprintf(stderr, "%s: %s\n", executable.c_str(), error.what());
      std::fflush(stderr);
      if (ros::ok()) {
        ROS_FATAL_NAMED("exit", "%s: %s", executable.c_str(), error.what());
        // rosout's publisher sends from a thread of its own: a moment to go out.
        ros::WallDuration(0.5).sleep();
      }
      return 1;
    }
  } catch (const std::exception& error) {
    std::fprintf(stderr, "%s: %s\n", executable.c_str(), error.what());
    return 1;
  }
  return 0;
}

void say_at_exit(const std::string& executable, const std::string& text) {
  std::fprintf(stderr, "%s: %s\n", executable.c_str(), text.c_str());
  std::fflush(stderr);
  if (ros::isStarted() && !ros::isShuttingDown()) ROS_INFO_NAMED("exit", "%s: %s", executable.c_str(), text.c_str());
}

}  // namespace flock_slam::ros_bridge
