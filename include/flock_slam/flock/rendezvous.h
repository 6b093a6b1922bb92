// What happens when two agents meet (method.md §4), ROS-free: the MultiAgent
// handler node and the offline flock runner both call it. The computing
// agent matches the peer's current scan, its last scans when both keep them
// (RecentScans, recent_scans > 0) and a virtual scan of the peer's own map
// around it against its own map, near its own pose, since the two are close; from the peer's base in this map and its pose in its own map
// follows the pose of the peer's map frame in this agent's map frame. Then
// conflict detection, and the merge into one or both maps.
#pragma once

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "flock_slam/flock/conflict.h"
#include "flock_slam/flock/exchange.h"
#include "flock_slam/flock/map_merge.h"
#include "flock_slam/flock/place_recognition.h"
#include "flock_slam/flock/relative_pose.h"
#include "flock_slam/geometry/laser_scan.h"

namespace flock_slam::flock {

struct FlockConfig {
  RelativePoseConfig relative_pose;
  MergeConfig merge;
  bool detect_conflicts = true;
  ConflictConfig conflicts;
  ProtocolConfig protocol;  // the rendezvous protocol's timings (exchange.h)
  // Place recognition between agents, no meeting needed (place_recognition.h);
  // off by default (flock offline: the scenario's place_recognition key too).
  bool place_recognition = false;
  PlaceConfig places;
};

// Reads config/flock.yaml (every key optional; unknown keys and bad values
// are errors naming the file and key).
FlockConfig load_flock_config(const std::string& path);
void validate(const FlockConfig& config);

// What the peer sends.
struct PeerView {
  std::string agent_id;
  const TbmGrid* map = nullptr;
  const geometry::LaserScan* scan = nullptr;
  geometry::Pose2 pose;  // its base in its own map, at the scan
  // Its recent scans' points at `pose` (RecentScans::view); used only when
  // this agent's config has recent_scans > 0.
  const std::vector<geometry::Point2>* recent = nullptr;
};

// How an alignment came out: the match's verdict, or why there was none.
enum class AlignVerdict : std::uint8_t { kAccepted, kBadPeerData, kEmptyMap, kTooFewPoints, kWeak, kAmbiguous };
const char* to_string(AlignVerdict verdict);
// Weak or ambiguous: a later scan may do (the protocol tries again).
inline bool retryable(AlignVerdict v) { return v == AlignVerdict::kWeak || v == AlignVerdict::kAmbiguous; }

struct Alignment {
  bool accepted = false;
  AlignVerdict verdict = AlignVerdict::kBadPeerData;
  std::string reason;  // the verdict for people, with its figures
  geometry::Pose2 peer_map_in_this_map;
  RelativePoseResult match;
  ConflictReport conflicts;
  double grid_ms = 0.0;      // building the search grids of this map
  double conflict_ms = 0.0;
  bool settled_by_memory = false;  // ambiguous alone, taken by the memory of earlier attempts (align_peer)
};

// What the computing agent keeps of its matches with one peer, as the
// peer's map frame in this map: the best and every refined candidate of
// its last attempt that got as far as the ambiguity test, and its last merge.
struct PeerHypotheses {
  std::vector<geometry::Pose2> last_attempt;
  std::optional<geometry::Pose2> merged;
};

// A proximity reading of the peer: the distance between the two robots'
// bases, and age_s, the time either robot could move between the reading
// and the scans of the attempt (each at up to range_speed_mps).
struct PeerRange {
  double distance_m = 0.0;
  double age_s = 0.0;
};
// A reading taken at reading_s, for an attempt that matches the peer's scan
// of peer_scan_s from this agent's pose of own_s (one clock): the peer may
// have moved for the one gap, this agent for the other, so the age is
// their sum.
inline PeerRange range_reading(double distance_m, double reading_s, double peer_scan_s, double own_s) {
  return {distance_m, std::abs(peer_scan_s - reading_s) + std::abs(own_s - reading_s)};
}

// Checks the peer's data (a map of the same cell size, not empty, a scan),
// then finds the relative pose and the conflicts. Never throws on bad peer
// data: it comes back rejected with the reason. With `memory` (the
// caller's, one per peer), an ambiguous match is taken when, of the poses
// that make it ambiguous, its best alone puts the peer where the last merge
// does (before one: where a candidate of the last attempt that was not weak
// does; RelativePoseConfig's hypothesis_tolerance_m / _rad), and the memory
// is brought up to this attempt. What it cannot know: a merge that was
// wrong is what later attempts are held to, and a peer that restarts with
// a new map under the same name is held to its old map's relation (which
// its new one agrees with only by chance).
// With `range` (a measured distance between the two, see PeerRange), only
// relations that put the peer's base at that distance from `this_pose`
// are searched (RelativePoseConfig's range_*).
Alignment align_peer(const TbmGrid& this_map, const geometry::Pose2& this_pose, const PeerView& peer,
                     const FlockConfig& config, PeerHypotheses* memory = nullptr, const PeerRange* range = nullptr);

// The ring a range allows (nullopt: ranges off, or the reading unusable:
// not finite, negative, older than range_max_age_s).
std::optional<RangeRing> range_ring(const geometry::Pose2& this_pose, const PeerRange& range,
                                   const RelativePoseConfig& config);

// A deep copy (grids own their tiles).
TbmGrid copy_map(const TbmGrid& map);

}  // namespace flock_slam::flock
