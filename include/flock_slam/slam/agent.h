// The per-agent SLAM loop (method.md §2): for each scan, a filter hook may
// drop it; otherwise the prior (last pose ⊕ odometry step) is refined by the
// Monte-Carlo matcher against the agent's map and the scan is added to the
// map from the corrected pose. Above that local SLAM, a global layer
// (slam/loop_closure.h) keeps the map's scans in submaps, searches for loop
// closures and optimises a pose graph; when that moves scans, the grid is
// re-rendered from them at their optimised poses and the agent goes on from
// its corrected pose. ROS-free; flock_offline and flock_slam_node drive it.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/slam/config.h"
#include "flock_slam/slam/loop_closure.h"

namespace flock_slam::slam {

// Decides whether a scan is worth processing (the correlation filter, later).
class ScanFilterHook {
 public:
  virtual ~ScanFilterHook() = default;
  // True to process the scan; `reason` explains the decision.
  virtual bool accept(const geometry::LaserScan& scan, const geometry::Pose2& prior, std::string* reason) = 0;
  virtual void reset() {}
};

enum class StepStatus {
  kInitialized,  // the first usable scan: it starts the map at the origin
  kMatched,      // matched and (maybe) added to the map
  kFiltered,     // dropped by the filter hook: the pose follows odometry
  kSkipped,      // unusable (too few points, time going backwards): ignored
};

const char* to_string(StepStatus status);

struct StepResult {
  StepStatus status = StepStatus::kSkipped;
  std::string reason;  // why it was skipped or filtered, or a warning
  std::string note;    // what the matcher did out of the ordinary (an odometry dispute settled): a log line, no warning
  geometry::Pose2 pose;  // base_link in the map frame after this scan
  double score = 0.0;
  double prior_score = 0.0;
  int evaluations = 0;
  int points = 0;
  bool map_updated = false;
  double match_ms = 0.0;   // thread CPU time
  double update_ms = 0.0;  // thread CPU time
  double filter_us = 0.0;  // thread CPU time of the filter's decision
  double loop_ms = 0.0;    // thread CPU time of the loop search, optimisation and re-render
  bool loop_closed = false;     // a loop edge was added: the pose graph moved
  bool map_rerendered = false;  // ... and the grid was rendered again from the stored scans
  std::string loop_match;       // a loop match's verdict (anchor, to be confirmed, confirmed, dropped); "" without one
};

// What the global layer did so far.
struct GlobalStats {
  bool enabled = false;
  int submaps = 0;
  int searches = 0;
  int loop_closures = 0;           // matches that moved the graph
  int loop_anchors = 0;            // matches that agreed with the local SLAM (kept as edges)
  int rejected_loop_closures = 0;  // loop edges the optimised graph disagreed with
  int rerenders = 0;
  double loop_cpu_ms = 0.0;  // searches and optimisations, on every thread
  double loop_scan_path_cpu_ms = 0.0;  // ... the part on the scan path (planning, optimising)
  double loop_wait_ms = 0.0;  // wall time the scan path waited for the worker's search
  double rerender_cpu_ms = 0.0;
  std::size_t bytes = 0;     // stored scans, poses and cached submap grids
  int restarted_matches = 0; // local matches searched again for landing far from the prior
  int alternative_searches = 0;  // scans also matched from odometry's pose for a disputed previous match
  int alternatives_taken = 0;    // ... where that won
};

class Agent {
 public:
  virtual ~Agent() = default;

  // `odom_pose` is odom → base_link at the scan's stamp, when there is odometry.
  virtual StepResult process(const geometry::LaserScan& scan, const std::optional<geometry::Pose2>& odom_pose) = 0;

  virtual geometry::Pose2 pose() const = 0;
  // map → odom (REP-105) from the last processed scan; identity without odometry.
  virtual geometry::Pose2 map_to_odom() const = 0;
  virtual bool initialized() const = 0;
  virtual void reset() = 0;

  // The map as a map_server image (trinary: occupied 0, free 254, unknown 205).
  virtual io::MapImage occupancy_image() const = 0;
  // Per-cell occupancy probability 0..100, -1 unknown, row 0 = bottom (nav_msgs/OccupancyGrid order).
  virtual void occupancy_grid(std::vector<std::int8_t>* data, int* width, int* height, double* origin_x_m,
                              double* origin_y_m) const = 0;
  virtual void save_map(const std::string& tbm_path) const = 0;
  // The map as a .tbm file's bytes (map/map_file.h): encoded under the
  // caller's lock, written to disk after it.
  virtual std::vector<std::uint8_t> encoded_map() const = 0;
  // Goes on from a saved map (`tbm` as encoded_map gave it; throws
  // std::runtime_error when it is not a valid map of this cell model): the
  // next scan is matched against it, from map_to_odom * odometry when both
  // are known (the robot's odometry went on while the node was down), else
  // from `pose`.
  virtual void resume(const std::vector<std::uint8_t>& tbm, const geometry::Pose2& pose,
                      const std::optional<geometry::Pose2>& map_to_odom) = 0;
  virtual std::size_t map_bytes() const = 0;
  // Every scan that was not skipped, at its pose after the last optimisation
  // (empty without the global layer: the poses the steps returned stand).
  virtual std::vector<TimedPose> optimized_trajectory() const = 0;
  // Every scan the global layer keeps (the map scans, their stamps kept) at
  // its optimised pose, in the order they came; none without the layer.
  using MapScanVisit = std::function<void(const geometry::LaserScan& scan, const geometry::Pose2& pose)>;
  virtual void for_each_map_scan(const MapScanVisit& visit) const { (void)visit; }
  virtual GlobalStats global_stats() const = 0;
  virtual const SlamConfig& config() const = 0;

  // The TBM grid, for the flock to match against and merge into (after a
  // merge the agent goes on in the merged map); null for other cell models.
  // The writable one marks the map as holding what its stored scans do not:
  // from then on a loop closure corrects poses but no longer re-renders it.
  virtual map::GridMap<map::TbmCell>* tbm_map() { return nullptr; }
  virtual const map::GridMap<map::TbmCell>* tbm_map() const { return nullptr; }
  bool has_tbm_map() const { return own_tbm_map() != nullptr; }  // (without composing)

  // The peers' evidence kept apart (flock/peer_layers.h): `compose` writes
  // what the peers sent into a copy of this agent's own map. Once it is
  // set, the agent keeps two grids: its own (what its scans saw, re-rendered
  // by its loop closures) and the composed one (its own with the peers'
  // over it), which tbm_map() gives and the map outputs show; the matcher
  // tracks against the composed one, or with track_own against the own one.
  // Every map scan goes into both; the composed one is made again from the
  // own one by compose() at recompose() (the caller's layers changed). Loop
  // closures then correct poses but re-render neither (a rigid layer and an
  // own map re-rendered under it bend apart), except with track_own: the own
  // map is re-rendered as without layers, and the composed one made again.
  // For the TBM cell model only (std::logic_error otherwise).
  using Compose = std::function<void(map::GridMap<map::TbmCell>* composed)>;
  // track_own: the local matcher tracks against this agent's own evidence
  // (and a loop closure re-renders it); the composed map is what it
  // publishes, saves and offers. false: it tracks against the composed map.
  virtual void set_compose(Compose compose, bool track_own = false) = 0;
  virtual void recompose() = 0;
  virtual bool composing() const = 0;  // a compose is set
  // This agent's own evidence (tbm_map() until a compose is set).
  virtual const map::GridMap<map::TbmCell>* own_tbm_map() const { return tbm_map(); }

  void set_filter(std::unique_ptr<ScanFilterHook> filter) { filter_ = std::move(filter); }

 protected:
  std::unique_ptr<ScanFilterHook> filter_;
};

// The agent for config.cell_model; throws std::invalid_argument listing the
// valid models on an unknown one.
std::unique_ptr<Agent> make_agent(const SlamConfig& config);

}  // namespace flock_slam::slam
