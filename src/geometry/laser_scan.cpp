#include "flock_slam/geometry/laser_scan.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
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

const char* to_string(ScanDefect defect) {
  switch (defect) {
    case ScanDefect::kNone: return "none";
    case ScanDefect::kNoBeams: return "no_beams";
    case ScanDefect::kNoFrame: return "no_frame";
    case ScanDefect::kAngleIncrement: return "angle_increment";
    case ScanDefect::kAngles: return "angles";
    case ScanDefect::kBeamCount: return "beam_count";
    case ScanDefect::kRangeLimits: return "range_limits";
    case ScanDefect::kUnknownFrame: return "unknown_frame";
  }
  return "unknown";
}

ScanDefect check_scan_layout(const ScanLayout& layout, std::string* why) {
  char text[320];
  const auto defect = [&](ScanDefect kind) {
    if (why) *why = text;
    return kind;
  };
  const char* frame = layout.frame_id.c_str();
  if (layout.frame_id.empty()) {
    std::snprintf(text, sizeof(text), "the scan's frame_id is empty: where the laser sits cannot be known");
    return defect(ScanDefect::kNoFrame);
  }
  if (layout.beams == 0) {
    std::snprintf(text, sizeof(text), "scan in '%s' has no ranges", frame);
    return defect(ScanDefect::kNoBeams);
  }
  if (!std::isfinite(layout.range_min_m) || !std::isfinite(layout.range_max_m) || layout.range_min_m < 0.0 ||
      layout.range_max_m <= layout.range_min_m) {
    std::snprintf(text, sizeof(text),
                  "scan in '%s': range limits [%g, %g] m are not an interval with 0 <= range_min < range_max", frame,
                  layout.range_min_m, layout.range_max_m);
    return defect(ScanDefect::kRangeLimits);
  }
  if (!std::isfinite(layout.angle_min_rad) || !std::isfinite(layout.angle_max_rad)) {
    std::snprintf(text, sizeof(text), "scan in '%s': angle_min %g, angle_max %g rad are not finite", frame,
                  layout.angle_min_rad, layout.angle_max_rad);
    return defect(ScanDefect::kAngles);
  }
  if (!std::isfinite(layout.angle_increment_rad)) {
    std::snprintf(text, sizeof(text), "scan in '%s': angle_increment %g rad is not finite", frame,
                  layout.angle_increment_rad);
    return defect(ScanDefect::kAngleIncrement);
  }
  if (layout.beams == 1) return ScanDefect::kNone;
  // A clockwise scanner (angle_max below angle_min, a negative increment)
  // is fine: the increment must only be finite, non-zero and go the span's way.
  const double span = layout.angle_max_rad - layout.angle_min_rad;
  if (layout.angle_increment_rad == 0.0 || span * layout.angle_increment_rad < 0.0) {
    std::snprintf(text, sizeof(text),
                  "scan in '%s': %zu beams with angle_increment %g rad over angles %g .. %g rad (it must be "
                  "non-zero and go from angle_min towards angle_max)",
                  frame, layout.beams, layout.angle_increment_rad, layout.angle_min_rad, layout.angle_max_rad);
    return defect(ScanDefect::kAngleIncrement);
  }
  if (std::abs(span) > 2.0 * M_PI + std::abs(layout.angle_increment_rad)) {
    std::snprintf(text, sizeof(text), "scan in '%s': angles %g .. %g rad span more than a full turn", frame,
                  layout.angle_min_rad, layout.angle_max_rad);
    return defect(ScanDefect::kAngles);
  }
  const double expected = span / layout.angle_increment_rad + 1.0;
  if (std::abs(static_cast<double>(layout.beams) - expected) > 1.0 + 1e-6 * expected) {
    std::snprintf(text, sizeof(text),
                  "scan in '%s' has %zu ranges, but its angles %g .. %g rad by %g rad give %.0f beams", frame,
                  layout.beams, layout.angle_min_rad, layout.angle_max_rad, layout.angle_increment_rad,
                  std::floor(expected + 0.5));
    return defect(ScanDefect::kBeamCount);
  }
  return ScanDefect::kNone;
}

void ScanDefectLog::add(ScanDefect defect, const std::string& why) {
  const std::string kind = to_string(defect);
  if (counts_[kind]++ == 0) first_[kind] = why;
  ++total_;
}

std::string ScanDefectLog::summary() const {
  std::string text;
  for (const auto& [kind, count] : counts_) {
    if (!text.empty()) text += "; ";
    text += std::to_string(count) + " " + kind + " (first: " + first_.at(kind) + ")";
  }
  return text;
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
