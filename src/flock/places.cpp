#include "flock_slam/flock/places.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "flock_slam/common/cpu_time.h"

namespace flock_slam::flock {

using geometry::Pose2;

PlaceRecognizer::PlaceRecognizer(std::string agent, PlaceConfig config)
    : agent_(std::move(agent)), config_(std::move(config)) {
  validate(config_);
}

const PlaceDescriptor* PlaceRecognizer::observe(const TbmGrid& map, geometry::StampNs stamp, const Pose2& pose) {
  if (last_pose_) driven_m_ += last_pose_->between(pose).translation_norm();
  last_pose_ = pose;
  if (driven_m_ - described_at_m_ < config_.spacing_m) return nullptr;
  described_at_m_ = driven_m_;
  const double start = common::thread_cpu_ms();
  PlaceDescriptor d = describe_place(map, pose, config_);
  counts_.describe_ms += common::thread_cpu_ms() - start;
  if (d.keypoints.empty()) {
    ++counts_.featureless;
    return nullptr;
  }
  d.agent = agent_;
  d.id = static_cast<int>(own_.size());
  ++counts_.described;
  own_.push_back(std::move(d));
  own_stamps_.push_back(stamp);
  return &own_.back();
}

void PlaceRecognizer::hear(PlaceDescriptor place, double clock_s) {
  ++counts_.heard;
  heard_.push_back({std::move(place), 0, own_.size(), clock_s, std::nullopt});
}

bool PlaceRecognizer::compare(double clock_s, const MergedWith& merged, long at_most) {
  if (heard_.empty()) return false;
  const bool bounded = config_.max_comparisons_per_min > 0.0;
  // The budget is per minute of the agent's clock: a new minute allows
  // max_comparisons_per_min again, nothing carried over.
  if (const long minute = static_cast<long>(std::floor(clock_s / 60.0)); minute != minute_) {
    minute_ = minute;
    in_minute_ = 0;
  }
  const double start = common::thread_cpu_ms();
  long done = 0;
  bool paused = false;
  while (!heard_.empty() && !paused) {
    Heard& h = heard_.front();
    if (merged(h.place.agent)) {
      heard_.pop_front();
      continue;
    }
    for (; h.next < h.end; ++h.next) {
      if (bounded && static_cast<double>(in_minute_ + 1) > config_.max_comparisons_per_min) break;
      if (at_most > 0 && done == at_most) {
        paused = true;
        break;
      }
      ++done;
      ++counts_.comparisons;
      counts_.peak_per_min = std::max(counts_.peak_per_min, ++in_minute_);
      const PlaceDescriptor& own = own_[h.next];
      const PlaceMatch m = match_places(own, h.place, config_);
      if (m.candidate(config_) && (!h.best || m.inliers > h.best->match.inliers)) {
        h.best = Candidate{h.place.agent, h.place.id, own.id, m, h.place.pose};
      }
    }
    if (paused) break;
    if (h.next < h.end) break;  // out of budget: the rest waits
    if (clock_s > h.heard_at_s) {
      ++counts_.waited;
      counts_.max_wait_s = std::max(counts_.max_wait_s, clock_s - h.heard_at_s);
    }
    if (h.best) {
      ++counts_.candidates;
      pending_.push_back(*h.best);
    }
    heard_.pop_front();
  }
  counts_.compare_ms += common::thread_cpu_ms() - start;
  return paused;
}

std::optional<PlaceRecognizer::Candidate> PlaceRecognizer::next_verification(double clock_s, const MergedWith& merged) {
  // Called after every scan: nothing to do until the budget allows one.
  if (pending_.empty() || clock_s < next_verification_s_) return std::nullopt;
  pending_.erase(std::remove_if(pending_.begin(), pending_.end(), [&](const Candidate& k) { return merged(k.peer); }),
                 pending_.end());
  if (pending_.empty()) return std::nullopt;
  // First a candidate that would confirm a verified place (judged at the
  // peer's place as described: an ordering, the verification looks the pose
  // up), then the most agreeing matches (ties: the earliest).
  std::map<std::string, std::vector<VerifiedPlace>> by_peer;
  std::vector<std::pair<bool, int>> rank;
  for (const Candidate& k : pending_) {
    if (!by_peer.count(k.peer)) by_peer[k.peer] = earlier(k.peer);
    // (this agent's own place pose does not enter the confirmation)
    const VerifiedPlace candidate{k.own_place, k.peer_place, k.peer_place_pose, k.match.peer_map_in_this_map, Pose2()};
    rank.emplace_back(confirmed_by(by_peer[k.peer], candidate, config_) >= 0, k.match.inliers);
  }
  const auto pick = pending_.begin() + (std::max_element(rank.begin(), rank.end()) - rank.begin());
  const Candidate k = *pick;
  pending_.erase(pick);
  next_verification_s_ = clock_s + 60.0 / config_.max_verifications_per_min;
  ++counts_.verifications;
  return k;
}

Alignment PlaceRecognizer::search(const Candidate& k, const TbmGrid& own_map, const TbmGrid& peer_map,
                                  const geometry::LaserScan& scan, const Pose2& at, const FlockConfig& config) {
  const Pose2 prior = k.match.peer_map_in_this_map * at;
  // The conflict check decides here even when merges keep no regions out (conflicts.enabled false).
  FlockConfig search = config;
  search.detect_conflicts = true;
  return align_peer(own_map, prior, {k.peer, &peer_map, &scan, at, nullptr}, search);
}

PlaceRecognizer::Verdict PlaceRecognizer::judge(const Candidate& k, Alignment found, const Pose2& at,
                                                const Pose2& own_at) {
  Verdict v;
  Alignment& alignment = v.alignment;
  alignment = std::move(found);
  v.off = (k.match.peer_map_in_this_map * at).between(alignment.peer_map_in_this_map * at);
  if (alignment.accepted && !relations_within(alignment.peer_map_in_this_map, k.match.peer_map_in_this_map, at,
                                              config_.agree_m, config_.agree_rad)) {
    char why[200];
    std::snprintf(why, sizeof(why), "the search puts the peer %.2f m and %.3f rad from where the place match does",
                  v.off.translation_norm(), v.off.theta());
    alignment.accepted = false;
    alignment.reason = why;
    v.refused = "disagrees with the place match";
  }
  // ORB's clusters only (ConflictReport::cluster_flagged_share): what a relation off by their offset leaves.
  if (alignment.accepted && alignment.conflicts.cluster_flagged_share > config_.max_flagged_share) {
    char why[200];
    std::snprintf(why, sizeof(why), "the maps disagree at that relation: %.1f %% of them flagged (max_flagged_share %.1f %%)",
                  100.0 * alignment.conflicts.cluster_flagged_share, 100.0 * config_.max_flagged_share);
    alignment.accepted = false;
    alignment.reason = why;
    v.refused = "conflicting";
  }
  // Borne out by the search: merged when an earlier verification confirms it, else kept for one.
  if (alignment.accepted) {
    const std::vector<VerifiedPlace> before = earlier(k.peer);
    const VerifiedPlace now{k.own_place, k.peer_place, at, alignment.peer_map_in_this_map, own_at};
    const int by = confirmed_by(before, now, config_);
    if (by < 0) {
      verified_[k.peer].push_back(now);
      v.verified = now;
      alignment.accepted = false;
      v.to_confirm = true;
      alignment.reason = "verified, waiting for a second place to confirm it";
    } else {
      const VerifiedPlace& e = before[static_cast<std::size_t>(by)];
      alignment.reason = "merged: confirmed by " + k.peer + "#" + std::to_string(e.peer_place) + " -> " + agent_ + "#" +
                         std::to_string(e.own_place);
      ++counts_.merges;
    }
  }
  return v;
}

void PlaceRecognizer::told(const std::string& peer, const VerifiedPlace& w) {
  told_[peer].push_back({w.peer_place, w.own_place, w.own_place_pose, w.relation.inverse(), w.peer_place_pose});
}

std::vector<VerifiedPlace> PlaceRecognizer::earlier(const std::string& peer) const {
  std::vector<VerifiedPlace> out;
  if (const auto v = verified_.find(peer); v != verified_.end()) out = v->second;
  if (const auto v = told_.find(peer); v != told_.end()) out.insert(out.end(), v->second.begin(), v->second.end());
  return out;
}

long PlaceRecognizer::comparisons_left() const {
  long left = 0;
  for (const Heard& h : heard_) left += static_cast<long>(h.end - h.next);
  return left;
}

}  // namespace flock_slam::flock
