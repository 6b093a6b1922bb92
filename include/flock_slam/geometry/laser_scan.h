// A planar laser scan as the core sees it: one range per beam with the
// beam's angle in the laser frame, a validity flag per beam, and the pose of
// the laser on the robot. Produced by the ROS adapters (src/ros) or the
// simulator, consumed by the filter, matcher and map update.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/geometry/time.h"

namespace flock_slam::geometry {

enum class BeamStatus : std::uint8_t {
  kValid,      // a return within [range_min, range_max)
  kNoReturn,   // +inf, or at/above range_max: the beam saw nothing up to range_max
  kTooClose,   // below range_min: unusable
  kInvalid,    // NaN or -inf: unusable
};

struct Beam {
  double angle_rad = 0.0;  // in the laser frame
  double range_m = 0.0;    // as measured (meaningful only for kValid)
  BeamStatus status = BeamStatus::kInvalid;
};

struct LaserScan {
  StampNs stamp_ns = 0;
  std::string frame_id;
  double range_min_m = 0.0;
  double range_max_m = 0.0;
  Pose2 mount;  // laser pose in base_link
  std::vector<Beam> beams;

  std::size_t count(BeamStatus status) const;
};

// Classifies one raw reading against the sensor's limits.
BeamStatus classify_range(float range_m, double range_min_m, double range_max_m);

// Builds a scan from the arrays a sensor_msgs/LaserScan carries.
// Throws std::invalid_argument when the limits are inconsistent
// (range_max <= range_min, zero or non-finite increment with several beams).
LaserScan make_scan(StampNs stamp_ns, const std::string& frame_id, double angle_min_rad,
                    double angle_increment_rad, double range_min_m, double range_max_m,
                    const std::vector<float>& ranges, const Pose2& mount);

}  // namespace flock_slam::geometry
