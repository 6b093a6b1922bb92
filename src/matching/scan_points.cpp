#include "flock_slam/matching/scan_points.h"

#include <cmath>
#include <limits>
#include <vector>

namespace flock_slam::matching {

namespace {

// Consecutive points within `within_m` of the first of their run become
// their weighted centroid, weighing their sum (ScanPointsConfig::merge_within_m).
void merge_runs(ScanPoints* points, double within_m) {
  const double within_sq = within_m * within_m;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < points->points.size();) {
    const geometry::Point2 first = points->points[i];
    double weight = 0.0, x = 0.0, y = 0.0;
    std::size_t j = i;
    for (; j < points->points.size(); ++j) {
      const geometry::Point2& p = points->points[j];
      const double dx = p.x - first.x, dy = p.y - first.y;
      if (dx * dx + dy * dy > within_sq) break;
      const double w = points->weights[j];
      weight += w;
      x += w * p.x;
      y += w * p.y;
    }
    points->points[kept] = weight > 0.0 ? geometry::Point2{x / weight, y / weight} : first;
    points->weights[kept] = static_cast<float>(weight);
    ++kept;
    i = j;
  }
  points->points.resize(kept);
  points->weights.resize(kept);
}

// cos and sin of each beam's angle: a lidar's scans repeat the same angles,
// so they are worked out once per thread and only looked up again (an entry
// is recomputed when its angle differs: another lidar, or a changed one).
// The same values as calling cos and sin each time.
struct BeamDirection {
  double angle = 0.0, cos = 1.0, sin = 0.0;
};

const BeamDirection* directions(const geometry::LaserScan& scan) {
  thread_local std::vector<BeamDirection> cache;
  if (cache.size() < scan.beams.size()) {
    const std::size_t from = cache.size();
    cache.resize(scan.beams.size());
    for (std::size_t i = from; i < cache.size(); ++i) cache[i].angle = std::numeric_limits<double>::quiet_NaN();
  }
  for (std::size_t i = 0; i < scan.beams.size(); ++i) {
    const double angle = scan.beams[i].angle_rad;
    BeamDirection& d = cache[i];
    if (d.angle != angle) d = {angle, std::cos(angle), std::sin(angle)};
  }
  return cache.data();
}

}  // namespace

ScanPoints make_scan_points(const geometry::LaserScan& scan, const ScanPointsConfig& config) {
  ScanPoints out;
  out.points.reserve(scan.beams.size());
  out.weights.reserve(scan.beams.size());
  const double spacing_sq = config.min_spacing_m * config.min_spacing_m;
  bool have_last = false;
  geometry::Point2 last;
  const BeamDirection* direction = directions(scan);
  for (std::size_t i = 0; i < scan.beams.size(); ++i) {
    const geometry::Beam& beam = scan.beams[i];
    if (beam.status != geometry::BeamStatus::kValid) continue;
    if (config.max_range_m > 0.0 && beam.range_m > config.max_range_m) continue;
    const double cos_angle = direction[i].cos, sin_angle = direction[i].sin;
    const geometry::Point2 in_laser{beam.range_m * cos_angle, beam.range_m * sin_angle};
    const geometry::Point2 p = scan.mount * in_laser;
    if (have_last && spacing_sq > 0.0) {
      const double dx = p.x - last.x, dy = p.y - last.y;
      if (dx * dx + dy * dy < spacing_sq) continue;
    }
    last = p;
    have_last = true;
    double weight = 1.0;
    if (config.weighted) {
      // method.md §2.2: favour beams straight ahead (|cos φ| near 1).
      const double c = std::abs(cos_angle);
      const double angular = c > config.ahead_cos        ? config.ahead_weight
                             : c > config.near_ahead_cos ? config.near_ahead_weight
                                                         : std::abs(sin_angle) + c;
      weight = angular * std::sqrt(beam.range_m);
    }
    out.points.push_back(p);
    out.weights.push_back(static_cast<float>(weight));
    out.weight_sum += weight;
  }
  if (config.merge_within_m > 0.0) merge_runs(&out, config.merge_within_m);
  return out;
}

}  // namespace flock_slam::matching
