#include "flock_slam/geometry/laser_scan.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace flock_slam::geometry {

std::size_t LaserScan::count(BeamStatus status) const {
  return static_cast<std::size_t>(std::count_if(
      beams.begin(), beams.end(), [status](const Beam& beam) { return beam.status == status; }));
}

BeamStatus classify_range(float range_m, double range_min_m, double range_max_m) {
  if (std::isnan(range_m)) return BeamStatus::kInvalid;
  if (std::isinf(range_m)) return range_m > 0 ? BeamStatus::kNoReturn : BeamStatus::kInvalid;
  if (range_m >= range_max_m) return BeamStatus::kNoReturn;
  if (range_m < range_min_m) return BeamStatus::kTooClose;
  return BeamStatus::kValid;
}

LaserScan make_scan(StampNs stamp_ns, const std::string& frame_id, double angle_min_rad,
                    double angle_increment_rad, double range_min_m, double range_max_m,
                    const std::vector<float>& ranges, const Pose2& mount) {
  if (!std::isfinite(range_min_m) || !std::isfinite(range_max_m) || range_min_m < 0.0 ||
      range_max_m <= range_min_m) {
    throw std::invalid_argument("laser scan '" + frame_id + "': range limits [" +
                                std::to_string(range_min_m) + ", " + std::to_string(range_max_m) +
                                ") are not a valid interval");
  }
  if (!std::isfinite(angle_min_rad) || !std::isfinite(angle_increment_rad) ||
      (ranges.size() > 1 && angle_increment_rad == 0.0)) {
    throw std::invalid_argument("laser scan '" + frame_id +
                                "': beam angles are not finite or the increment is zero");
  }
  LaserScan scan;
  scan.stamp_ns = stamp_ns;
  scan.frame_id = frame_id;
  scan.range_min_m = range_min_m;
  scan.range_max_m = range_max_m;
  scan.mount = mount;
  scan.beams.resize(ranges.size());
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    Beam& beam = scan.beams[i];
    beam.angle_rad = angle_min_rad + static_cast<double>(i) * angle_increment_rad;
    beam.status = classify_range(ranges[i], range_min_m, range_max_m);
    beam.range_m = beam.status == BeamStatus::kValid ? ranges[i] : 0.0;
  }
  return scan;
}

}  // namespace flock_slam::geometry
