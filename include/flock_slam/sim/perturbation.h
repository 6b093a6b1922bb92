// Degradations of a recorded log, applied as it is read (issue 15's
// robustness benchmark): the same log with noisier odometry, half its scans,
// a third of its beams, a shorter lidar, or only its second half. Each is a
// mechanism a real robot meets (a worse encoder, a slower or cheaper lidar,
// a robot started mid-mission), so a core that holds only on the logs as
// recorded shows it here. Seeded: a perturbation and a seed give the same
// input bit for bit. ROS-free; `flock offline --perturb` applies it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "flock_slam/common/random.h"
#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/geometry/pose2.h"

namespace flock_slam::sim {

struct PerturbationConfig {
  // Odometry noise added to every step between scans, on top of what the
  // log has: sigma = share × the step (translation) and share × the turn
  // plus per-metre × the step (rotation). 0: off.
  double odometry_noise_share = 0.0;
  double odometry_noise_rad_per_m = 0.0;
  int keep_every_scan = 1;   // 2: every second scan dropped
  int keep_every_beam = 1;   // 3: a third of the beams
  double max_range_m = 0.0;  // > 0: returns beyond are no return
  double start_fraction = 0.0;  // skip this share of the scans (0.5: start from the middle)
  std::uint64_t seed = 1;
};

// A comma-separated list of named perturbations: as_recorded, odom_noise,
// drop_half, beams_third, range20, start_middle. Throws
// std::invalid_argument naming the valid ones on an unknown name.
PerturbationConfig parse_perturbations(const std::string& list, std::uint64_t seed);

class Perturbation {
 public:
  Perturbation(const PerturbationConfig& config, std::size_t scans_in_log);

  // Whether scan `index` (0-based, in log order) is used at all.
  bool keep(std::size_t index) const;
  // Degrades a kept scan and its odometry pose (odom → base_link), in order.
  void apply(geometry::LaserScan* scan, std::optional<geometry::Pose2>* odom);

  const PerturbationConfig& config() const { return config_; }

 private:
  PerturbationConfig config_;
  std::size_t first_index_ = 0;
  common::Random random_;
  std::optional<geometry::Pose2> last_recorded_;   // the log's odometry at the last kept scan
  std::optional<geometry::Pose2> last_perturbed_;  // ... and what we handed on for it
};

}  // namespace flock_slam::sim
