// How well a scan fits a map at a pose (method.md §2.2, eq. 3.1): the
// weighted mean occupancy probability of the cells the scan's points fall
// in, optionally bilinearly interpolated between cell centres so the score
// varies smoothly below the cell size. The matchers maximise it.
#pragma once

#include <cmath>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/matching/scan_points.h"

namespace flock_slam::matching {

template <typename Cell>
double cell_probability(const map::GridMap<Cell>& map, double cx, double cy, bool bilinear) {
  if (!bilinear) return map.at(static_cast<int>(std::floor(cx)), static_cast<int>(std::floor(cy))).probability();
  // Cell centres are at integer + 0.5.
  const double gx = cx - 0.5, gy = cy - 0.5;
  const int ix = static_cast<int>(std::floor(gx)), iy = static_cast<int>(std::floor(gy));
  const double fx = gx - ix, fy = gy - iy;
  const double p00 = map.at(ix, iy).probability(), p10 = map.at(ix + 1, iy).probability();
  const double p01 = map.at(ix, iy + 1).probability(), p11 = map.at(ix + 1, iy + 1).probability();
  return (p00 * (1 - fx) + p10 * fx) * (1 - fy) + (p01 * (1 - fx) + p11 * fx) * fy;
}

template <typename Cell>
double score(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& pose, bool bilinear) {
  if (points.weight_sum <= 0.0) return 0.0;
  const double c = std::cos(pose.theta()), s = std::sin(pose.theta());
  const double inv = map.to_cells(1.0);
  const double tx = pose.x() * inv, ty = pose.y() * inv;
  double sum = 0.0;
  for (std::size_t i = 0; i < points.points.size(); ++i) {
    const geometry::Point2& p = points.points[i];
    const double cx = tx + (c * p.x - s * p.y) * inv;
    const double cy = ty + (s * p.x + c * p.y) * inv;
    sum += points.weights[i] * cell_probability(map, cx, cy, bilinear);
  }
  return sum / points.weight_sum;
}

}  // namespace flock_slam::matching
