// The global layer of the per-agent SLAM (issue 15): the scans the local
// SLAM added to its map are kept, compactly, in submaps of a bounded number
// of scans; each submap is a node of a pose graph (slam/pose_graph.h) whose
// sequential edges are the local SLAM's own relative poses. Every few scans
// the last scans' points (a local view in the current scan's frame) are
// searched for, by branch and bound (matching/branch_and_bound_matcher.h),
// in the older submaps the robot is back near; an unambiguous match is a
// loop edge, the graph is optimised, and when scans moved the agent
// re-renders its grid from the stored scans at their optimised poses. The
// search window grows with the distance driven since the submap (the local
// SLAM's drift), so a long loop gets a wide search and a short one a narrow
// one. Deterministic for a seed: every search runs at a fixed point of the
// scan sequence. ROS-free; owned by the agent (slam/agent.h).
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <list>
#include <memory>
#include <optional>
#include <set>
#include <utility>
#include <string>
#include <vector>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/geometry/pose2.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/matching/branch_and_bound_matcher.h"
#include "flock_slam/matching/scan_points.h"
#include "flock_slam/slam/pose_graph.h"

namespace flock_slam::slam {

struct LoopClosureConfig {
  bool enabled = true;
  int submap_scans = 40;          // map scans per submap (a pose-graph node)
  int search_every_scans = 10;    // a loop search every this many map scans
  int query_scans = 15;           // the query: the last this many map scans' points ...
  double query_spacing_m = 0.15;  // ... thinned to one per square of this size
  double query_max_range_m = 15.0;  // ... and cut at this range
  double min_travel_m = 8.0;      // a submap is searched once the robot drove this far since it
  // The search window, ± around where the local SLAM puts the scan in the
  // old submap: a base plus the drift the local SLAM may have gathered per
  // metre driven since that submap, up to a cap.
  double window_m = 0.3;
  double window_per_m = 0.02;
  double window_max_m = 2.5;
  double window_rad = 0.05;
  double window_rad_per_m = 0.001;
  double window_max_rad = 0.2;
  double near_m = 3.0;            // a submap is near when the scan is this close to its poses' circle
  int max_candidates = 2;         // submaps searched per search, nearest first
  double min_score = 0.40;        // a match scores at least this (weighted mean occupancy) ...
  double max_ambiguity = 0.85;    // ... and a pose apart at most this share of it
  double runner_up_distance_m = 0.4;  // what "apart" means
  double runner_up_rotation_rad = 0.1;
  // Standard deviations of the edges: the local SLAM between consecutive
  // submaps (a base plus a share of the distance between them), a loop match.
  double sequential_sigma_m = 0.01;
  double sequential_sigma_per_m = 0.005;
  double sequential_sigma_rad = 0.002;
  double sequential_sigma_rad_per_m = 0.001;
  double loop_sigma_m = 0.03;
  double loop_sigma_rad = 0.005;
  // How well a match is fixed: the spread of the poses within spread_cells
  // of it scoring at least spread_share of it, plus loop_sigma_* as a floor.
  int spread_cells = 10;
  double spread_share = 0.95;
  // A match whose offset from where the local SLAM put the scan is below
  // this in those sigmas (chi², 3 degrees of freedom) means the local SLAM
  // closed the loop itself: kept as an anchor edge, nothing moves.
  double agree_chi2 = 9.0;
  // A match that moves the robot must be confirmed: this many matches
  // (from successive searches, within confirm_within_searches of the first)
  // putting it at the same place, within confirm_m and confirm_rad.
  int confirmations = 2;
  double confirm_m = 0.1;
  double confirm_rad = 0.02;
  int confirm_within_searches = 6;
  double max_loop_chi2 = 25.0;    // after optimising, a loop edge with a larger error is dropped
  double rerender_m = 0.02;       // a scan moved more than this: the agent re-renders its grid
  int cached_submap_grids = 2;    // submap grids kept for searching (built again when evicted)
  double submap_range_m = 15.0;   // a submap's grid holds returns up to this range (bounds its size)
  // true: searches run on a worker thread, one at a time, and their outcome
  // is acted on apply_after_scans map scans after they started (waiting for
  // it then if it is not done): off the scan path, and the same result on
  // any machine's speed, offline and on the robot. false: on the scan path,
  // acted on at once. 1 map scan: at 2, intel seed 9 loses track
  // (docs/loop_closure.md).
  bool background = true;
  int apply_after_scans = 1;
};

// A scan as the global layer keeps it: two bytes a beam.
struct CompactScan {
  geometry::StampNs stamp_ns = 0;
  geometry::Pose2 mount;
  float angle_min_rad = 0.0f;
  float angle_increment_rad = 0.0f;
  float range_min_m = 0.0f;
  float range_max_m = 0.0f;
  std::vector<std::uint16_t> ranges;  // kRangeUnitM units; kNoReturn, kUnusable
  std::vector<float> angles;          // only when the beams are not evenly spaced

  static constexpr double kRangeUnitM = 0.002;
  static constexpr std::uint16_t kNoReturn = 0xFFFF;
  static constexpr std::uint16_t kUnusable = 0;

  static CompactScan from(const geometry::LaserScan& scan);
  geometry::LaserScan expand() const;
  std::size_t bytes() const { return sizeof(*this) + ranges.capacity() * 2 + angles.capacity() * 4; }
};

// The spread of the poses about as good as a match (slam/loop_closure.cpp).
struct MatchSpread {
  double covariance_xy[3] = {0.0, 0.0, 0.0};  // xx, xy, yy in m², in the grid's frame
  double variance_theta = 0.0;                // rad²
};

// Over the translations within ±half_cells of `best` (at its heading) and
// the rotations within ±half_cells steps (at its position), the poses whose
// nearest-cell score is at least `share` of the best's: their covariance,
// plus a cell's (a step's) own. A direction still as good at the end of the
// sweep gets (2 × the sweep)² more: the geometry does not fix it.
MatchSpread match_spread(const matching::MatchGrid& grid, const matching::ScanPoints& query,
                         const geometry::Pose2& best, int half_cells, double share, double angular_step_rad);

// offset^T Σ^-1 offset for a position covariance and a heading variance.
double mahalanobis_sq(const double covariance_xy[3], double variance_theta, const geometry::Pose2& offset);

struct TimedPose {
  geometry::StampNs stamp_ns = 0;
  geometry::Pose2 pose;
};

struct LoopSearchReport {
  bool searched = false;
  int candidates = 0;
  int accepted = 0;        // loop edges added (and kept after optimising)
  bool optimised = false;  // the graph moved (a match disagreed with the local SLAM)
  int rejected_edges = 0;  // loop edges dropped after optimising
  double max_shift_m = 0.0;  // the largest move of a stored scan by the optimisation
  double cpu_ms = 0.0;         // on the calling thread (planning, acting on an outcome, optimising; the search when not in background)
  double worker_cpu_ms = 0.0;  // the search whose outcome was acted on, on the worker thread
  double wait_ms = 0.0;        // wall time waited for the worker's outcome (the worker was too slow)
  // When the graph moved on an outcome acted on after its search (in
  // background): the map scan the search was made at (its count, as
  // map_scans() gives it) and that scan's pose after the optimisation, for
  // the caller to carry its pose from there by odometry (the local SLAM's
  // own poses since may have snapped onto the old map).
  bool late = false;
  int searched_map_scan = -1;
  geometry::Pose2 searched_pose;
  std::string description;   // what was closed, for the log
};

class LoopClosure {
 public:
  LoopClosure(const LoopClosureConfig& config, double cell_size_m, const map::ScanUpdateConfig& update,
              const matching::ScanPointsConfig& points);
  ~LoopClosure();  // stops the worker (a search in flight is finished, its outcome dropped)
  LoopClosure(const LoopClosure&) = delete;
  LoopClosure& operator=(const LoopClosure&) = delete;

  // Every scan the agent did not skip, at its pose (for the trajectory).
  void add_pose(geometry::StampNs stamp, const geometry::Pose2& pose);
  // A scan the agent added to its map at `pose` (after add_pose). May
  // start a new submap. `points`, when given, are the scan's points as this
  // layer makes them (the ScanPointsConfig it was built with, no merge): the
  // agent's own when it merges none, so that they are not made twice.
  void add_map_scan(const geometry::LaserScan& scan, const geometry::Pose2& pose,
                    const matching::ScanPoints* points = nullptr);
  // Called after add_map_scan: acts on a search's outcome that is due
  // (optimises on a match), and every search_every_scans map scans starts a
  // search for a loop from the current scan (at `pose`).
  LoopSearchReport maybe_close(const geometry::Pose2& pose);

  // Where a pose the agent holds (in the frame before the last
  // optimisation) is now: the move of the active submap applied to it.
  geometry::Pose2 corrected(const geometry::Pose2& pose) const { return last_correction_ * pose; }

  // Every stored scan at its optimised pose, in the order they came.
  template <typename Visit>
  void for_each_map_scan(Visit&& visit) const {
    for (const Submap& s : submaps_) {
      const geometry::Pose2 origin = graph_.pose(s.node);
      for (const StoredScan& stored : s.scans) visit(stored.scan.expand(), origin * stored.local);
    }
  }

  std::vector<TimedPose> trajectory() const;
  int loop_closures() const { return loop_closures_; }  // anchors and corrections
  int anchors() const { return anchors_; }
  int corrections() const { return corrections_; }
  int rejected_loop_closures() const { return rejected_; }
  int submaps() const { return static_cast<int>(submaps_.size()); }
  int searches() const { return searches_; }
  int map_scans() const { return map_scans_; }  // map scans added so far
  double search_cpu_ms() const { return search_cpu_ms_; }  // the searches' CPU time, on whichever thread
  double wait_ms() const { return wait_ms_; }              // wall time the scan path waited for the worker
  std::size_t bytes() const;
  const PoseGraph& graph() const { return graph_; }

 private:
  struct StoredScan {
    geometry::Pose2 local;  // in the submap's frame
    CompactScan scan;
  };
  struct Submap {
    int node = 0;
    std::vector<StoredScan> scans;
    double travel_start_m = 0.0;  // distance driven when it was started
    double travel_end_m = 0.0;    // ... and when its last scan came
    // Extent in its own frame: centre of the scans' poses and a radius that
    // holds every pose.
    geometry::Point2 centre;
    double radius_m = 0.0;
  };
  struct SubmapGrid {
    int submap = 0;
    std::unique_ptr<matching::MatchGrid> match;
  };
  struct RecentScan {
    int submap = 0;
    geometry::Pose2 local;
    matching::ScanPoints points;
  };
  struct Pending {
    geometry::Pose2 correction;  // map-frame move of the robot the first match asks for
    int count = 0;
    std::vector<PoseGraphEdge> edges;
    int search = 0;  // the search that found the first
  };
  struct PoseRecord {
    geometry::StampNs stamp_ns = 0;
    int submap = 0;
    geometry::Pose2 local;
  };
  // A search as the scan path prepares it: everything the worker needs,
  // copied or pointing at finished submaps' scans (which never change).
  struct SearchJob {
    int search = 0;
    geometry::Pose2 pose;   // the current scan, map frame
    geometry::Pose2 local;  // ... in the active submap's frame
    int active = 0;
    matching::ScanPoints query;
    struct Candidate {
      int submap = 0;
      const std::vector<StoredScan>* scans = nullptr;
      geometry::Pose2 prior;  // the current scan in the candidate's frame
      bool around_hypothesis = false;  // searched around where a match to be confirmed puts the robot ...
      geometry::Pose2 estimate;        // ... rather than around the local SLAM's estimate (as prior, then)
      matching::BranchAndBoundConfig search;
    };
    std::vector<Candidate> candidates;
    int map_scan = 0;  // map scans when it was made
    int apply_at = 0;  // ... and when its outcome is acted on
  };
  // What the worker found: the first unambiguous match, if any.
  struct SearchOutcome {
    bool matched = false;
    int candidate = 0;
    matching::BranchAndBoundResult result;
    double covariance_xy[3] = {0.0, 0.0, 0.0};
    double variance_theta = 0.0;
    double cpu_ms = 0.0;
    std::string misses;  // the candidates that gave no match, and why (for the log)
  };
  class Worker;

  void start_submap(const geometry::Pose2& pose);
  void finish_extent(Submap* submap) const;
  std::optional<SearchJob> plan_search(const geometry::Pose2& pose);
  SearchOutcome run_search(const SearchJob& job);  // on the worker: touches only the job and the grid cache
  void apply(const SearchJob& job, const SearchOutcome& outcome, LoopSearchReport* report);
  const SubmapGrid& grid_of(int submap, const std::vector<StoredScan>& scans);
  matching::ScanPoints make_query(const geometry::Pose2& pose) const;
  // Per submap, the metres the local SLAM drove between it and the robot
  // along the shortest chain of evidence in the graph (docs/loop_closure.md).
  std::vector<double> driven_since() const;
  geometry::Pose2 global(int submap, const geometry::Pose2& local) const {
    return graph_.pose(submaps_[static_cast<std::size_t>(submap)].node) * local;
  }

  LoopClosureConfig config_;
  double cell_size_m_;
  map::ScanUpdateConfig update_;
  matching::ScanPointsConfig points_config_;
  PoseGraph graph_;
  std::deque<Submap> submaps_;  // a deque: a submap's address stays while the worker reads it
  std::vector<PoseRecord> poses_;
  std::deque<RecentScan> recent_;
  std::list<SubmapGrid> grids_;  // most recently used first; the worker's alone
  std::atomic<std::size_t> grid_bytes_{0};
  std::unique_ptr<Worker> worker_;      // with config.background, started with the first search
  std::optional<SearchJob> in_flight_;  // the search the worker has (or had) and its outcome is not acted on yet
  double search_cpu_ms_ = 0.0;
  double wait_ms_ = 0.0;
  std::set<std::pair<int, int>> linked_;  // (older, newer) submaps a loop edge joins
  geometry::Pose2 last_correction_;
  geometry::Pose2 last_pose_;
  bool have_last_pose_ = false;
  double travel_m_ = 0.0;
  int map_scans_ = 0;
  std::optional<Pending> pending_;
  int loop_closures_ = 0;
  int anchors_ = 0;
  int corrections_ = 0;
  int rejected_ = 0;
  int searches_ = 0;
};

}  // namespace flock_slam::slam
