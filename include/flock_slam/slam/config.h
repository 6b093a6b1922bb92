// The single-agent SLAM configuration: cell model, grid, map update, scan
// points, matcher and the guards on bad input. Read from config/slam.yaml
// (every key documented there); unknown keys and bad values are errors.
#pragma once

#include <cstdint>
#include <string>

#include "flock_slam/filter/correlation_filter.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/matching/monte_carlo_matcher.h"
#include "flock_slam/matching/scan_points.h"
#include "flock_slam/slam/loop_closure.h"

namespace flock_slam::slam {

// Where a dataset's scans and odometry are (the config's `input:` block):
// what `flock offline` uses when its command line does not say, so that a
// preset (config/mit_stata.yaml) fits its bags as they come. Empty: found
// from the bag (its only LaserScan topic, the laser frame's static parent).
struct InputConfig {
  std::string scan_topic;
  std::string odom_source;  // auto | tf | odom_topic | none
  std::string odom_topic;
  std::string odom_frame;
  std::string base_frame;
};

// When a local match disagrees with odometry (issue 15, item 1). Odometry
// errs in proportion to the step it measured (per metre driven, per radian
// turned); a match is good to about a cell and a few degrees. A match
// further from odometry's prior than `sigmas` times both is disputed: either
// odometry erred (fr079 reports forward motion while the robot backs up) or
// the scan did (intel has scans stamped out of order, whose true pose is
// not where odometry says). The next scan settles it: it is matched both
// from the disputed match and from odometry's pose for that scan, and the
// better objective wins. One extra search, only after a dispute.
struct OdometryGateConfig {
  bool enabled = true;
  double translation_per_m = 0.1;     // odometry's translation error per metre driven
  double translation_per_rad = 0.05;  // ... per radian turned (m/rad)
  double rotation_per_rad = 0.3;      // its heading error per radian turned
  double rotation_per_m = 0.05;       // ... per metre driven (rad/m)
  double scan_sigma_m = 0.05;         // the match's own uncertainty
  double scan_sigma_rad = 0.05;
  double sigmas = 3.0;
  // Also search from the motion kept until now when odometry's step
  // disputes it.
  bool constant_velocity = true;
};

// A young map (issue 18, docs/benchmarks.md "Speed", eighth step). The
// first scans' map is the scene seen from where the robot started, with an
// occupied blur reaching map_update.blur_m in front of every wall: until the
// robot has moved beyond it, a match can slide inside that blur towards
// where the first scans were taken and stay there, the whole map shifted
// (a quarter of the simulated robots' starts, 0.07-0.28 m, with either
// step). Odometry over those first decimetres is the better witness, so
// the prior's translation weight is at least `prior_translation_weight`
// until the robot has been `travel_m` from the map's first pose, and only
// where odometry is there. A resumed map is not young. 0: off.
struct YoungMapConfig {
  double travel_m = 0.3;                   // the default blur's reach
  double prior_translation_weight = 20.0;  // per m², as matcher.prior_translation_weight
};

// The default per-scan step (issue 18, docs/benchmarks.md "Speed"): the
// components' own defaults are the thesis's (config/thesis_step.yaml puts
// them back); the agent's default leaves them in three places, for half the
// instructions and a lower error on the Freiburg logs.
inline map::ScanUpdateConfig default_map_update() {
  map::ScanUpdateConfig c;
  c.free_once_per_scan = true;  // a scan frees a cell once
  return c;
}
inline matching::ScanPointsConfig default_scan_points() {
  matching::ScanPointsConfig c;
  c.merge_within_m = 0.05;  // a dense lidar's near returns become one point
  return c;
}
inline matching::MonteCarloConfig default_matcher() {
  matching::MonteCarloConfig c;
  c.refine_iterations = 30;  // Newton steps below a cell of spread
  return c;
}

struct SlamConfig {
  InputConfig input;
  std::string cell_model = "tbm";  // tbm | bayes
  double cell_size_m = 0.05;
  bool use_odometry = true;
  std::uint64_t seed = 1;
  std::string filter = "none";  // none | correlation (method.md §3)
  filter::FilterConfig correlation_filter;
  map::ScanUpdateConfig map_update = default_map_update();
  matching::ScanPointsConfig scan_points = default_scan_points();
  matching::MonteCarloConfig matcher = default_matcher();
  OdometryGateConfig odometry_gate;
  YoungMapConfig young_map;
  LoopClosureConfig loop_closure;  // the global layer: submaps, loop search, pose graph
  int min_valid_points = 10;       // fewer valid returns: the scan is not used
  double max_odom_jump_m = 2.0;    // larger odometry steps between scans are ignored
  double max_odom_jump_rad = 1.5;
  double min_update_travel_m = 0.0;    // add a scan to the map only after this much motion
  double min_update_rotation_rad = 0.0;
  // The image written as map.pgm: map_server's trinary thresholds.
  double occupied_threshold = 0.65;
  double free_threshold = 0.196;
};

// Throws std::runtime_error naming the file and key.
SlamConfig load_slam_config(const std::string& path);

}  // namespace flock_slam::slam
