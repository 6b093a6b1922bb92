// Every node's main(): ros::init, a NodeHandle held for the whole run, and
// errors that reach the user. What the body throws is printed as
// "EXECUTABLE: why" on stderr and sent to rosout (ROS_FATAL) while ROS is
// still up, then the process exits 1. (A ROS_FATAL issued after the last
// NodeHandle is gone goes nowhere: roscpp shuts rosconsole down with it.)
#pragma once

#include <functional>
#include <string>

namespace flock_slam::ros_bridge {

// `node_name` is the ROS name (remappable), `executable` the name users
// see in messages. Returns main()'s exit status.
int run_node(int argc, char** argv, const std::string& node_name, const std::string& executable,
             const std::function<void()>& body);

// A line the user must see at the end of a run (an exit summary): to rosout
// when ROS is still up, and to stderr in any case.
void say_at_exit(const std::string& executable, const std::string& text);

}  // namespace flock_slam::ros_bridge
