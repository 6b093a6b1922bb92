cmake_minimum_required(VERSION 3.16)
project(flock_slam LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra)
# Simulated bags are regenerated bit for bit: no fused multiply-add
# contraction, whose use differs between compilers and architectures.
add_compile_options(-ffp-contract=off)

find_package(catkin REQUIRED COMPONENTS roscpp rosbag sensor_msgs nav_msgs geometry_msgs tf2_msgs tf2_ros
  std_msgs std_srvs message_generation)
find_package(rostest REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc features2d)

add_message_files(FILES AgentScan.msg TbmMap.msg Rendezvous.msg MergeReport.msg FlockExchange.msg Proximity.msg)
add_service_files(FILES SaveMap.srv Meet.srv)
generate_messages(DEPENDENCIES std_msgs sensor_msgs geometry_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES flock_slam_core flock_slam_ros
  CATKIN_DEPENDS roscpp rosbag sensor_msgs nav_msgs geometry_msgs tf2_msgs tf2_ros std_msgs std_srvs
    message_runtime
)

# --- ROS-free core -----------------------------------------------------------
add_library(flock_slam_core
  src/common/random.cpp
  src/filter/correlation_filter.cpp
  src/geometry/laser_scan.cpp
  src/geometry/pose2.cpp
  src/geometry/pose_timeline.cpp
  src/geometry/time.cpp
  src/io/cli.cpp
  src/io/config_reader.cpp
  src/io/map_image.cpp
  src/io/tum.cpp
  src/map/cell.cpp
  src/map/map_file.cpp
  src/matching/scan_points.cpp
  src/matching/branch_and_bound_matcher.cpp
  src/flock/relative_pose.cpp
  src/flock/map_merge.cpp
  src/flock/conflict.cpp
  src/flock/rendezvous.cpp
  src/slam/agent.cpp
  src/slam/config.cpp
  src/sim/scenario.cpp
  src/sim/simulator.cpp
  src/sim/world.cpp
)
target_include_directories(flock_slam_core PUBLIC include)
target_include_directories(flock_slam_core SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(flock_slam_core PUBLIC yaml-cpp PRIVATE ${OpenCV_LIBS})

# --- ROS adapters ------------------------------------------------------------
add_library(flock_slam_ros
  src/ros/bag_reader.cpp
  src/ros/conversions.cpp
  src/ros/flock_runner.cpp
  src/ros/map_msg.cpp
  src/ros/sim_bag_writer.cpp
  src/ros/multi_agent_handler.cpp
  src/ros/slam_node.cpp
)
add_dependencies(flock_slam_ros ${PROJECT_NAME}_generate_messages_cpp)
target_include_directories(flock_slam_ros PUBLIC include ${catkin_INCLUDE_DIRS} ${CATKIN_DEVEL_PREFIX}/include)
target_link_libraries(flock_slam_ros PUBLIC flock_slam_core ${catkin_LIBRARIES})

# --- Executables: one thin main each -----------------------------------------
foreach(tool sim odom offline)
  add_executable(flock_${tool} src/nodes/flock_${tool}.cpp)
  target_link_libraries(flock_${tool} flock_slam_ros)
  install(TARGETS flock_${tool} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endforeach()

# Benchmarks (make bench-filter).
add_executable(flock_bench_filter bench/filter_bench.cpp)
target_link_libraries(flock_bench_filter flock_slam_ros)
add_executable(flock_bench_corridor bench/corridor_bench.cpp)
target_link_libraries(flock_bench_corridor flock_slam_core)
add_executable(flock_bench_relpose bench/relpose_bench.cpp)
target_link_libraries(flock_bench_relpose flock_slam_ros)
target_compile_definitions(flock_bench_relpose PRIVATE FLOCK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

foreach(node flock_slam_node scan_filter_node)
  add_executable(${node} src/nodes/${node}.cpp)
  target_link_libraries(${node} flock_slam_ros)
  install(TARGETS ${node} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endforeach()

install(TARGETS flock_slam_core flock_slam_ros
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/flock_slam/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(PROGRAMS scripts/flock_eval scripts/flock_sim_proximity DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY bags config launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# --- Tests -------------------------------------------------------------------
if(CATKIN_ENABLE_TESTING)
  # The workspace reaches the package through a symlink: resolve it so that
  # ../shared (the datasets beside the clone) is found.
  get_filename_component(FLOCK_REAL_SOURCE_DIR "${PROJECT_SOURCE_DIR}" REALPATH)
  set(FLOCK_TEST_DEFINITIONS
    FLOCK_SOURCE_DIR="${FLOCK_REAL_SOURCE_DIR}"
    FLOCK_DATASETS_DIR="${FLOCK_REAL_SOURCE_DIR}/../shared/datasets")
  macro(flock_gtest name source)
    catkin_add_gtest(${name} ${source} WORKING_DIRECTORY ${FLOCK_REAL_SOURCE_DIR})
    target_link_libraries(${name} ${ARGN} gtest_main)
    target_compile_definitions(${name} PRIVATE ${FLOCK_TEST_DEFINITIONS})
  endmacro()
  flock_gtest(geometry_test test/geometry/geometry_test.cpp flock_slam_core)
  flock_gtest(io_test test/io/io_test.cpp flock_slam_core)
  flock_gtest(sim_test test/sim/sim_test.cpp flock_slam_core)
  flock_gtest(filter_test test/filter/filter_test.cpp flock_slam_core)
  flock_gtest(map_test test/map/map_test.cpp flock_slam_core)
  flock_gtest(matching_test test/matching/matching_test.cpp flock_slam_core)
  flock_gtest(slam_test test/slam/slam_test.cpp flock_slam_core)
  flock_gtest(flock_test test/flock/flock_test.cpp flock_slam_core)
  flock_gtest(bag_reader_test test/ros/bag_reader_test.cpp flock_slam_ros)
  flock_gtest(tools_test test/ros/tools_test.cpp flock_slam_ros)
  flock_gtest(map_msg_test test/ros/map_msg_test.cpp flock_slam_ros)
  flock_gtest(flock_runner_test test/ros/flock_runner_test.cpp flock_slam_ros)
  add_dependencies(tools_test flock_sim flock_odom)
  add_rostest_gtest(playback_test test/ros/playback.test test/ros/playback_test.cpp)
  target_link_libraries(playback_test ${catkin_LIBRARIES})
  add_rostest_gtest(slam_node_test test/ros/slam_node.test test/ros/slam_node_test.cpp)
  target_link_libraries(slam_node_test flock_slam_ros)
  add_dependencies(slam_node_test flock_slam_node)
  add_rostest_gtest(flock_node_test test/ros/flock_node.test test/ros/flock_node_test.cpp)
  target_link_libraries(flock_node_test flock_slam_ros)
  add_dependencies(flock_node_test flock_slam_node)
  add_rostest_gtest(scan_filter_node_test test/ros/scan_filter_node.test test/ros/scan_filter_node_test.cpp)
  target_link_libraries(scan_filter_node_test flock_slam_ros)
  add_dependencies(scan_filter_node_test scan_filter_node)
  target_compile_definitions(tools_test PRIVATE
    FLOCK_SIM_EXE="$<TARGET_FILE:flock_sim>" FLOCK_ODOM_EXE="$<TARGET_FILE:flock_odom>")
endif()
