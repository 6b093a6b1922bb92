// Place recognition between robots (issue 19, item 3): two robots that
// mapped the same place find each other's maps without meeting. Every
// `spacing_m` driven, an agent describes the place it is in: ORB keypoints
// and descriptors of its own map's walls in a square of ± `radius_m` around
// its pose (the image conflict detection draws; ORB keeps none within its
// 31-pixel border), positions in its map frame. Descriptors
// are a few kB and go to every peer it has not merged with. A peer compares
// each one with the descriptors of its own places: mutual best Hamming
// matches with a distinct best (Lowe's ratio), then the rigid 2D transform
// most matches agree with (every pair of matches tried: deterministic, no
// seed), refined by least squares on its inliers. A candidate with
// `min_inliers` is verified as a meeting is: the peer's map and the scan it
// took at its place are requested, the usual branch-and-bound relative pose
// search (flock.relative_pose: ±5 m, any heading, min_score, ambiguity)
// runs around where the candidate puts the peer, and the merge goes ahead
// only when the search accepts and puts the peer where the candidate does
// (agree_m, agree_rad): two independent pieces of evidence. Verifications
// are budgeted (max_verifications_per_min) since each costs a meeting's
// search, and so are comparisons (max_comparisons_per_min), whose number a
// minute grows with the places an agent holds. ROS-free; flock offline runs
// it (scenario key place_recognition).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flock_slam/flock/map_merge.h"
#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/geometry/pose2.h"

namespace flock_slam::flock {

struct PlaceConfig {
  double spacing_m = 4.0;     // a place every this many metres driven
  double radius_m = 8.0;      // the map around the pose it describes (a square of ± this, at most 50 m)
  int orb_features = 200;     // keypoints kept, the strongest
  int min_keypoints = 30;     // a place with fewer is not described (nothing distinct)
  double occupied = 0.65;     // a cell drawn as wall
  int max_hamming = 64;       // a match: mutual best, at most this Hamming distance ...
  double ratio = 0.8;         // ... and this share of the next best
  int max_matches = 100;      // the best this many (by distance) enter the transform search
  double inlier_tolerance_m = 0.25;  // a match agrees with a transform within this
  int min_inliers = 12;       // a candidate: at least this many matches agree
  double agree_m = 0.5;       // the verified relation puts the peer this near where the candidate does ...
  double agree_rad = 0.15;    // ... and turned at most this
  double max_verifications_per_min = 4.0;  // per agent, on its clock (each is a meeting's search)
  // Comparisons of a heard place with one own place (~0.5 ms each), at most
  // this many in each minute of the agent's clock (0: unbounded; nothing
  // carried over to the next minute). Heard places wait in arrival order;
  // each pair of places is still compared once, later when the budget
  // binds (offline, pairs still waiting when the run ends are counted in
  // summary.json's comparisons_left): it bounds the CPU that a long run's
  // growing place lists cost.
  double max_comparisons_per_min = 3000.0;
  // A verified place merges only when a second one confirms it: another
  // own place, a peer place at least confirm_separation_m from the first
  // (their described regions mostly apart), and a relation that puts the
  // peer within confirm_m / confirm_rad of the first's at both peer places
  // (the two maps' drift between them stays within it). A symmetry of one
  // place's walls (a corridor turned 180°) passes the search alone.
  double confirm_m = 2.0;
  double confirm_rad = 0.1;
  double confirm_separation_m = 8.0;
  // A relation the conflict detection flags more of the maps for than a
  // clean merge does (the conflict bar: clean merges < 2 % flagged) is not
  // taken by place recognition (checked even with conflicts.enabled false,
  // whose merges then keep no region out): without a meeting nothing but the maps
  // speaks for it, and the maps disagree. (A meeting's merge keeps its
  // conflicts out instead.) A rotated or shifted ghost of repeated
  // structure agrees where it repeats and contradicts elsewhere.
  double max_flagged_share = 0.02;
};

void validate(const PlaceConfig& config);

// One place an agent described (its map frame).
struct PlaceDescriptor {
  std::string agent;
  int id = 0;
  geometry::Pose2 pose;  // the agent's base when it described the place
  std::vector<geometry::Point2> keypoints;                   // map frame, metres
  std::vector<std::array<std::uint8_t, 32>> descriptors;     // ORB, one per keypoint
  // What it costs on the link: a small header, each keypoint as two 16-bit
  // offsets from the pose (cm) and its 32-byte descriptor.
  std::size_t encoded_bytes() const { return 32 + keypoints.size() * 36; }
};

// A place's keypoints as they travel: two 16-bit offsets from its pose (cm)
// each; describe_place rounds them so, so what a peer compares is what was
// described.
std::vector<std::int16_t> keypoint_offsets_cm(const PlaceDescriptor& place);
std::vector<geometry::Point2> keypoints_from_offsets(const geometry::Pose2& pose, const std::vector<std::int16_t>& cm);


// The place around `pose` in `map` (fewer than min_keypoints keypoints: an
// empty descriptor), its keypoints rounded as they travel.
PlaceDescriptor describe_place(const TbmGrid& map, const geometry::Pose2& pose, const PlaceConfig& config);

struct PlaceMatch {
  int matches = 0;   // descriptor matches that passed the tests
  int inliers = 0;   // of them, agreeing with the transform
  double rms_m = 0.0;  // of the inliers after the least-squares fit
  geometry::Pose2 peer_map_in_this_map;  // maps the peer's map frame into this agent's
  bool candidate(const PlaceConfig& c) const { return inliers >= c.min_inliers; }
};

// `own` and `peer` of two agents' maps: the transform most matches agree with.
PlaceMatch match_places(const PlaceDescriptor& own, const PlaceDescriptor& peer, const PlaceConfig& config);

// A relation the search bore out at a pair of places, waiting for its confirmation.
struct VerifiedPlace {
  int own_place = 0, peer_place = 0;
  geometry::Pose2 peer_place_pose;  // the peer's base at its place (its map)
  geometry::Pose2 relation;         // the peer's map frame in this agent's
  geometry::Pose2 own_place_pose;   // this agent's base at its place (its map; for the peer's view of it)
};

// The index of the earlier verification (of the same peer) that confirms
// `now` (PlaceConfig's confirm_*), -1 when none does.
int confirmed_by(const std::vector<VerifiedPlace>& earlier, const VerifiedPlace& now, const PlaceConfig& config);

}  // namespace flock_slam::flock
