#include "flock_slam/matching/scan_points.h"

#include <cmath>

namespace flock_slam::matching {

ScanPoints make_scan_points(const geometry::LaserScan& scan, const ScanPointsConfig& config) {
  ScanPoints out;
  out.points.reserve(scan.beams.size());
  out.weights.reserve(scan.beams.size());
  const double spacing_sq = config.min_spacing_m * config.min_spacing_m;
  bool have_last = false;
  geometry::Point2 last;
  for (const geometry::Beam& beam : scan.beams) {
    if (beam.status != geometry::BeamStatus::kValid) continue;
    if (config.max_range_m > 0.0 && beam.range_m > config.max_range_m) continue;
    const geometry::Point2 in_laser{beam.range_m * std::cos(beam.angle_rad), beam.range_m * std::sin(beam.angle_rad)};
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
      const double c = std::abs(std::cos(beam.angle_rad));
      const double angular = c > config.ahead_cos        ? config.ahead_weight
                             : c > config.near_ahead_cos ? config.near_ahead_weight
                                                         : std::abs(std::sin(beam.angle_rad)) + c;
      weight = angular * std::sqrt(beam.range_m);
    }
    out.points.push_back(p);
    out.weights.push_back(static_cast<float>(weight));
    out.weight_sum += weight;
  }
  return out;
}

}  // namespace flock_slam::matching
