// The points a matcher scores: a scan's valid returns in the base_link frame,
// thinned to at most one per `min_spacing_m` along the scan, each with the
// weight of method.md §2.2 (points straight ahead of the lidar, which pin
// the robot down along corridors, count more).
#pragma once

#include <vector>

#include "flock_slam/geometry/laser_scan.h"

namespace flock_slam::matching {

struct ScanPointsConfig {
  bool weighted = true;         // vinySLAM's angle and range weights (method.md §2.2): w = angular · sqrt(range)
  double ahead_cos = 0.9;       // a beam with |cos φ| above this is "straight ahead": angular weight ahead_weight
  double ahead_weight = 3.0;
  double near_ahead_cos = 0.8;  // above this (and not ahead): near_ahead_weight; else |sin φ| + |cos φ|
  double near_ahead_weight = 2.0;
  double min_spacing_m = 0.0;   // drop a point closer than this to the last kept one
  // > 0: consecutive points within this distance of the first of their run
  // become one point, at their weighted centroid with the sum of their
  // weights: the score changes only by the interpolation's curvature over
  // that distance, while a dense lidar's near returns cost one evaluation
  // each instead of many (docs/benchmarks.md, "Speed").
  // (0 here, the thesis; the agent's default, slam::default_scan_points(): 0.05)
  double merge_within_m = 0.0;
  double max_range_m = 0.0;     // > 0: ignore returns beyond
};

struct ScanPoints {
  std::vector<geometry::Point2> points;  // base_link frame
  std::vector<float> weights;  // >= 0
  // The sum of `weights` (to a float's rounding): the score divides by it,
  // and the scorer's early stop (score_if_above) counts on it.
  double weight_sum = 0.0;
  std::size_t size() const { return points.size(); }
};

ScanPoints make_scan_points(const geometry::LaserScan& scan, const ScanPointsConfig& config);

}  // namespace flock_slam::matching
