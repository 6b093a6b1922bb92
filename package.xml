<?xml version="1.0"?>
<package format="3">
  <name>flock_slam</name>
  <version>0.1.0</version>
  <description>
    SLAM for a flock of low-cost robots: a vinySLAM-style core (Monte-Carlo
    scan matching over a Dempster-Shafer occupancy grid) behind a correlation
    scan filter, and map merging between robots that meet. This package also
    holds its lidar simulator and evaluation tools.
  </description>
  <maintainer email="flock-slam@example.com">flock_slam developers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- Every library the build links and every package a node, script or
       test uses, as rosdep keys; test/python/test_package_xml.py checks that
       they are the Debian packages the Makefile installs (DEPS). -->
  <buildtool_depend>catkin</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>

  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>rosbag</depend>
  <depend>roslz4</depend>
  <depend>bzip2</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>tf2_msgs</depend>
  <depend>tf2_ros</depend>
  <depend>yaml-cpp</depend>
  <depend>eigen</depend>
  <depend>libopencv-dev</depend>
  <depend>fastrtps</depend>
  <depend>fastcdr</depend>
  <build_depend>nlohmann-json-dev</build_depend>
  <build_depend>fastddsgen</build_depend>
  <depend>libssl-dev</depend>  <!-- a robot's certificate (DDS Security) -->

  <exec_depend>roscore</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rosnode</exec_depend>
  <exec_depend>rosbash</exec_depend>
  <exec_depend>openssl</exec_depend>  <!-- ./flock keys -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>procps</test_depend>
  <test_depend>iproute2</test_depend>
  <test_depend>ethtool</test_depend>
  <test_depend>file</test_depend>
</package>
