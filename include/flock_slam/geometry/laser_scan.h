// A planar laser scan as the core sees it: one range per beam with the
// beam's angle in the laser frame, a validity flag per beam, and the pose of
// the laser on the robot. Produced by the ROS adapters (src/ros) or the
// simulator, consumed by the filter, matcher and map update.
#pragma once

#include <cstdint>
#include <map>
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

// What can be wrong with a scan's layout (the numbers a sensor_msgs/LaserScan
// carries besides its ranges), as one check every entry point uses: the bag
// reader, the live node and the scan filter node. Each kind has a name that
// counts and summaries use (to_string).
enum class ScanDefect {
  kNone,
  kNoBeams,          // no ranges at all
  kNoFrame,          // an empty frame_id: where the laser is cannot be known
  kAngleIncrement,   // not finite, zero, or against the span's direction, with several beams
  kAngles,           // angle_min / angle_max not finite, or a span above a full turn
  kBeamCount,        // ranges.size() against (angle_max - angle_min) / angle_increment + 1
  kRangeLimits,      // range_min / range_max not a finite interval with 0 <= min < max
  kUnknownFrame,     // a frame_id with no known mount on the robot (set by the callers)
};

const char* to_string(ScanDefect defect);

// The layout of one scan, as its message gives it.
struct ScanLayout {
  std::string frame_id;
  double angle_min_rad = 0.0;
  double angle_max_rad = 0.0;
  double angle_increment_rad = 0.0;
  double range_min_m = 0.0;
  double range_max_m = 0.0;
  std::size_t beams = 0;
};

// kNone when the layout is usable; otherwise the first defect found, with a
// sentence naming the numbers in *why. A beam count one off the angles'
// (drivers disagree on whether angle_max is the last beam's angle or one
// increment past it) is accepted.
ScanDefect check_scan_layout(const ScanLayout& layout, std::string* why);

// Scans refused, counted per defect, each kind with the first reason seen:
// what a run's summary and the node's statistics show.
class ScanDefectLog {
 public:
  void add(ScanDefect defect, const std::string& why);
  std::size_t total() const { return total_; }
  const std::map<std::string, std::size_t>& counts() const { return counts_; }
  // "300 beam_count (first: scan in 'laser' has 180 ranges, ...); 2 no_frame (...)", or "" when none.
  std::string summary() const;

 private:
  std::map<std::string, std::size_t> counts_;
  std::map<std::string, std::string> first_;
  std::size_t total_ = 0;
};

// Builds a scan from the arrays a sensor_msgs/LaserScan carries.
// Throws std::invalid_argument when the limits are inconsistent
// (range_max <= range_min, zero or non-finite increment with several beams).
LaserScan make_scan(StampNs stamp_ns, const std::string& frame_id, double angle_min_rad,
                    double angle_increment_rad, double range_min_m, double range_max_m,
                    const std::vector<float>& ranges, const Pose2& mount);

}  // namespace flock_slam::geometry
