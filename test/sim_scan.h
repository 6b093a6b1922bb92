// Test helper: a core LaserScan simulated with base_link at `pose` in a world.
#pragma once

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/sim/simulator.h"

namespace flock_slam::testing {

inline geometry::LaserScan simulated_scan(const sim::World& world, const sim::LidarConfig& lidar,
                                          const geometry::Pose2& pose, common::Random* random,
                                          geometry::StampNs stamp = 0) {
  const std::vector<float> ranges = sim::simulate_scan(world, lidar, pose * lidar.mount, random);
  return geometry::make_scan(stamp, "laser", lidar.angle_min_rad(), lidar.angle_increment_rad(), lidar.range_min_m,
                             lidar.range_max_m, ranges, lidar.mount);
}

}  // namespace flock_slam::testing
