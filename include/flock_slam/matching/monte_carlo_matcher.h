// The Monte-Carlo scan matcher (method.md §2.3, thesis Fig. 3.3): a
// stochastic local search around the prior pose. It samples poses from a
// Gaussian around the best one so far, keeps a sample that scores higher,
// and halves the search spread after a run of failures (coarse to fine),
// until a budget of score evaluations is spent. The sample sequence depends
// only on the seed, never on the budget, so a larger budget can only end at
// a pose whose objective (score minus the cost of leaving the prior) is at
// least as high: it is anytime.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "flock_slam/common/random.h"
#include "flock_slam/geometry/pose2.h"
#include "flock_slam/matching/scan_scorer.h"

namespace flock_slam::matching {

struct MonteCarloConfig {
  int budget_evaluations = 400;
  double sigma_translation_m = 0.25;
  double sigma_rotation_rad = 0.2;
  int failures_per_level = 60;  // consecutive failures before the spread halves
  int levels = 6;               // halvings; the finest level then runs to the budget
  bool bilinear = true;
  // Cost of straying from the prior, subtracted from the score: along a
  // corridor the map cannot tell positions apart, and odometry should win.
  double prior_translation_weight = 1.0;  // per m²
  double prior_rotation_weight = 1.0;     // per rad²
  // The odometry step at which each weight halves (0: constant weights):
  // odometry errs in proportion to the motion, so a long step or a sharp
  // turn loosens the prior, while a robot driving straight along a corridor
  // stays held by it.
  double prior_translation_scale_m = 0.0;
  double prior_rotation_scale_rad = 0.1;
  // ... but never below this share of it: however sharp the turn, a match
  // half a turn away from odometry stays costly.
  double prior_min_share = 0.1;
  // The agent searches again this many times when a match lands further
  // than these from the prior, and keeps the best (0: never).
  int far_restarts = 3;
  double far_translation_m = 0.3;
  double far_rotation_rad = 0.15;
};

// The prior's weights for an odometry step of `translation_m` and
// `rotation_rad`: w · max(min_share, 1 / (1 + (step / scale)²)) for each.
inline MonteCarloConfig scaled_for_step(MonteCarloConfig config, double translation_m, double rotation_rad) {
  const double min_share = config.prior_min_share;
  const auto scale = [min_share](double weight, double step, double scale_at) {
    if (scale_at <= 0.0) return weight;
    const double r = step / scale_at;
    return weight * std::max(min_share, 1.0 / (1.0 + r * r));
  };
  config.prior_translation_weight =
      scale(config.prior_translation_weight, translation_m, config.prior_translation_scale_m);
  config.prior_rotation_weight = scale(config.prior_rotation_weight, std::abs(rotation_rad), config.prior_rotation_scale_rad);
  return config;
}

struct MatchResult {
  geometry::Pose2 pose;
  double score = 0.0;      // the scan's score at `pose`, without the prior's cost
  double objective = 0.0;  // score minus the prior's cost: what the search maximises
  double prior_score = 0.0;
  int evaluations = 0;
  int improvements = 0;
};

// `start`, when given, is where the search begins instead of the prior (a
// second hypothesis of where the robot is); the cost is still that of
// leaving the prior.
template <typename Cell>
MatchResult monte_carlo_match(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& prior,
                              const MonteCarloConfig& config, common::Random* random,
                              const geometry::Pose2* start = nullptr) {
  MatchResult result;
  const geometry::Pose2& origin = start ? *start : prior;
  result.pose = origin;
  const auto objective = [&](const geometry::Pose2& pose, double* raw) {
    *raw = score(map, points, pose, config.bilinear);
    const double dx = pose.x() - prior.x(), dy = pose.y() - prior.y();
    const double dtheta = geometry::normalize_angle(pose.theta() - prior.theta());
    return *raw - config.prior_translation_weight * (dx * dx + dy * dy) -
           config.prior_rotation_weight * dtheta * dtheta;
  };
  result.objective = objective(origin, &result.score);
  result.prior_score = start ? score(map, points, prior, config.bilinear) : result.score;
  result.evaluations = 1;
  double sigma_t = config.sigma_translation_m;
  double sigma_r = config.sigma_rotation_rad;
  int level = 0;
  int failures = 0;
  while (result.evaluations < config.budget_evaluations) {
    const double dx = random->gaussian(sigma_t);
    const double dy = random->gaussian(sigma_t);
    const double dtheta = random->gaussian(sigma_r);
    // The widest level explores around the start, so that an early lucky
    // sample cannot drag the search into a local maximum; finer levels
    // refine around the best pose.
    const geometry::Pose2& centre = level == 0 ? origin : result.pose;
    const geometry::Pose2 candidate(centre.x() + dx, centre.y() + dy, centre.theta() + dtheta);
    double raw = 0.0;
    const double value = objective(candidate, &raw);
    ++result.evaluations;
    if (value > result.objective) {
      result.objective = value;
      result.pose = candidate;
      result.score = raw;
      ++result.improvements;
      failures = 0;
    } else if (++failures >= config.failures_per_level && level < config.levels) {
      sigma_t *= 0.5;
      sigma_r *= 0.5;
      ++level;
      failures = 0;
    }
  }
  return result;
}

}  // namespace flock_slam::matching
