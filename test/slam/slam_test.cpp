#include <gtest/gtest.h>

#include <cmath>

#include "../sim_scan.h"
#include "../test_util.h"
#include "flock_slam/common/random.h"
#include "flock_slam/slam/agent.h"
#include "flock_slam/slam/config.h"
#include "flock_slam/sim/simulator.h"
#include "flock_slam/sim/world.h"

namespace flock_slam::slam {
namespace {

using geometry::Pose2;
using flock_slam::testing::temp_dir;
using flock_slam::testing::write_file;

class AgentInOffice : public ::testing::Test {
 protected:
  geometry::LaserScan scan_at(const Pose2& pose, geometry::StampNs stamp) {
    return flock_slam::testing::simulated_scan(world_, lidar_, pose, &random_, stamp);
  }
  sim::World world_ = sim::World::load(flock_slam::testing::source_dir() + "/bags/worlds/office.yaml");
  sim::LidarConfig lidar_;
  common::Random random_{7};
};

// In a room, where the scan pins the position in both directions. (Along a
// corridor the matcher's prior lets odometry decide the along-corridor
// position, and a 5 % scale error then partly leaks through.)
TEST_F(AgentInOffice, TracksADrivenStraightLineWithBiasedOdometry) {
  std::unique_ptr<Agent> agent = make_agent(SlamConfig());
  const Pose2 start(2.0, 2.0, 0.0);
  for (int i = 0; i <= 100; ++i) {
    const Pose2 truth(2.0 + 0.03 * i, 2.0, 0.0);
    const Pose2 odom(0.03 * i * 1.05, 0.0, 0.002 * i);  // 5 % scale error, heading drift
    const StepResult step = agent->process(scan_at(truth, 1000000000LL + i * 25000000LL), odom);
    ASSERT_NE(step.status, StepStatus::kSkipped) << step.reason;
  }
  const Pose2 expected = start.between(Pose2(5.0, 2.0, 0.0));
  const Pose2 error = expected.between(agent->pose());
  EXPECT_LT(error.translation_norm(), 0.05);
  EXPECT_LT(std::abs(error.theta()), 0.01);
  // map → odom absorbs what odometry got wrong.
  EXPECT_GT(agent->map_to_odom().translation_norm(), 0.05);
  const io::MapImage image = agent->occupancy_image();
  EXPECT_GT(image.width, 100);
  EXPECT_NE(std::count(image.pixels.begin(), image.pixels.end(), 0), 0);
}

// A stalled odometry driver (mit-csail has such gaps): the same odometry pose
// for several scans while the robot moves, then a jump to where it really is.
// The matcher tracks the motion meanwhile; the jump must not be added again.
TEST_F(AgentInOffice, FrozenOdometryIsNotCountedTwice) {
  std::unique_ptr<Agent> agent = make_agent(SlamConfig());
  const Pose2 start(8.0, 5.0, 0.0);
  Pose2 truth = start;
  const Pose2 step(0.06, 0.0, 0.03);
  Pose2 odom;
  for (int i = 0; i <= 60; ++i) {
    if (i > 0) truth = truth * step;
    const bool frozen = i >= 20 && i < 30;  // 10 scans, 0.6 m and 17° of motion
    if (!frozen) odom = start.between(truth);
    const StepResult result = agent->process(scan_at(truth, 1000000000LL + i * 25000000LL), odom);
    ASSERT_NE(result.status, StepStatus::kSkipped) << result.reason;
  }
  const Pose2 error = start.between(truth).between(agent->pose());
  EXPECT_LT(error.translation_norm(), 0.05);
  EXPECT_LT(std::abs(error.theta()), 0.02);
}

// A scan stamped out of order during a turn (intel has such scans): its
// points were taken 0.45 rad away from where odometry says the robot was at
// its stamp. The matcher fits it where it was taken; odometry disputes that,
// so the next scan is also matched from odometry's pose for it, which wins:
// that search starts at the truth. Without the check it starts 0.45 rad off
// (in this room it still finds its way back; on intel it does not always).
TEST_F(AgentInOffice, AScanStampedAtTheWrongTimeDoesNotTurnTheRobot) {
  for (const bool gate : {true, false}) {
    SlamConfig config;
    config.odometry_gate.enabled = gate;
    std::unique_ptr<Agent> agent = make_agent(config);
    const Pose2 start(8.0, 5.0, 0.0);
    Pose2 truth = start;
    const Pose2 step(0.03, 0.0, 0.15);
    StepResult after;
    for (int i = 0; i <= 50; ++i) {
      if (i > 0) truth = truth * step;
      const Pose2 scanned = i == 30 ? truth * Pose2(0.0, 0.0, -0.45) : truth;
      const StepResult result = agent->process(scan_at(scanned, 1000000000LL + i * 25000000LL), start.between(truth));
      ASSERT_NE(result.status, StepStatus::kSkipped) << result.reason;
      if (i == 30) {  // the scenario: the scan is matched where it was taken
        EXPECT_LT(std::abs(start.between(scanned).between(result.pose).theta()), 0.02);
      }
      if (i == 31) after = result;
    }
    const Pose2 error = start.between(truth).between(agent->pose());
    EXPECT_LT(error.translation_norm(), 0.05);
    EXPECT_LT(std::abs(error.theta()), 0.02);
    if (gate) {
      EXPECT_GT(after.prior_score, 0.7) << after.note;
      EXPECT_NE(after.note.find("disputed"), std::string::npos) << after.note;
      // Taken: the disputed scan's successor from odometry's pose; with the
      // default's Newton steps the next scan's search from the motion kept
      // (30 -> 31, which holds the 0.45 rad) may climb to the same optimum
      // and win by a hair: the pose is checked above, not the count.
      EXPECT_GE(agent->global_stats().alternatives_taken, 1);
      EXPECT_LE(agent->global_stats().alternatives_taken, 2);
      EXPECT_LE(agent->global_stats().alternative_searches, 3);  // only after a dispute
    } else {
      EXPECT_LT(after.prior_score, 0.5);
      EXPECT_EQ(agent->global_stats().alternative_searches, 0);
    }
  }
}

// Odometry that counts backing up as driving forward (fr079's does, in
// places): from scan 20 the robot reverses at 10 cm a scan while odometry
// reports 10 cm forward. Its step disputes the motion the robot kept, so
// each scan is also matched from that motion, which wins.
TEST_F(AgentInOffice, OdometryCountingReverseAsForwardIsOverruledByTheKeptMotion) {
  // The default search (Newton steps, merged points, a cell freed once a
  // scan) and the thesis's (config/thesis_step.yaml): the first reversing
  // scan has no dispute yet, so the search from odometry's prior must reach
  // 20 cm by itself.
  for (const std::string& preset : {std::string(), flock_slam::testing::source_dir() + "/config/thesis_step.yaml"}) {
  SCOPED_TRACE(preset.empty() ? "defaults" : preset);
  std::unique_ptr<Agent> agent = make_agent(preset.empty() ? SlamConfig() : load_slam_config(preset));
  const Pose2 start(2.0, 2.0, 0.0);
  Pose2 truth = start, odom;
  int kept = 0;
  for (int i = 0; i <= 40; ++i) {
    const Pose2 step(i <= 20 ? 0.1 : -0.1, 0.0, 0.0);
    if (i > 0) {
      truth = truth * step;
      odom = odom * Pose2(0.1, 0.0, 0.0);
    }
    const StepResult result = agent->process(scan_at(truth, 1000000000LL + i * 100000000LL), odom);
    ASSERT_NE(result.status, StepStatus::kSkipped) << "scan " << i << ": " << result.reason;
    if (result.note.find("continued that motion") != std::string::npos) ++kept;
  }
  const Pose2 error = start.between(truth).between(agent->pose());
  EXPECT_LT(error.translation_norm(), 0.05);
  EXPECT_LT(std::abs(error.theta()), 0.02);
  EXPECT_GE(kept, 10) << "of 20 reversing scans";
  EXPECT_GE(agent->global_stats().alternatives_taken, kept);
  }
}

TEST_F(AgentInOffice, BadInputGivesAReasonAndNoCrash) {
  std::unique_ptr<Agent> agent = make_agent(SlamConfig());
  const Pose2 truth(8.0, 5.0, 0.0);
  ASSERT_EQ(agent->process(scan_at(truth, 1000), Pose2()).status, StepStatus::kInitialized);

  // Zero beams, and beams that are all NaN or infinite.
  const geometry::LaserScan empty = geometry::make_scan(2000, "laser", 0, 0, 0.1, 30, {}, Pose2());
  StepResult step = agent->process(empty, Pose2());
  EXPECT_EQ(step.status, StepStatus::kSkipped);
  EXPECT_NE(step.reason.find("valid returns"), std::string::npos);
  const geometry::LaserScan nan = geometry::make_scan(3000, "laser", -1, 0.01, 0.1, 30,
                                                      std::vector<float>(200, NAN), Pose2());
  EXPECT_EQ(agent->process(nan, Pose2()).status, StepStatus::kSkipped);
  const geometry::LaserScan inf = geometry::make_scan(4000, "laser", -1, 0.01, 0.1, 30,
                                                      std::vector<float>(200, INFINITY), Pose2());
  EXPECT_EQ(agent->process(inf, Pose2()).status, StepStatus::kSkipped);

  // Time going backwards.
  step = agent->process(scan_at(truth, 500), Pose2());
  EXPECT_EQ(step.status, StepStatus::kSkipped);
  EXPECT_NE(step.reason.find("backwards"), std::string::npos);

  // A huge jump in odometry is ignored: the scan is matched from the last pose.
  step = agent->process(scan_at(truth, 5000), Pose2(40.0, -30.0, 2.0));
  EXPECT_EQ(step.status, StepStatus::kMatched);
  EXPECT_NE(step.reason.find("jumped"), std::string::npos);
  EXPECT_LT(step.pose.translation_norm(), 0.05);
  EXPECT_FALSE(std::isnan(step.pose.x()));
}

TEST_F(AgentInOffice, SameSeedSameTrajectory) {
  std::vector<geometry::LaserScan> scans;
  for (int i = 0; i < 30; ++i) scans.push_back(scan_at(Pose2(8.0 + 0.05 * i, 5.0, 0.01 * i), 1000 + i));
  auto run = [&](std::uint64_t seed) {
    SlamConfig config;
    config.seed = seed;
    std::unique_ptr<Agent> agent = make_agent(config);
    std::vector<double> xs;
    for (const auto& scan : scans) xs.push_back(agent->process(scan, std::nullopt).pose.x());
    return xs;
  };
  EXPECT_EQ(run(3), run(3));
  EXPECT_NE(run(3), run(4));
}

TEST_F(AgentInOffice, TheFilterDropsScansWhileStandingStillAndExplainsWhy) {
  SlamConfig config;
  config.filter = "correlation";
  config.correlation_filter.window = 3;
  std::unique_ptr<Agent> agent = make_agent(config);
  const Pose2 room(8.0, 2.8, 2.0);
  int filtered = 0;
  for (int i = 0; i < 20; ++i) {
    const StepResult step = agent->process(scan_at(room, 1000 + i), Pose2());
    if (step.status == StepStatus::kFiltered) {
      ++filtered;
      EXPECT_NE(step.reason.find("correlated"), std::string::npos) << step.reason;
      EXPECT_NEAR(step.pose.x(), 0.0, 0.05);  // the pose follows odometry
    }
  }
  EXPECT_GE(filtered, 10);
  SlamConfig bad;
  bad.filter = "median";
  EXPECT_THROW(make_agent(bad), std::invalid_argument);
}

// Loading `yaml` fails with a message that contains `fragment`.
void expect_config_error(const std::string& yaml, const std::string& fragment) {
  const std::string path = temp_dir() + "/config.yaml";
  write_file(path, yaml);
  try {
    load_slam_config(path);
    ADD_FAILURE() << "accepted: " << yaml;
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find(fragment), std::string::npos) << error.what();
  }
}

TEST(SlamConfig, UnknownKeysAndModelsAreErrors) {
  const std::string dir = temp_dir();
  expect_config_error("cell_sise_m: 0.1\n", "cell_size_m");  // the typo's error names the right key
  expect_config_error("cell_model: dempster\n", "bayes, tbm");
  expect_config_error("matcher: {budget_evaluations: 0}\n", "budget_evaluations");
  expect_config_error("matcher: {prior_min_share: 1.5}\n", "prior_min_share");
  expect_config_error("odometry_gate: {sigmas: 0}\n", "odometry_gate.sigmas");
  expect_config_error("odometry_gate: {rotation_per_rad: -0.1}\n", "rotation_per_rad");
  expect_config_error("odometry_gate: {sigma: 3}\n", "sigmas");
  expect_config_error("young_map: {travel_m: -1}\n", "young_map.travel_m");
  expect_config_error("young_map: {scans: 20}\n", "travel_m");
  expect_config_error("young_map: {prior_translation_weight: -1}\n", "prior_translation_weight");
  expect_config_error("correlation_filter: {max_travel_m: -1}\n", "max_travel_m");
  expect_config_error("correlation_filter: {max_turn_rad: -0.5}\n", "max_turn_rad");
  expect_config_error("correlation_filter: {max_beams: -1}\n", "max_beams");
  SlamConfig bad;
  bad.cell_model = "nope";
  EXPECT_THROW(make_agent(bad), std::invalid_argument);
  write_file(dir + "/ok.yaml", "cell_model: bayes\nmatcher: {budget_evaluations: 50}\n");
  const SlamConfig ok = load_slam_config(dir + "/ok.yaml");
  EXPECT_EQ(ok.cell_model, "bayes");
  EXPECT_EQ(ok.matcher.budget_evaluations, 50);
  EXPECT_NO_THROW(make_agent(ok));
}

TEST(SlamConfig, InputBlockNamesTheDatasetsTopicsAndFrames) {
  expect_config_error("input: {scan_topc: /base_scan}\n", "scan_topic");
  expect_config_error("input: {odom_source: gps}\n", "odom_source");
  const SlamConfig stata = load_slam_config(flock_slam::testing::source_dir() + "/config/mit_stata.yaml");
  EXPECT_EQ(stata.input.scan_topic, "/base_scan");
  EXPECT_EQ(stata.input.odom_source, "tf");
  EXPECT_EQ(stata.input.odom_frame, "odom_combined");
  EXPECT_EQ(stata.input.base_frame, "base_footprint");
  // Apart from where its data is, the preset is the shipped defaults.
  const SlamConfig defaults;
  EXPECT_EQ(stata.cell_size_m, defaults.cell_size_m);
  EXPECT_EQ(stata.matcher.budget_evaluations, defaults.matcher.budget_evaluations);
  EXPECT_TRUE(load_slam_config(flock_slam::testing::source_dir() + "/config/slam.yaml").input.scan_topic.empty());
}

}  // namespace
}  // namespace flock_slam::slam

namespace flock_slam::slam {
namespace {

// config/slam.yaml documents the defaults: loading it must change nothing.
TEST(SlamConfig, ShippedFileEqualsTheDefaults) {
  const SlamConfig file = load_slam_config(flock_slam::testing::source_dir() + "/config/slam.yaml");
  const SlamConfig code;
  EXPECT_EQ(file.cell_model, code.cell_model);
  EXPECT_EQ(file.cell_size_m, code.cell_size_m);
  EXPECT_EQ(file.use_odometry, code.use_odometry);
  EXPECT_EQ(file.seed, code.seed);
  EXPECT_EQ(file.filter, code.filter);
  const auto& ff = file.correlation_filter;
  const auto& cf = code.correlation_filter;
  EXPECT_EQ(ff.kind, cf.kind);
  EXPECT_EQ(ff.bins, cf.bins);
  EXPECT_EQ(ff.window, cf.window);
  EXPECT_EQ(ff.max_window, cf.max_window);
  EXPECT_EQ(ff.p_pair, cf.p_pair);
  EXPECT_EQ(ff.p_common, cf.p_common);
  EXPECT_EQ(ff.max_consecutive_drops, cf.max_consecutive_drops);
  EXPECT_EQ(ff.max_travel_m, cf.max_travel_m);
  EXPECT_EQ(ff.max_turn_rad, cf.max_turn_rad);
  EXPECT_EQ(ff.max_range_m, cf.max_range_m);
  EXPECT_EQ(ff.max_beams, cf.max_beams);
  EXPECT_EQ(ff.travel_smoothing, cf.travel_smoothing);
  EXPECT_EQ(ff.corridor.enabled, cf.corridor.enabled);
  EXPECT_EQ(ff.corridor.range_accuracy_m, cf.corridor.range_accuracy_m);
  EXPECT_EQ(ff.corridor.threshold, cf.corridor.threshold);
  EXPECT_EQ(ff.corridor.max_width_m, cf.corridor.max_width_m);
  EXPECT_EQ(ff.corridor.min_length_m, cf.corridor.min_length_m);
  EXPECT_EQ(file.map_update.hit_probability, code.map_update.hit_probability);
  EXPECT_EQ(file.map_update.hit_quality, code.map_update.hit_quality);
  EXPECT_EQ(file.map_update.free_probability, code.map_update.free_probability);
  EXPECT_EQ(file.map_update.free_quality, code.map_update.free_quality);
  EXPECT_EQ(file.map_update.beam_split, code.map_update.beam_split);
  EXPECT_EQ(file.map_update.min_hit_fraction, code.map_update.min_hit_fraction);
  EXPECT_EQ(file.map_update.blur_m, code.map_update.blur_m);
  EXPECT_EQ(file.map_update.blur_strength, code.map_update.blur_strength);
  EXPECT_EQ(file.map_update.no_return_free_m, code.map_update.no_return_free_m);
  EXPECT_EQ(file.map_update.max_range_m, code.map_update.max_range_m);
  EXPECT_EQ(file.map_update.free_once_per_scan, code.map_update.free_once_per_scan);
  EXPECT_EQ(file.scan_points.weighted, code.scan_points.weighted);
  EXPECT_EQ(file.scan_points.min_spacing_m, code.scan_points.min_spacing_m);
  EXPECT_EQ(file.scan_points.max_range_m, code.scan_points.max_range_m);
  EXPECT_EQ(file.scan_points.merge_within_m, code.scan_points.merge_within_m);
  EXPECT_EQ(file.scan_points.ahead_cos, code.scan_points.ahead_cos);
  EXPECT_EQ(file.scan_points.ahead_weight, code.scan_points.ahead_weight);
  EXPECT_EQ(file.scan_points.near_ahead_cos, code.scan_points.near_ahead_cos);
  EXPECT_EQ(file.scan_points.near_ahead_weight, code.scan_points.near_ahead_weight);
  EXPECT_EQ(file.odometry_gate.enabled, code.odometry_gate.enabled);
  EXPECT_EQ(file.odometry_gate.translation_per_m, code.odometry_gate.translation_per_m);
  EXPECT_EQ(file.odometry_gate.translation_per_rad, code.odometry_gate.translation_per_rad);
  EXPECT_EQ(file.odometry_gate.rotation_per_rad, code.odometry_gate.rotation_per_rad);
  EXPECT_EQ(file.odometry_gate.rotation_per_m, code.odometry_gate.rotation_per_m);
  EXPECT_EQ(file.odometry_gate.scan_sigma_m, code.odometry_gate.scan_sigma_m);
  EXPECT_EQ(file.odometry_gate.scan_sigma_rad, code.odometry_gate.scan_sigma_rad);
  EXPECT_EQ(file.odometry_gate.sigmas, code.odometry_gate.sigmas);
  EXPECT_EQ(file.odometry_gate.constant_velocity, code.odometry_gate.constant_velocity);
  EXPECT_EQ(file.young_map.travel_m, code.young_map.travel_m);
  EXPECT_EQ(file.young_map.prior_translation_weight, code.young_map.prior_translation_weight);
  EXPECT_EQ(file.matcher.budget_evaluations, code.matcher.budget_evaluations);
  EXPECT_EQ(file.matcher.sigma_translation_m, code.matcher.sigma_translation_m);
  EXPECT_EQ(file.matcher.sigma_rotation_rad, code.matcher.sigma_rotation_rad);
  EXPECT_EQ(file.matcher.failures_per_level, code.matcher.failures_per_level);
  EXPECT_EQ(file.matcher.levels, code.matcher.levels);
  EXPECT_EQ(file.matcher.bilinear, code.matcher.bilinear);
  EXPECT_EQ(file.matcher.prior_translation_weight, code.matcher.prior_translation_weight);
  EXPECT_EQ(file.matcher.prior_rotation_weight, code.matcher.prior_rotation_weight);
  EXPECT_EQ(file.matcher.prior_translation_scale_m, code.matcher.prior_translation_scale_m);
  EXPECT_EQ(file.matcher.prior_rotation_scale_rad, code.matcher.prior_rotation_scale_rad);
  EXPECT_EQ(file.matcher.prior_min_share, code.matcher.prior_min_share);
  EXPECT_EQ(file.matcher.far_restarts, code.matcher.far_restarts);
  EXPECT_EQ(file.matcher.far_translation_m, code.matcher.far_translation_m);
  EXPECT_EQ(file.matcher.far_rotation_rad, code.matcher.far_rotation_rad);
  EXPECT_EQ(file.matcher.refine_iterations, code.matcher.refine_iterations);
  EXPECT_EQ(file.min_valid_points, code.min_valid_points);
  EXPECT_EQ(file.max_odom_jump_m, code.max_odom_jump_m);
  EXPECT_EQ(file.max_odom_jump_rad, code.max_odom_jump_rad);
  EXPECT_EQ(file.min_update_travel_m, code.min_update_travel_m);
  EXPECT_EQ(file.min_update_rotation_rad, code.min_update_rotation_rad);
  EXPECT_EQ(file.occupied_threshold, code.occupied_threshold);
  EXPECT_EQ(file.free_threshold, code.free_threshold);
}

// config/thesis_step.yaml is the thesis's step: the components' own
// defaults where the agent's default leaves them, and no young-map prior.
TEST(SlamConfig, ThesisStepPresetIsTheComponentsDefaults) {
  const SlamConfig thesis = load_slam_config(flock_slam::testing::source_dir() + "/config/thesis_step.yaml");
  EXPECT_EQ(thesis.matcher.refine_iterations, matching::MonteCarloConfig().refine_iterations);
  EXPECT_EQ(thesis.scan_points.merge_within_m, matching::ScanPointsConfig().merge_within_m);
  EXPECT_EQ(thesis.map_update.free_once_per_scan, map::ScanUpdateConfig().free_once_per_scan);
  EXPECT_EQ(thesis.young_map.travel_m, 0.0);
  // ... and the default differs from it in each (else the preset says nothing).
  const SlamConfig code;
  EXPECT_NE(code.matcher.refine_iterations, thesis.matcher.refine_iterations);
  EXPECT_NE(code.scan_points.merge_within_m, thesis.scan_points.merge_within_m);
  EXPECT_NE(code.map_update.free_once_per_scan, thesis.map_update.free_once_per_scan);
  EXPECT_GT(code.young_map.travel_m, 0.0);
}

}  // namespace
}  // namespace flock_slam::slam
