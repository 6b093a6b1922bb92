// Where one agent is in another's map (method.md §4, "relative pose"): the
// other agent's scan (its points in its base frame) is matched against this
// agent's whole map over a wide window around a prior — by default ±5 m and
// any heading around this agent's own pose, since the two met. A coarse
// branch-and-bound search on a max-pooled 2×-coarser grid with thinned
// points finds the candidate, a fine branch-and-bound search at full
// resolution refines it, and the match is accepted only when it scores well
// and no pose clearly apart from it scores nearly as well (the ambiguity).
// With score_observed_only, "scores well" is asked of the query points on
// cells this map observed: the peer's last scans (recent_scans) bring
// evidence from where this agent never was, which can neither confirm nor
// contradict a pose. score_observed_only is the default, with the paired
// ambiguity test below; the recent scans are opt-in (docs/benchmarks.md,
// issue 19's fourteenth step).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/geometry/pose2.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/matching/branch_and_bound_matcher.h"
#include "flock_slam/matching/scan_points.h"

namespace flock_slam::flock {

struct RelativePoseConfig {
  double window_translation_m = 5.0;  // ± around the prior, in x and y
  double window_rotation_rad = 3.141592653589793;
  int coarsen = 3;                    // the global search's cell: this many map cells a side
  int levels = 5;                     // its pyramid: the coarsest node covers 2^levels coarse cells
  double search_point_spacing_m = 0.15;  // points thinned for the global search
  double search_max_range_m = 15.0;     // and cut at this range (sets the angular step too)
  double refine_window_m = 0.3;         // ± of the fine search around the coarse result
  double refine_window_rad = 0.05;
  double refine_point_spacing_m = 0.05;
  int polish_evaluations = 300;  // then Monte-Carlo with bilinear scores, below a cell (0: off)
  double polish_sigma_rad = 0.01;  // its rotation step (translation: one cell)
  int polish_levels = 3;           // its step halvings
  double polish_max_turn_rad = 0.02;  // a polish that moves more than a cell or this much is not taken
  std::uint64_t polish_seed = 1;   // fixed: the same query gives the same pose
  // Acceptance.
  double min_score = 0.45;      // fine score (weighted mean occupancy at the points)
  // true: min_score is asked of the points on cells this map has observed
  // (free or occupied: the ones that can confirm or contradict), and at
  // least min_observed_share of the points must be on such cells; false:
  // of every point (a point on a cell never observed scores unknown_score).
  bool score_observed_only = true;
  double min_observed_share = 0.5;
  double max_ambiguity = 0.9;   // runner-up / best, fine scores, at most
  // > 0: the ambiguity is judged on the evidence that tells two poses apart,
  // not on their total scores. For the best and each pose apart, every
  // refine point's occupancy at the one minus at the other, averaged over
  // blocks of ambiguity_block_m of the query (a wall's neighbouring points
  // are one observation); a pose apart competes unless the blocks' mean
  // difference is at least ambiguity_min_t of its standard error (a one-
  // sample t statistic). With many blocks both poses explain alike it tends
  // to sum(d) / sqrt(sum(d^2)) over the blocks that differ, at most the
  // square root of their number: it counts the blocks that tell the two
  // apart (t 2: about four of them all one way), where shared walls dilute
  // a ratio of total scores. 0: the ratio max_ambiguity.
  double ambiguity_min_t = 2.0;
  double ambiguity_block_m = 0.5;
  double coarse_share = 0.8;    // poses apart above this share of the coarse best are refined as runner-ups
  int max_candidates = 16;      // ... at most this many; more: ambiguous
  double runner_up_min_distance_m = 0.5;  // what "clearly apart" means
  double runner_up_min_rotation_rad = 0.2;
  int min_points = 30;          // fewer usable points: rejected
  double unknown_score = 0.0;   // what a never-observed cell of this map scores
  // The query: the scan, and a virtual 360° scan ray-cast in the sending
  // agent's own map around its pose (a 180° scan alone fits too many places).
  double map_query_radius_m = 8.0;  // 0: the scan alone
  int map_query_rays = 720;
  double map_query_occupied = 0.6;  // a ray stops at the first cell this likely occupied
  bool map_query_visible_only = true;  // false: every wall cell of the peer's map in the radius
  // The peer's own recent scans (RecentScans): the last this many, taken at
  // least recent_spacing_m or recent_turn_rad apart, at the poses its local
  // SLAM gave them, added to the query (0: none). Both ends' setting: an
  // agent offers them when it keeps them, and uses a peer's only when its
  // own recent_scans > 0.
  int recent_scans = 0;
  double recent_spacing_m = 0.3;
  double recent_turn_rad = 0.2;
  // An ambiguous match is taken when, of the poses that make it ambiguous,
  // its best alone puts the peer where the last merge with this peer does
  // (before one: where a candidate of the last attempt does), within these
  // (align_peer with a PeerHypotheses; either 0: off). The true relation
  // of two maps stays put while the robots move; a ghost that is a symmetry
  // of only the place where they are moves with them; one that is a
  // symmetry of all either map holds stays put too, and stays ambiguous.
  double hypothesis_tolerance_m = 0.25;
  double hypothesis_tolerance_rad = 0.1;
  // A measured distance between the two robots (a proximity reading, the
  // meeting's own evidence; align_peer with a PeerRange) limits the search
  // to the peer's bases at that distance from this agent's, within
  // range_tolerance_m (0: ranges unused) plus range_speed_mps (a robot's
  // top speed) for every second either robot moved between the reading
  // and its scan. Readings older than range_max_age_s are not used.
  double range_tolerance_m = 0.3;
  double range_speed_mps = 1.0;
  double range_max_age_s = 1.0;
};

// Where the peer's base may be: between min_m and max_m of (x, y), this map.
struct RangeRing {
  double x = 0.0, y = 0.0;
  double min_m = 0.0, max_m = 0.0;
};

// What an agent keeps of its own last scans for the query it offers: their
// points (base frame, unit weights, every return) and the poses its SLAM
// gave them. Cheap: a few dozen scans' points.
class RecentScans {
 public:
  explicit RecentScans(const RelativePoseConfig& config) : config_(config) {}
  // A SLAM step's scan at the pose it gave. With `frame_moved` (the step
  // closed a loop that moved the pose graph) the scans kept so far are at
  // poses of the old frame, and the relative poses to them are no longer
  // what the SLAM holds: dropped first. The node and flock offline both
  // feed every step this way.
  void add(const geometry::LaserScan& scan, const geometry::Pose2& pose, bool frame_moved = false);
  void clear() { scans_.clear(); }  // the agent was reset
  // Their points in the frame of `now` (the agent's latest pose), newest scan first.
  std::vector<geometry::Point2> view(const geometry::Pose2& now) const;
  std::size_t size() const { return scans_.size(); }

 private:
  struct Kept {
    geometry::Pose2 pose;
    std::vector<geometry::Point2> points;
  };
  RelativePoseConfig config_;
  std::vector<Kept> scans_;  // oldest first
};

// The points matched for one query, in the sending agent's base frame.
struct QueryPoints {
  matching::ScanPoints search;  // thinned for the global search
  matching::ScanPoints refine;  // denser, for the refinement
};

// Rays cast from `pose` in `map`: where each first meets a cell at least
// `occupied` likely, in the pose's frame (a 360° scan of what the map holds).
std::vector<geometry::Point2> virtual_scan(const map::GridMap<map::TbmCell>& map, const geometry::Pose2& pose,
                                           double radius_m, int rays, double occupied);

// From the agent's scan and/or its own map and pose in it (either may be
// null); unit weights.
QueryPoints make_query(const geometry::LaserScan* scan, const map::GridMap<map::TbmCell>* own_map,
                       const geometry::Pose2& own_pose, const RelativePoseConfig& config,
                       const std::vector<geometry::Point2>* recent = nullptr);

// Why a relative pose was taken or not. Weak and ambiguous matches may be
// tried again with a later scan; the others not.
enum class MatchVerdict : std::uint8_t { kAccepted, kTooFewPoints, kWeak, kAmbiguous };
const char* to_string(MatchVerdict verdict);
// Of a weak match, which test it failed: no pose in the window at min_score
// (the coarse search), too few points on cells this map observed, or a best
// pose below min_score.
enum class WeakReason : std::uint8_t { kNone, kNothingInWindow, kUnobserved, kLowScore };

struct RelativePoseResult {
  bool accepted = false;
  MatchVerdict verdict = MatchVerdict::kTooFewPoints;
  WeakReason weak = WeakReason::kNone;  // with verdict kWeak
  std::string reason;       // the verdict for people, with its figures"
  geometry::Pose2 pose;     // the scan's base in this map (accepted or not: the best found)
  double score = 0.0;       // fine score at `pose`
  // With score_observed_only (else 0): the share of the refine points on
  // cells this map observed, and the fine score over those alone.
  double observed_share = 0.0;
  double observed_score = 0.0;
  double coarse_score = 0.0;
  double runner_up_score = 0.0;  // fine, the best refined candidate apart
  geometry::Pose2 runner_up;
  // Every refined candidate apart from the best (those above max_ambiguity
  // of its score make the match ambiguous, with the runner-up as measured
  // while the best was being found); complete unless the coarse candidates
  // reached max_candidates.
  struct Contender {
    geometry::Pose2 pose;
    double share = 0.0;  // its score over the best's
    double t = 0.0;      // with ambiguity_min_t > 0: the best's lead over it in standard errors (else 0)
    bool competes = false;  // it makes the match ambiguous (share > max_ambiguity, or t < ambiguity_min_t)
  };
  std::vector<Contender> contenders;
  bool contenders_complete = true;
  int candidates = 0;            // refined runner-up candidates
  double ambiguity = 1.0;
  // With ambiguity_min_t > 0: the least lead of the best over a pose apart,
  // in standard errors (infinity when none is apart; 0 with an incomplete
  // list). 0 with the ratio.
  double distinct_t = 0.0;
  int points = 0;
  bool ringed = false;  // searched only at a measured range (RangeRing)
  long nodes = 0;
  double cpu_ms = 0.0;      // thread CPU time of the search (not of building the grids)
};

// Built once per map (the grids cost a few tens of ms for a 50 × 50 m map);
// estimate() is const and may be called for many scans.
class RelativePoseEstimator {
 public:
  // Throws std::invalid_argument on an empty map or a bad config.
  RelativePoseEstimator(const map::GridMap<map::TbmCell>& map, const RelativePoseConfig& config);
  ~RelativePoseEstimator();

  // `scan` seen from a base that is near `prior` in this map (within the window).
  RelativePoseResult estimate(const geometry::LaserScan& scan, const geometry::Pose2& prior) const;
  // The same for a prepared query (make_query).
  // With `ring`, only poses of the peer's base in it are searched.
  RelativePoseResult estimate(const QueryPoints& query, const geometry::Pose2& prior,
                              const RangeRing* ring = nullptr) const;

  // The fine score of the query's refine points at `pose` (the acceptance score).
  double score_at(const QueryPoints& query, const geometry::Pose2& pose) const;

  const RelativePoseConfig& config() const { return config_; }
  std::size_t grid_bytes() const;
  double build_ms() const { return build_ms_; }

 private:
  RelativePoseConfig config_;
  std::unique_ptr<matching::MatchGrid> coarse_;
  const map::GridMap<map::TbmCell>* map_;
  std::unique_ptr<matching::MatchGrid> fine_;
  matching::BranchAndBoundResult refine(const matching::ScanPoints& points, const geometry::Pose2& around,
                                        const RangeRing* ring) const;
  struct Fit {
    double score = 0.0, observed_share = 0.0, observed_score = 0.0;
  };
  Fit fit_at(const matching::ScanPoints& points, const geometry::Pose2& pose) const;
  // The paired test's view of the best pose, taken once a match: each refine
  // point's occupancy at the best pose and its block of the query.
  struct PairedBase {
    std::vector<double> best;
    std::vector<std::size_t> block;  // blocks numbered in the order of their keys
    std::size_t blocks = 0;
  };
  PairedBase paired_base(const matching::ScanPoints& points, const geometry::Pose2& best) const;
  double lead_t(const matching::ScanPoints& points, const PairedBase& base, const geometry::Pose2& other) const;
  double build_ms_ = 0.0;
};

void validate(const RelativePoseConfig& config);

// Whether two relations (a peer's map frame in this map) put the peer, at
// `peer_pose` in its own map, within `metres` and `radians` of each other:
// compared where the peer is, not at its map's origin (a turn there moves
// an origin 50 m away by 50 × the turn). The memory of a meeting's
// attempts and place recognition's checks both ask this.
bool relations_within(const geometry::Pose2& a, const geometry::Pose2& b, const geometry::Pose2& peer_pose,
                      double metres, double radians);

}  // namespace flock_slam::flock
