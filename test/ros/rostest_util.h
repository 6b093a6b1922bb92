// What the rostest gtests share: a private string parameter from the .test
// file, and a main that spins callbacks while the tests wait.
#pragma once

#include <gtest/gtest.h>
#include <ros/ros.h>

#include <string>

namespace flock_slam::testing {

inline std::string param(const std::string& name) {
  std::string value;
  ros::NodeHandle("~").getParam(name, value);
  return value;
}

inline int run_rostest(int argc, char** argv, const char* node_name) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, node_name);
  ros::AsyncSpinner spinner(1);
  spinner.start();
  return RUN_ALL_TESTS();
}

}  // namespace flock_slam::testing
