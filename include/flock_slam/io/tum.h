// Trajectories in the TUM RGB-D text format ("stamp x y z qx qy qz qw" per
// line), the exchange format between flock_slam's tools, the simulator's
// ground truth and flock_eval. 2D poses are written with z = 0 and a yaw-only
// quaternion; stamps are written exactly ("sec.nnnnnnnnn").
#pragma once

#include <string>
#include <vector>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/geometry/time.h"

namespace flock_slam::io {

struct StampedPose {
  geometry::StampNs stamp_ns = 0;
  geometry::Pose2 pose;
};

using Trajectory = std::vector<StampedPose>;

std::string format_tum_line(const StampedPose& pose);

// Throws std::runtime_error naming the file when it cannot be written.
void write_tum(const std::string& path, const Trajectory& trajectory);

// Throws std::runtime_error naming the file and line on a missing file or a
// malformed line (wrong field count, non-numeric field, non-unit quaternion).
Trajectory read_tum(const std::string& path);

}  // namespace flock_slam::io
