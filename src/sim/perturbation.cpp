#include "flock_slam/sim/perturbation.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace flock_slam::sim {

PerturbationConfig parse_perturbations(const std::string& list, std::uint64_t seed) {
  PerturbationConfig c;
  c.seed = seed;
  std::stringstream in(list);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty() || name == "as_recorded") continue;
    if (name == "odom_noise") {
      // About the error the Freiburg logs' own odometry has per step
      // (docs/robustness.md), added once more: the odometry error doubled.
      c.odometry_noise_share = 0.05;
      c.odometry_noise_rad_per_m = 0.01;
    } else if (name == "drop_half") {
      c.keep_every_scan = 2;
    } else if (name == "beams_third") {
      c.keep_every_beam = 3;
    } else if (name == "range20") {
      c.max_range_m = 20.0;
    } else if (name == "start_middle") {
      c.start_fraction = 0.5;
    } else {
      throw std::invalid_argument("unknown perturbation '" + name +
                                  "' (valid: as_recorded, odom_noise, drop_half, beams_third, range20, start_middle)");
    }
  }
  return c;
}

Perturbation::Perturbation(const PerturbationConfig& config, std::size_t scans_in_log)
    : config_(config),
      first_index_(static_cast<std::size_t>(std::floor(std::clamp(config.start_fraction, 0.0, 1.0) * scans_in_log))),
      random_(config.seed) {
  if (config_.keep_every_scan < 1 || config_.keep_every_beam < 1) {
    throw std::invalid_argument("Perturbation: keep_every_scan and keep_every_beam must be >= 1");
  }
}

bool Perturbation::keep(std::size_t index) const {
  return index >= first_index_ && (index - first_index_) % static_cast<std::size_t>(config_.keep_every_scan) == 0;
}

void Perturbation::apply(geometry::LaserScan* scan, std::optional<geometry::Pose2>* odom) {
  if (config_.keep_every_beam > 1) {
    std::vector<geometry::Beam> kept;
    kept.reserve(scan->beams.size() / static_cast<std::size_t>(config_.keep_every_beam) + 1);
    for (std::size_t i = 0; i < scan->beams.size(); i += static_cast<std::size_t>(config_.keep_every_beam)) {
      kept.push_back(scan->beams[i]);
    }
    scan->beams.swap(kept);
  }
  if (config_.max_range_m > 0.0) {
    for (geometry::Beam& b : scan->beams) {
      if (b.status == geometry::BeamStatus::kValid && b.range_m > config_.max_range_m) {
        b.status = geometry::BeamStatus::kNoReturn;
        b.range_m = config_.max_range_m;
      }
    }
    scan->range_max_m = std::min(scan->range_max_m, config_.max_range_m);
  }
  if (!odom->has_value()) return;
  const geometry::Pose2 recorded = **odom;
  if (config_.odometry_noise_share > 0.0 || config_.odometry_noise_rad_per_m > 0.0) {
    if (last_recorded_ && last_perturbed_) {
      const geometry::Pose2 step = last_recorded_->between(recorded);
      const double length = step.translation_norm();
      const double sigma_t = config_.odometry_noise_share * length;
      const double sigma_r =
          config_.odometry_noise_share * std::abs(step.theta()) + config_.odometry_noise_rad_per_m * length;
      const geometry::Pose2 noise(random_.gaussian(sigma_t), random_.gaussian(sigma_t), random_.gaussian(sigma_r));
      **odom = *last_perturbed_ * step * noise;
    }
  }
  last_recorded_ = recorded;
  last_perturbed_ = **odom;
}

}  // namespace flock_slam::sim
