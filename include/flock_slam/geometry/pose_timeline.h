// A time series of poses (odometry odom→base_link) that answers "where was
// the robot at stamp t" by interpolation. The bag reader fills one per bag;
// the per-agent loop later takes odometry deltas from it.
#pragma once

#include <optional>
#include <vector>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/geometry/time.h"

namespace flock_slam::geometry {

class PoseTimeline {
 public:
  // Samples may come in any order; a later sample with an equal stamp
  // replaces the earlier one.
  void add(StampNs stamp_ns, const Pose2& pose);

  // Interpolated pose at `stamp_ns`; outside the covered span the nearest end
  // is used when it is at most `max_extrapolation_ns` away, else nullopt.
  std::optional<Pose2> at(StampNs stamp_ns, StampNs max_extrapolation_ns) const;

  bool empty() const { return samples_.empty(); }
  std::size_t size() const;
  StampNs front_stamp() const;
  StampNs back_stamp() const;

 private:
  // Sorts by stamp and drops duplicates once after additions.
  void prepare() const;

  struct Sample {
    StampNs stamp_ns;
    Pose2 pose;
  };
  mutable std::vector<Sample> samples_;
  mutable bool dirty_ = false;
};

}  // namespace flock_slam::geometry
