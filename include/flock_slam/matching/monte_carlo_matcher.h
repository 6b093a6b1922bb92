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
#include "flock_slam/geometry/solve3.h"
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
  // > 0: once the sampled search's spread is below the map's cell (where
  // the bilinear score is smooth and its slope points to the maximum), it
  // hands over to at most this many Gauss-Newton steps on the objective,
  // each kept only when the objective rises (0: sample to the budget, as
  // the thesis; the agent's default, slam::default_matcher(): 30).
  int refine_iterations = 0;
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

// What leaving the prior costs at `pose`, its translation and rotation
// parts: the objective the searches maximise is score - translation -
// rotation, in that order.
struct PriorCost {
  double translation = 0.0;
  double rotation = 0.0;
};
inline PriorCost prior_cost(const MonteCarloConfig& config, const geometry::Pose2& prior, const geometry::Pose2& pose) {
  const double dx = pose.x() - prior.x(), dy = pose.y() - prior.y();
  const double dtheta = geometry::normalize_angle(pose.theta() - prior.theta());
  return {config.prior_translation_weight * (dx * dx + dy * dy), config.prior_rotation_weight * dtheta * dtheta};
}

// Newton-type steps on objective = score - prior cost from result->pose
// (MonteCarloConfig::refine_iterations). The direction solves (H + P) d = g,
// g the objective's gradient, H the points' Gauss-Newton matrix (the
// curvature the slopes imply) and P the prior's; the step along it comes
// from the parabola through the objective here, its slope g.d and its value
// at d, so the scale of H does not matter. A step is taken only when the
// objective rises: the refinement never ends below where it started, and it
// maximises the same objective as the sampled search.
// The slopes are those of one cell's interpolation, so steps stay within a
// trust region: it starts at a quarter of `cell_m` and of `spread_rad` (the
// sampled search's rotation spread at the handover), doubles (up to a cell)
// after a full step, and shrinks after a failed one; the refinement ends when
// it is below a millimetre and a milliradian, or after the iterations. Each
// gradient and each trial counts as an evaluation.
template <typename Cell>
void refine_match(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& prior,
                  const MonteCarloConfig& config, double cell_m, double spread_rad, MatchResult* result) {
  constexpr double kDamping = 1e-3;  // Levenberg's share of the diagonal: H may be singular along a corridor
  constexpr double kSmallest_m = 1e-3, kSmallest_rad = 1e-3;
  constexpr double kMinStep = 0.05;  // the parabola's shortest step, in units of d
  const double wt = config.prior_translation_weight, wr = config.prior_rotation_weight;
  double radius = 0.25;  // the trust region, in units of (cell_m, spread_rad)
  const auto objective_at = [&](const geometry::Pose2& pose, double* raw) {
    *raw = score(map, points, pose, true);
    ++result->evaluations;
    const PriorCost cost = prior_cost(config, prior, pose);
    return *raw - cost.translation - cost.rotation;
  };
  bool have_gradient = false;
  ScoreGradient g;
  for (int k = 0; k < config.refine_iterations && result->evaluations + 2 <= config.budget_evaluations; ++k) {
    if (radius * cell_m < kSmallest_m && radius * spread_rad < kSmallest_rad) return;
    const geometry::Pose2 at = result->pose;
    if (!have_gradient) {
      g = score_gradient(map, points, at);
      ++result->evaluations;
      have_gradient = true;
    }
    const double ox = at.x() - prior.x(), oy = at.y() - prior.y();
    const double ot = geometry::normalize_angle(at.theta() - prior.theta());
    const double b[3] = {g.gradient[0] - 2 * wt * ox, g.gradient[1] - 2 * wt * oy, g.gradient[2] - 2 * wr * ot};
    double a[6];
    for (int j = 0; j < 6; ++j) a[j] = g.gauss_newton[j];
    a[0] = (a[0] + 2 * wt) * (1 + kDamping);
    a[3] = (a[3] + 2 * wt) * (1 + kDamping);
    a[5] = (a[5] + 2 * wr) * (1 + kDamping);
    double d[3];
    if (!geometry::solve_symmetric3(a, b, d)) return;
    const double over = std::max(std::hypot(d[0], d[1]) / (radius * cell_m), std::abs(d[2]) / (radius * spread_rad));
    if (over > 1.0) {
      for (double& v : d) v /= over;
    }
    const auto along = [&](double alpha) {
      return geometry::Pose2(at.x() + alpha * d[0], at.y() + alpha * d[1], at.theta() + alpha * d[2]);
    };
    double best_alpha = 0.0;
    const auto keep = [&](double alpha, double value, double raw) {
      if (value <= result->objective) return;
      result->objective = value;
      result->score = raw;
      best_alpha = alpha;
    };
    const double f0 = result->objective;
    const double slope = b[0] * d[0] + b[1] * d[1] + b[2] * d[2];
    double raw = 0.0;
    const double f1 = objective_at(along(1.0), &raw);
    keep(1.0, f1, raw);
    const double curvature = f1 - f0 - slope;
    if (curvature < 0.0) {
      const double alpha = std::clamp(-slope / (2.0 * curvature), kMinStep, 1.0);
      if (alpha < 1.0 - kMinStep) {
        const double value = objective_at(along(alpha), &raw);
        keep(alpha, value, raw);
      }
    }
    if (best_alpha == 0.0) {
      radius *= 0.25;  // the model did not hold this far: look closer, from the same gradient
      continue;
    }
    result->pose = along(best_alpha);
    ++result->improvements;
    have_gradient = false;
    if (best_alpha == 1.0 && over > 1.0) radius = std::min(1.0, 2 * radius);  // the region held back a good step
    else if (best_alpha < 0.5) radius *= 0.5;
  }
}

namespace detail {

// The search of monte_carlo_match with its scorer given: score_at(pose,
// floor) is the raw score at `pose`, or any value not above `floor` when
// the pose cannot score above it (monte_carlo_match cuts such samples
// short; its unit test scores every one whole and expects the same search).
template <typename Cell, typename ScoreAt>
MatchResult sampled_match(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& prior,
                          const MonteCarloConfig& config, common::Random* random, const geometry::Pose2* start,
                          ScoreAt&& score_at) {
  MatchResult result;
  const geometry::Pose2& origin = start ? *start : prior;
  result.pose = origin;
  const PriorCost origin_cost = prior_cost(config, prior, origin);
  result.score = score_at(origin, -HUGE_VAL);
  result.objective = result.score - origin_cost.translation - origin_cost.rotation;
  result.prior_score = start ? score_at(prior, -HUGE_VAL) : result.score;
  result.evaluations = 1;
  double sigma_t = config.sigma_translation_m;
  double sigma_r = config.sigma_rotation_rad;
  const bool refine = config.refine_iterations > 0 && config.bilinear;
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
    // A sample improves only if its score beats the best objective plus its
    // own cost: that is the floor below which it need not be scored whole.
    const PriorCost cost = prior_cost(config, prior, candidate);
    const double raw = score_at(candidate, result.objective + cost.translation + cost.rotation);
    const double value = raw - cost.translation - cost.rotation;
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
      if (refine && sigma_t < map.cell_size_m()) break;
    }
  }
  if (refine) refine_match(map, points, prior, config, map.cell_size_m(), sigma_r, &result);
  return result;
}

}  // namespace detail

// `start`, when given, is where the search begins instead of the prior (a
// second hypothesis of where the robot is); the cost is still that of
// leaving the prior. Most samples fail: each is scored only until it cannot
// beat the best so far (score_if_above), which leaves the search unchanged.
template <typename Cell>
MatchResult monte_carlo_match(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& prior,
                              const MonteCarloConfig& config, common::Random* random,
                              const geometry::Pose2* start = nullptr) {
  return detail::sampled_match(map, points, prior, config, random, start,
                               [&](const geometry::Pose2& pose, double floor) {
                                 return score_if_above(map, points, pose, config.bilinear, floor);
                               });
}

}  // namespace flock_slam::matching
