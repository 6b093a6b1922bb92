#include "flock_slam/geometry/pose_timeline.h"

#include <algorithm>

namespace flock_slam::geometry {

void PoseTimeline::add(StampNs stamp_ns, const Pose2& pose) {
  samples_.push_back({stamp_ns, pose});
  dirty_ = true;
}

void PoseTimeline::prepare() const {
  if (!dirty_) return;
  std::stable_sort(samples_.begin(), samples_.end(),
                   [](const Sample& a, const Sample& b) { return a.stamp_ns < b.stamp_ns; });
  std::vector<Sample> unique;
  unique.reserve(samples_.size());
  for (const Sample& s : samples_) {
    if (!unique.empty() && unique.back().stamp_ns == s.stamp_ns) {
      unique.back() = s;
    } else {
      unique.push_back(s);
    }
  }
  samples_.swap(unique);
  dirty_ = false;
}

std::size_t PoseTimeline::size() const {
  prepare();
  return samples_.size();
}

StampNs PoseTimeline::front_stamp() const {
  prepare();
  return samples_.front().stamp_ns;
}

StampNs PoseTimeline::back_stamp() const {
  prepare();
  return samples_.back().stamp_ns;
}

std::optional<Pose2> PoseTimeline::at(StampNs stamp_ns, StampNs max_extrapolation_ns) const {
  if (samples_.empty()) return std::nullopt;
  prepare();
  const auto upper = std::lower_bound(
      samples_.begin(), samples_.end(), stamp_ns,
      [](const Sample& s, StampNs t) { return s.stamp_ns < t; });
  if (upper == samples_.end()) {
    const Sample& last = samples_.back();
    if (stamp_ns - last.stamp_ns <= max_extrapolation_ns) return last.pose;
    return std::nullopt;
  }
  if (upper->stamp_ns == stamp_ns) return upper->pose;
  if (upper == samples_.begin()) {
    if (upper->stamp_ns - stamp_ns <= max_extrapolation_ns) return upper->pose;
    return std::nullopt;
  }
  const Sample& a = *(upper - 1);
  const Sample& b = *upper;
  const double fraction = static_cast<double>(stamp_ns - a.stamp_ns) /
                          static_cast<double>(b.stamp_ns - a.stamp_ns);
  return interpolate(a.pose, b.pose, fraction);
}

}  // namespace flock_slam::geometry
