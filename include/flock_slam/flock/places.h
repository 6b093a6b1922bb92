// One agent's place recognition (place_recognition.h), ROS-free: what it
// described, the peers' places it heard and compares within its budget,
// the candidates waiting for a verification, what it verified and what its
// peers told it they verified. `flock offline` and the node's
// MultiAgentHandler both run it; only the transport differs (offline:
// delivered at once; the node: FlockExchange PLACE_* messages).
#pragma once

#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "flock_slam/flock/place_recognition.h"
#include "flock_slam/flock/rendezvous.h"

namespace flock_slam::flock {

class PlaceRecognizer {
 public:
  // A heard place whose best transform with one own place has min_inliers.
  struct Candidate {
    std::string peer;
    int peer_place = 0, own_place = 0;
    PlaceMatch match;
    geometry::Pose2 peer_place_pose;  // the peer's base at its place, as it described it (its map)
  };
  struct Counts {
    int described = 0, featureless = 0, heard = 0, candidates = 0, verifications = 0, merges = 0;
    long comparisons = 0;
    long peak_per_min = 0;  // the most comparisons in one minute of the clock
    int waited = 0;         // heard places compared later than heard (the budget bound)
    double max_wait_s = 0.0;
    std::size_t descriptor_bytes = 0, request_bytes = 0;  // kept by the transport
    double describe_ms = 0.0, compare_ms = 0.0, verify_ms = 0.0;
  };
  // A verification's outcome.
  struct Verdict {
    Alignment alignment;  // accepted only when the pair is to merge
    bool to_confirm = false;  // borne out, kept until a second place confirms it
    std::string refused;      // "disagrees with the place match", "conflicting", or empty
    geometry::Pose2 off;      // where the search went from the candidate (at the peer's place)
    std::optional<VerifiedPlace> verified;  // to_confirm: kept, and what the peer is told
  };
  using MergedWith = std::function<bool(const std::string& peer)>;

  PlaceRecognizer(std::string agent, PlaceConfig config);
  const std::string& agent() const { return agent_; }
  const PlaceConfig& config() const { return config_; }

  // After every processed scan (stamp: as processed, the pose graph's key):
  // every spacing_m driven, the place around `pose` in `map`; it is what
  // goes to the peers. nullptr between places and for a featureless place.
  // (The transport keeps the place's scan in its own form, for the peers'
  // requests: flock offline the scan, the node the message.)
  const PlaceDescriptor* observe(const TbmGrid& map, geometry::StampNs stamp, const geometry::Pose2& pose);
  // A peer's place, compared with the own places described so far (those
  // described later meet it on the peer's side).
  void hear(PlaceDescriptor place, double clock_s);
  // The heard places against the own places, as far as the budget allows at
  // clock_s; each heard place's best transform is a candidate when enough
  // matches agree. With at_most > 0, stops after that many comparisons and
  // returns true when it stopped for that (the node calls it again after
  // letting its SLAM thread in: the same comparisons in the same order).
  bool compare(double clock_s, const MergedWith& merged, long at_most = 0);
  // The candidate to verify now, when the verifications' budget allows:
  // first one that would confirm a verified place, then the most agreeing
  // matches (ties: the earliest). Counted as a verification.
  std::optional<Candidate> next_verification(double clock_s, const MergedWith& merged);
  // The search of a meeting around where `k` puts the peer (its place at
  // `at` now, in its map; `peer_map` and `scan` as it sent them), judged:
  // the search must accept, agree with the candidate, flag at most
  // max_flagged_share of the maps, and be confirmed by an earlier
  // verification of either side. own_at: this agent's base at its place now.
  Verdict verify(const Candidate& k, const TbmGrid& own_map, const TbmGrid& peer_map, const geometry::LaserScan& scan,
                 const geometry::Pose2& at, const geometry::Pose2& own_at, const FlockConfig& config) {
    return judge(k, search(k, own_map, peer_map, scan, at, config), at, own_at);
  }
  // verify's two halves: the search (no state: the node runs it outside
  // its lock), and the judgement (agreement, conflicts, confirmation).
  static Alignment search(const Candidate& k, const TbmGrid& own_map, const TbmGrid& peer_map,
                          const geometry::LaserScan& scan, const geometry::Pose2& at, const FlockConfig& config);
  Verdict judge(const Candidate& k, Alignment alignment, const geometry::Pose2& at, const geometry::Pose2& own_at);
  // `peer` verified one of its places against one of this agent's (its
  // view): it counts for this agent's confirmations.
  void told(const std::string& peer, const VerifiedPlace& theirs);
  // What this agent and `peer` verified of each other, from this side
  // (this agent's first, then the peer's as told).
  std::vector<VerifiedPlace> earlier(const std::string& peer) const;

  const std::vector<PlaceDescriptor>& own() const { return own_; }
  geometry::StampNs own_stamp(int id) const { return own_stamps_.at(static_cast<std::size_t>(id)); }
  Counts& counts() { return counts_; }
  const Counts& counts() const { return counts_; }
  // Comparisons still waiting for the budget.
  long comparisons_left() const;

 private:
  struct Heard {
    PlaceDescriptor place;
    std::size_t next = 0, end = 0;  // against own places [next, end)
    double heard_at_s = 0.0;
    std::optional<Candidate> best;
  };
  std::string agent_;
  PlaceConfig config_;
  double driven_m_ = 0.0, described_at_m_ = 0.0;
  std::optional<geometry::Pose2> last_pose_;
  std::vector<PlaceDescriptor> own_;
  std::vector<geometry::StampNs> own_stamps_;
  std::deque<Heard> heard_;
  std::vector<Candidate> pending_;
  long minute_ = -1, in_minute_ = 0;
  std::map<std::string, std::vector<VerifiedPlace>> verified_;  // by peer: borne out here, waiting for a confirmation
  std::map<std::string, std::vector<VerifiedPlace>> told_;      // by peer: its own, in this agent's view
  double next_verification_s_ = 0.0;
  Counts counts_;
};

}  // namespace flock_slam::flock
