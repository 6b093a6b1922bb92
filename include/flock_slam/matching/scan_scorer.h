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

// floor() without a library call (this is the innermost loop).
inline int fast_floor(double v) {
  const int i = static_cast<int>(v);
  return v < i ? i - 1 : i;
}

template <typename Cell>
inline double cell_probability(const map::GridMap<Cell>& map, double cx, double cy, bool bilinear) {
  if (!bilinear) return map.at(fast_floor(cx), fast_floor(cy)).probability();
  // Cell centres are at integer + 0.5.
  const double gx = cx - 0.5, gy = cy - 0.5;
  const int ix = fast_floor(gx), iy = fast_floor(gy);
  const double fx = gx - ix, fy = gy - iy;
  const Cell* q[4];
  map.quad(ix, iy, q);
  return (q[0]->probability() * (1 - fx) + q[1]->probability() * fx) * (1 - fy) +
         (q[2]->probability() * (1 - fx) + q[3]->probability() * fx) * fy;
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
