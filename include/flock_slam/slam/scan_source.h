// Where an agent's scans come from, ROS-free: a bag (ros_bridge::BagReader),
// a simulator, a test's vector. The offline flock (flock/offline_flock.h)
// reads every agent through one.
#pragma once

#include <optional>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/geometry/pose2.h"

namespace flock_slam::slam {

struct ScanRecord {
  geometry::LaserScan scan;
  bool has_odom = false;
  geometry::Pose2 odom_pose;  // odom → base_link at scan.stamp_ns
};

class ScanSource {
 public:
  virtual ~ScanSource() = default;
  // The next usable scan in stamp order, or nullopt at the end.
  virtual std::optional<ScanRecord> next() = 0;
};

}  // namespace flock_slam::slam
