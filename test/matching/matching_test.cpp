#include <gtest/gtest.h>

#include <cmath>

#include "../sim_scan.h"
#include "../test_util.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/matching/branch_and_bound_matcher.h"
#include "flock_slam/matching/monte_carlo_matcher.h"
#include "flock_slam/sim/simulator.h"
#include "flock_slam/sim/world.h"

namespace flock_slam::matching {
namespace {

using geometry::Pose2;

// A map of the shipped office world built from simulated scans, and a scan
// simulated at a known pose in it.
class OfficeMatch : public ::testing::Test {
 protected:
  void SetUp() override {
    lidar_.beams = 1040;
    lidar_.mount = Pose2(0.15, 0.0, 0.0);
    common::Random random(1);
    for (const Pose2& p : {Pose2(9, 5, 0), Pose2(10, 5, 0.5), Pose2(11, 5, -0.5), Pose2(12, 5, 3.0)}) {
      add(p, &random);
    }
    truth_ = Pose2(10.5, 5.1, 0.2);
    scan_ = scan_at(truth_, &random);
    points_ = make_scan_points(scan_, ScanPointsConfig());
  }
  geometry::LaserScan scan_at(const Pose2& pose, common::Random* random) {
    return flock_slam::testing::simulated_scan(world_, lidar_, pose, random);
  }
  void add(const Pose2& pose, common::Random* random) {
    map::add_scan(&map_, scan_at(pose, random), pose, map::ScanUpdateConfig());
  }
  sim::World world_ = sim::World::load(flock_slam::testing::source_dir() + "/bags/worlds/office.yaml");
  sim::LidarConfig lidar_;
  map::GridMap<map::TbmCell> map_{0.05};
  Pose2 truth_;
  geometry::LaserScan scan_;
  ScanPoints points_;
};

TEST_F(OfficeMatch, ScoreIsHighestAtTheTruePose) {
  const double at_truth = score(map_, points_, truth_, true);
  EXPECT_GT(at_truth, 0.6);
  for (const Pose2& offset : {Pose2(0.1, 0, 0), Pose2(-0.1, 0, 0), Pose2(0, 0.1, 0), Pose2(0, -0.1, 0),
                              Pose2(0, 0, 0.05), Pose2(0, 0, -0.05), Pose2(0.3, 0.3, 0.2)}) {
    EXPECT_GT(at_truth, score(map_, points_, truth_ * offset, true)) << offset;
    EXPECT_GT(at_truth, score(map_, points_, truth_ * offset, false)) << offset;
  }
}

// The search's reach: the prior at the weight the agent gives it when the
// motion is unknown (no odometry, or a sharp turn), so that the map decides.
TEST_F(OfficeMatch, MonteCarloRecoversThePoseFromAFarPrior) {
  MonteCarloConfig config;
  config.prior_translation_weight *= config.prior_min_share;
  config.prior_rotation_weight *= config.prior_min_share;
  int recovered = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const double angle = trial * M_PI / 4;
    const Pose2 prior(truth_.x() + 0.3 * std::cos(angle), truth_.y() + 0.3 * std::sin(angle),
                      truth_.theta() + (trial % 2 ? 1 : -1) * 10 * M_PI / 180);
    common::Random random(trial + 1);
    const MatchResult result = monte_carlo_match(map_, points_, prior, config, &random);
    EXPECT_GT(result.score, result.prior_score);
    EXPECT_LE(result.evaluations, config.budget_evaluations);
    const Pose2 error = truth_.between(result.pose);
    if (error.translation_norm() < map_.cell_size_m() && std::abs(error.theta()) < 0.02) ++recovered;
  }
  EXPECT_GE(recovered, 7) << "of 8 priors 0.3 m / 10 deg off";
}

TEST_F(OfficeMatch, LargerBudgetNeverScoresLower) {
  const Pose2 prior = truth_ * Pose2(0.2, -0.1, 0.1);
  double previous = 0.0;
  for (int budget : {10, 50, 100, 200, 400, 800}) {
    MonteCarloConfig config;
    config.budget_evaluations = budget;
    common::Random random(42);
    const MatchResult result = monte_carlo_match(map_, points_, prior, config, &random);
    EXPECT_GE(result.objective, previous) << budget;
    previous = result.objective;
  }
}

// The slope the Newton steps follow is the score's: finite differences of
// score() agree with score_gradient() (away from cell edges, where the
// bilinear score has kinks).
TEST_F(OfficeMatch, ScoreGradientIsTheScoresSlope) {
  // Off the maximum (at it the score is a ridge of kinks).
  for (const Pose2& offset : {Pose2(0.013, -0.021, 0.004), Pose2(-0.031, 0.017, -0.011), Pose2(0.04, 0.03, 0.02)}) {
    const Pose2 at = truth_ * offset;
    const ScoreGradient g = score_gradient(map_, points_, at);
    // score() interpolates in 1/256 of a cell: compare over steps well above that.
    EXPECT_NEAR(g.score, score(map_, points_, at, true), 5e-4);
    const double h = 2e-3, h_rad = 2e-4;  // a far point moves ~2 mm in h_rad
    const double dx = (score(map_, points_, Pose2(at.x() + h, at.y(), at.theta()), true) -
                       score(map_, points_, Pose2(at.x() - h, at.y(), at.theta()), true)) / (2 * h);
    const double dy = (score(map_, points_, Pose2(at.x(), at.y() + h, at.theta()), true) -
                       score(map_, points_, Pose2(at.x(), at.y() - h, at.theta()), true)) / (2 * h);
    const double dt = (score(map_, points_, Pose2(at.x(), at.y(), at.theta() + h_rad), true) -
                       score(map_, points_, Pose2(at.x(), at.y(), at.theta() - h_rad), true)) / (2 * h_rad);
    EXPECT_NEAR(g.gradient[0], dx, 0.1 * std::abs(dx) + 0.02) << offset;
    EXPECT_NEAR(g.gradient[1], dy, 0.1 * std::abs(dy) + 0.02) << offset;
    EXPECT_NEAR(g.gradient[2], dt, 0.1 * std::abs(dt) + 0.02) << offset;
    EXPECT_GE(g.gauss_newton[0], 0.0);
    EXPECT_GE(g.gauss_newton[3], 0.0);
    EXPECT_GE(g.gauss_newton[5], 0.0);
  }
}

// A sampled candidate's score is cut short only when it cannot exceed the
// floor; otherwise it is the score, to the last bit.
TEST_F(OfficeMatch, ScoreIfAboveIsTheScoreOrCertainlyNotAbove) {
  // The scan's own points, and the same points weighing 1/3 each: stored as
  // floats (0.33333334) their sum exceeds weight_sum, the double sum of the
  // unrounded weights, by 3e-8 of it — the rounding the bound must allow for.
  ScanPoints thirds = points_;
  thirds.weight_sum = 0.0;
  for (float& w : thirds.weights) {
    w = static_cast<float>(1.0 / 3.0);
    thirds.weight_sum += 1.0 / 3.0;
  }
  common::Random random(3);
  int cut = 0, whole = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Pose2 pose(truth_.x() + random.gaussian(0.2), truth_.y() + random.gaussian(0.2),
                     truth_.theta() + random.gaussian(0.2));
    for (const ScanPoints* points : {&points_, &thirds}) {
      const double full = score(map_, *points, pose, true);
      // Floors around the best score of a search and around this pose's own;
      // those just below it must never cut.
      for (const double floor : {score(map_, *points, truth_, true), std::nextafter(full, -HUGE_VAL), full - 1e-12,
                                 full - 1e-7, full + 1e-7, full - 0.05, full + 0.05, 0.0, -HUGE_VAL}) {
        const double v = score_if_above(map_, *points, pose, true, floor);
        if (v == -HUGE_VAL) {
          ++cut;
          EXPECT_LE(full, floor) << pose << " floor " << floor;
        } else {
          ++whole;
          EXPECT_EQ(v, full) << pose << " floor " << floor;  // the same bits
        }
      }
      EXPECT_EQ(score_if_above(map_, *points, pose, false, 1.0), score(map_, *points, pose, false));
    }
  }
  EXPECT_GT(cut, 800) << "the bound never cut a candidate short";
  EXPECT_GT(whole, 800);
}

// The search with candidates cut short is the thesis's sampled search: the
// same samples, the same steps, the same pose to the last bit as scoring
// every candidate whole -- and samples are cut short in it.
TEST_F(OfficeMatch, CuttingCandidatesShortLeavesTheSearchUnchanged) {
  for (int trial = 0; trial < 6; ++trial) {
    const Pose2 prior = truth_ * Pose2(0.06 * (trial - 3), 0.04 * (trial % 3 - 1), 0.02 * (trial % 2 ? 1 : -1));
    MonteCarloConfig config;
    common::Random a(trial + 11), b(trial + 11);
    int cut = 0;
    const MatchResult fast = detail::sampled_match(map_, points_, prior, config, &a, nullptr, [&](const Pose2& pose, double floor) {
      const double v = score_if_above(map_, points_, pose, true, floor);
      cut += v == -HUGE_VAL;
      return v;
    });
    const MatchResult whole = detail::sampled_match(map_, points_, prior, config, &b, nullptr,
                                                    [&](const Pose2& pose, double) { return score(map_, points_, pose, true); });
    EXPECT_GT(cut, config.budget_evaluations / 4) << trial;
    EXPECT_EQ(fast.pose.x(), whole.pose.x()) << trial;
    EXPECT_EQ(fast.pose.y(), whole.pose.y()) << trial;
    EXPECT_EQ(fast.pose.theta(), whole.pose.theta()) << trial;
    EXPECT_EQ(fast.objective, whole.objective) << trial;
    EXPECT_EQ(fast.score, whole.score) << trial;
    EXPECT_EQ(fast.improvements, whole.improvements) << trial;
    common::Random c(trial + 11);  // and monte_carlo_match is that search
    const MatchResult public_match = monte_carlo_match(map_, points_, prior, config, &c);
    EXPECT_EQ(public_match.pose.x(), fast.pose.x()) << trial;
    EXPECT_EQ(public_match.objective, fast.objective) << trial;
  }
}

// Handing over to Newton steps below a cell of spread ends at least as
// high as sampling to the whole budget, as close to the truth, for about
// half the evaluations; and the steps never lower the objective.
TEST_F(OfficeMatch, RefinementMatchesTheSampledSearchForFewerEvaluations) {
  MonteCarloConfig sampled, refined;
  sampled.refine_iterations = 0;
  refined.refine_iterations = 30;  // the agent's default (slam::default_matcher)
  int sampled_evaluations = 0, refined_evaluations = 0, refined_not_lower = 0;
  double sampled_error = 0.0, refined_error = 0.0;
  const int trials = 12;
  for (int trial = 0; trial < trials; ++trial) {
    const double angle = trial * 2 * M_PI / trials;
    const Pose2 prior(truth_.x() + 0.08 * std::cos(angle), truth_.y() + 0.08 * std::sin(angle),
                      truth_.theta() + (trial % 2 ? 0.03 : -0.03));
    common::Random a(trial + 7), b(trial + 7);
    const MatchResult s = monte_carlo_match(map_, points_, prior, sampled, &a);
    const MatchResult r = monte_carlo_match(map_, points_, prior, refined, &b);
    sampled_evaluations += s.evaluations;
    refined_evaluations += r.evaluations;
    sampled_error += truth_.between(s.pose).translation_norm();
    refined_error += truth_.between(r.pose).translation_norm();
    if (r.objective >= s.objective - 1e-3) ++refined_not_lower;
    EXPECT_LE(r.evaluations, refined.budget_evaluations);
    EXPECT_GE(r.objective, r.score - refined.prior_translation_weight - refined.prior_rotation_weight);  // sane
  }
  EXPECT_LT(refined_evaluations, 0.8 * sampled_evaluations);
  EXPECT_LT(refined_error / trials, map_.cell_size_m()) << "mean error of the refined matches; sampled "
                                                        << sampled_error / trials;
  EXPECT_LT(refined_error, 1.5 * sampled_error + 0.005 * trials);
  EXPECT_GE(refined_not_lower, trials - 2);
}

// The refinement takes only steps that raise the objective.
TEST_F(OfficeMatch, RefinementNeverLowersTheObjective) {
  for (int trial = 0; trial < 6; ++trial) {
    MatchResult start;
    start.pose = truth_ * Pose2(0.02 * (trial - 3), 0.015 * (trial % 3 - 1), 0.01 * (trial % 2 ? 1 : -1));
    MonteCarloConfig config;
    config.refine_iterations = 30;
    const Pose2 prior = truth_ * Pose2(0.03, -0.02, 0.01);
    start.score = score(map_, points_, start.pose, true);
    start.objective = start.score - config.prior_translation_weight * (std::pow(start.pose.x() - prior.x(), 2) +
                                                                      std::pow(start.pose.y() - prior.y(), 2)) -
                      config.prior_rotation_weight * std::pow(geometry::normalize_angle(start.pose.theta() - prior.theta()), 2);
    MatchResult refined = start;
    refine_match(map_, points_, prior, config, map_.cell_size_m(), 0.025, &refined);
    EXPECT_GE(refined.objective, start.objective);
    EXPECT_GT(refined.evaluations, start.evaluations);
    EXPECT_NEAR(refined.score, score(map_, points_, refined.pose, true), 1e-12);
  }
}

TEST(MonteCarloConfig, PriorLoosensWithTheOdometryStepDownToAFloor) {
  MonteCarloConfig config;
  config.prior_translation_weight = 2.0;
  config.prior_rotation_weight = 1.0;
  config.prior_translation_scale_m = 0.5;
  config.prior_rotation_scale_rad = 0.1;
  config.prior_min_share = 0.1;
  const MonteCarloConfig still = scaled_for_step(config, 0.0, 0.0);
  EXPECT_DOUBLE_EQ(still.prior_translation_weight, 2.0);
  EXPECT_DOUBLE_EQ(still.prior_rotation_weight, 1.0);
  const MonteCarloConfig turning = scaled_for_step(config, 0.5, -0.1);  // both at their scale: halved
  EXPECT_DOUBLE_EQ(turning.prior_translation_weight, 1.0);
  EXPECT_DOUBLE_EQ(turning.prior_rotation_weight, 0.5);
  const MonteCarloConfig sharp = scaled_for_step(config, 10.0, 1.5);  // never below the floor
  EXPECT_DOUBLE_EQ(sharp.prior_translation_weight, 0.2);
  EXPECT_DOUBLE_EQ(sharp.prior_rotation_weight, 0.1);
  config.prior_rotation_scale_rad = 0.0;  // 0: constant
  EXPECT_DOUBLE_EQ(scaled_for_step(config, 0.0, 1.5).prior_rotation_weight, 1.0);
}

TEST_F(OfficeMatch, BranchAndBoundFindsThePoseAnywhereInTheWindow) {
  const MatchGrid grid(map_, 6, 120);
  BranchAndBoundConfig config;
  // Priors up to 3 m off, with any heading error.
  for (const Pose2& offset : {Pose2(2.0, -1.5, 2.5), Pose2(-2.5, 1.0, -1.2), Pose2(0.5, 2.0, 3.1)}) {
    const Pose2 prior(truth_.x() + offset.x(), truth_.y() + offset.y(), truth_.theta() + offset.theta());
    const BranchAndBoundResult result = branch_and_bound_match(grid, points_, prior, config);
    const Pose2 error = truth_.between(result.pose);
    EXPECT_LT(error.translation_norm(), 0.1) << offset << " -> " << result.pose;
    EXPECT_LT(std::abs(error.theta()), 1.0 * M_PI / 180) << offset << " -> " << result.pose;
    EXPECT_GT(result.score, 0.5);
    EXPECT_LT(result.ambiguity, 1.0);
    EXPECT_GT(result.rotations, 1000);
  }
  // A scan from a room this map never saw fits clearly worse than the true
  // one (where to draw the line for accepting a match belongs to the merge).
  common::Random random(5);
  const ScanPoints stranger = make_scan_points(scan_at(Pose2(25.0, 17.5, 1.0), &random), ScanPointsConfig());
  const BranchAndBoundResult none = branch_and_bound_match(grid, stranger, truth_, config);
  EXPECT_LT(none.score, 0.8 * branch_and_bound_match(grid, points_, truth_, config).score);
}

// Bounds never cut the best: the pyramid search ends where the exhaustive
// one (no levels: every pose a leaf) does.
TEST_F(OfficeMatch, BranchAndBoundEqualsExhaustiveSearch) {
  BranchAndBoundConfig config;
  config.window_translation_m = 0.4;
  config.window_rotation_rad = 0.1;
  config.angular_step_rad = 0.01;
  const Pose2 prior = truth_ * Pose2(0.2, -0.15, 0.05);
  const MatchGrid grid(map_, 4, 20);
  const BranchAndBoundResult pruned = branch_and_bound_match(grid, points_, prior, config);
  config.levels = 0;
  const BranchAndBoundResult exhaustive = branch_and_bound_match(grid, points_, prior, config);
  EXPECT_DOUBLE_EQ(pruned.score, exhaustive.score);
  EXPECT_EQ(pruned.pose.x(), exhaustive.pose.x());
  EXPECT_EQ(pruned.pose.theta(), exhaustive.pose.theta());
  EXPECT_LT(pruned.nodes, exhaustive.nodes / 4) << "the bounds should cut most of the window";
}

// A ring of translations (a measured range from a point): the search finds
// the best pose whose translation lies in it, the same as the exhaustive
// search over the ring, and cuts the rest of the window unscored.
TEST_F(OfficeMatch, BranchAndBoundSearchesOnlyTheRing) {
  BranchAndBoundConfig config;
  config.window_translation_m = 1.0;
  config.window_rotation_rad = 0.1;
  config.angular_step_rad = 0.01;
  const Pose2 prior = truth_ * Pose2(0.2, -0.15, 0.05);
  const MatchGrid grid(map_, 4, 40);
  const BranchAndBoundResult free_search = branch_and_bound_match(grid, points_, prior, config);
  const double cx = truth_.x() + 2.0, cy = truth_.y() - 1.0;  // the truth is sqrt(5) m from (cx, cy)
  const double d = std::hypot(2.0, 1.0);
  const auto distance = [&](const Pose2& p) { return std::hypot(p.x() - cx, p.y() - cy); };
  config.ring_x = cx;
  config.ring_y = cy;
  // Around the truth: the same pose, fewer nodes.
  config.ring_min_m = d - 0.2;
  config.ring_max_m = d + 0.2;
  const BranchAndBoundResult around = branch_and_bound_match(grid, points_, prior, config);
  EXPECT_EQ(around.pose.x(), free_search.pose.x());
  EXPECT_EQ(around.pose.y(), free_search.pose.y());
  EXPECT_DOUBLE_EQ(around.score, free_search.score);
  EXPECT_LT(around.nodes, free_search.nodes);
  // Away from it: the best of the ring, in the ring, as the exhaustive search finds it.
  config.ring_min_m = d + 0.4;
  config.ring_max_m = d + 0.7;
  const BranchAndBoundResult away = branch_and_bound_match(grid, points_, prior, config);
  ASSERT_TRUE(away.found);
  EXPECT_GE(distance(away.pose), config.ring_min_m - 1e-9);
  EXPECT_LE(distance(away.pose), config.ring_max_m + 1e-9);
  EXPECT_GT(truth_.between(away.pose).translation_norm(), 0.3);
  EXPECT_LT(away.score, free_search.score);
  config.levels = 0;
  const BranchAndBoundResult exhaustive = branch_and_bound_match(grid, points_, prior, config);
  EXPECT_DOUBLE_EQ(away.score, exhaustive.score);
  // An empty ring finds nothing.
  config.ring_min_m = 2.0;
  config.ring_max_m = 1.0;
  EXPECT_FALSE(branch_and_bound_match(grid, points_, prior, config).found);
}

TEST(ScanPoints, WeightsAndSpacing) {
  std::vector<float> ranges = {1.0f, NAN, 4.0f, INFINITY, 4.0f};
  const geometry::LaserScan scan =
      geometry::make_scan(0, "laser", -M_PI / 2, M_PI / 4, 0.1, 30.0, ranges, Pose2(0.2, 0, 0));
  const ScanPoints points = make_scan_points(scan, ScanPointsConfig());
  ASSERT_EQ(points.size(), 3u);  // NaN and no-return dropped
  EXPECT_NEAR(points.points[0].x, 0.2, 1e-9);  // mount applied
  EXPECT_NEAR(points.points[0].y, -1.0, 1e-9);
  // Straight ahead (cos = 1) weighs 3·sqrt(r); sideways (sin + cos = 1) sqrt(r).
  EXPECT_NEAR(points.weights[1], 3.0 * 2.0, 1e-6);
  EXPECT_NEAR(points.weights[0], 1.0, 1e-6);
  ScanPointsConfig sparse;
  sparse.min_spacing_m = 10.0;
  EXPECT_EQ(make_scan_points(scan, sparse).size(), 1u);
}

// Merging consecutive close points keeps the total weight and the weighted
// centroid of each run; far points stay as they are.
TEST(ScanPoints, CloseRunsBecomeOneWeightedPoint) {
  std::vector<float> ranges(181, 1.0f);
  ranges[90] = 8.0f;  // alone: 8 m away, far from its neighbours
  const geometry::LaserScan scan = geometry::make_scan(0, "laser", -M_PI / 2, M_PI / 180, 0.1, 30.0, ranges, Pose2());
  ScanPointsConfig every, merged;
  every.merge_within_m = 0.0;
  merged.merge_within_m = 0.05;  // ~3 neighbours 1.7 cm apart at 1 m
  const ScanPoints all = make_scan_points(scan, every), few = make_scan_points(scan, merged);
  EXPECT_EQ(all.size(), 181u);
  EXPECT_LT(few.size(), all.size() / 2);
  EXPECT_NEAR(few.weight_sum, all.weight_sum, 1e-9 * all.weight_sum);
  double wsum = 0.0, wx = 0.0, wy = 0.0, asum = 0.0, ax = 0.0, ay = 0.0;
  for (std::size_t i = 0; i < few.size(); ++i) wsum += few.weights[i], wx += few.weights[i] * few.points[i].x, wy += few.weights[i] * few.points[i].y;
  for (std::size_t i = 0; i < all.size(); ++i) asum += all.weights[i], ax += all.weights[i] * all.points[i].x, ay += all.weights[i] * all.points[i].y;
  EXPECT_NEAR(wx / wsum, ax / asum, 1e-6);
  EXPECT_NEAR(wy / wsum, ay / asum, 1e-6);
  bool far_kept = false;
  for (const geometry::Point2& p : few.points) far_kept |= std::abs(p.x - 8.0) < 1e-9 && std::abs(p.y) < 1e-9;
  EXPECT_TRUE(far_kept);
}

}  // namespace
}  // namespace flock_slam::matching
