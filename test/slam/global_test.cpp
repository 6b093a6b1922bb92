// The global layer: the pose graph's optimiser on graphs with a known
// answer, the compact scan store, and the agent closing a loop that its
// local SLAM alone leaves open.
#include <gtest/gtest.h>

#include <cmath>

#include "../sim_scan.h"
#include "../test_util.h"
#include "flock_slam/common/random.h"
#include "flock_slam/flock/offline_flock.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/matching/scan_points.h"
#include "flock_slam/slam/agent.h"
#include "flock_slam/slam/loop_closure.h"
#include "flock_slam/slam/pose_graph.h"
#include "flock_slam/sim/world.h"

namespace flock_slam::slam {
namespace {

using geometry::Pose2;

// A ring of poses on a circle, each the last one stepped forward and turned.
std::vector<Pose2> ring(int n, double radius_m) {
  std::vector<Pose2> poses;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * k / n;
    poses.emplace_back(radius_m * std::sin(a), radius_m * (1.0 - std::cos(a)), a);
  }
  return poses;
}

double max_error_m(const PoseGraph& graph, const std::vector<Pose2>& truth) {
  double worst = 0.0;
  for (int k = 0; k < graph.nodes(); ++k) {
    worst = std::max(worst, truth[static_cast<std::size_t>(k)].between(graph.pose(k)).translation_norm());
  }
  return worst;
}

// The odometry-like chain of a ring with a heading bias on every step, and
// the true loop edge from the last node back to the first.
PoseGraph drifted_ring(const std::vector<Pose2>& truth, double bias_rad) {
  PoseGraph graph;
  Pose2 chained = truth[0];
  graph.add_node(chained);
  for (std::size_t k = 1; k < truth.size(); ++k) {
    const Pose2 step = truth[k - 1].between(truth[k]);
    const Pose2 measured(step.x(), step.y(), step.theta() + bias_rad);
    chained = chained * measured;
    graph.add_node(chained);
    graph.add_edge({static_cast<int>(k) - 1, static_cast<int>(k), measured, 0.05, 0.01, EdgeKind::kSequential});
  }
  const int last = static_cast<int>(truth.size()) - 1;
  graph.add_edge({last, 0, truth[static_cast<std::size_t>(last)].between(truth[0]), 0.02, 0.005, EdgeKind::kLoop});
  return graph;
}

TEST(PoseGraph, ConsistentEdgesLeaveThePosesWhereTheyAre) {
  const std::vector<Pose2> truth = ring(12, 5.0);
  PoseGraph graph = drifted_ring(truth, 0.0);
  const OptimizeReport report = graph.optimize(PoseGraphOptions());
  EXPECT_LT(report.initial_cost, 1e-9);
  EXPECT_LT(max_error_m(graph, truth), 1e-6);
}

TEST(PoseGraph, ALoopEdgeTakesOutTheDrift) {
  const std::vector<Pose2> truth = ring(30, 8.0);
  PoseGraph graph = drifted_ring(truth, 0.01);  // 0.3 rad of heading drift round the ring
  const double before = max_error_m(graph, truth);
  const OptimizeReport report = graph.optimize(PoseGraphOptions());
  EXPECT_GT(before, 1.0);
  // What stays is the bias spread over every edge: about one sigma each.
  EXPECT_LT(report.final_cost, 0.6 * report.initial_cost);
  EXPECT_LT(report.final_cost, 0.5 * 1.2 * static_cast<double>(graph.edges().size()));
  // The bias is spread over the ring: what is left is a share of one step's error.
  EXPECT_LT(max_error_m(graph, truth), 0.1 * before);
  EXPECT_LT(graph.chi2(static_cast<int>(graph.edges().size()) - 1), 1.0);
}

TEST(PoseGraph, TheRobustLossKeepsAWrongLoopEdgeFromBendingTheGraph) {
  const std::vector<Pose2> truth = ring(30, 8.0);
  const auto with_outlier = [&](double robust_scale) {
    PoseGraph graph = drifted_ring(truth, 0.0);
    // A match 2 m and 0.3 rad off between two nodes a quarter of the ring apart.
    const Pose2 right = truth[5].between(truth[12]);
    graph.add_edge({5, 12, right * Pose2(2.0, 0.0, 0.3), 0.02, 0.005, EdgeKind::kLoop});
    PoseGraphOptions options;
    options.robust_scale = robust_scale;
    graph.optimize(options);
    return std::make_pair(max_error_m(graph, truth), graph.chi2(static_cast<int>(graph.edges().size()) - 1));
  };
  const auto [robust_error, robust_chi2] = with_outlier(3.0);
  const auto [squares_error, squares_chi2] = with_outlier(0.0);
  EXPECT_LT(robust_error, 0.1);
  EXPECT_GT(squares_error, 3.0 * robust_error);
  // The wrong edge stays far off: what the loop closer's chi² check drops.
  EXPECT_GT(robust_chi2, 25.0);
  (void)squares_chi2;
}

TEST(PoseGraph, RefusesEdgesToUnknownNodesAndZeroSigmas) {
  PoseGraph graph;
  graph.add_node(Pose2());
  graph.add_node(Pose2(1, 0, 0));
  EXPECT_THROW(graph.add_edge({0, 2, Pose2(), 0.1, 0.1, EdgeKind::kLoop}), std::invalid_argument);
  EXPECT_THROW(graph.add_edge({0, 0, Pose2(), 0.1, 0.1, EdgeKind::kLoop}), std::invalid_argument);
  EXPECT_THROW(graph.add_edge({0, 1, Pose2(), 0.0, 0.1, EdgeKind::kLoop}), std::invalid_argument);
}

TEST(CompactScan, KeepsRangesToTwoMillimetresAndEveryBeamsKind) {
  const std::vector<float> ranges = {1.0f, 2.3456f, INFINITY, NAN, 0.01f, 79.9f, 30.0f};
  const geometry::LaserScan scan = geometry::make_scan(42, "laser", -1.0, 0.25, 0.05, 80.0, ranges, Pose2(0.1, 0, 0));
  const geometry::LaserScan back = CompactScan::from(scan).expand();
  ASSERT_EQ(back.beams.size(), scan.beams.size());
  EXPECT_EQ(back.stamp_ns, 42);
  EXPECT_NEAR(back.mount.x(), 0.1, 1e-12);
  for (std::size_t i = 0; i < scan.beams.size(); ++i) {
    const geometry::Beam& a = scan.beams[i];
    const geometry::Beam& b = back.beams[i];
    EXPECT_NEAR(a.angle_rad, b.angle_rad, 1e-6) << i;
    const bool usable = a.status == geometry::BeamStatus::kValid || a.status == geometry::BeamStatus::kNoReturn;
    EXPECT_EQ(b.status, usable ? a.status : geometry::BeamStatus::kInvalid) << i;
    if (a.status == geometry::BeamStatus::kValid) {
      EXPECT_NEAR(a.range_m, b.range_m, 0.001) << i;
    }
  }
}

// Twice round the office's ring corridor (60 m a lap) with odometry whose
// heading drifts: corridors hold the local SLAM's heading but not its
// position along them, so it comes back to the start off by decimetres and
// paints the start area a second time. The global layer finds the start
// area again and pulls the trajectory onto it.
class LoopInOffice : public ::testing::Test {
 protected:
  struct Run {
    double worst_m = 0.0;  // over the second lap, optimised trajectory against the truth
    GlobalStats stats;
    std::vector<TimedPose> optimized;
  };

  // Twice round the ring, 0.1 m a scan, turning on the spot at the corners.
  static std::vector<Pose2> route() {
    const std::vector<Pose2> corners = {{5, 5, 0}, {25, 5, 0}, {25, 15, 0}, {5, 15, 0}};
    std::vector<Pose2> truth;
    for (int lap = 0; lap < 2; ++lap) {
      for (int c = 0; c < 4; ++c) {
        const Pose2& a = corners[static_cast<std::size_t>(c)];
        const Pose2& b = corners[static_cast<std::size_t>((c + 1) % 4)];
        const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
        const double length = std::hypot(b.x() - a.x(), b.y() - a.y());
        if (!truth.empty()) {
          for (int k = 1; k <= 10; ++k) truth.emplace_back(a.x(), a.y(), heading - M_PI / 2 + k * M_PI / 20);
        }
        for (double s = 0.0; s < length; s += 0.1) {
          truth.emplace_back(a.x() + s * std::cos(heading), a.y() + s * std::sin(heading), heading);
        }
      }
    }
    return truth;
  }

  // The shipped preset of the thesis's step, over the defaults.
  static SlamConfig thesis_step_config() {
    return load_slam_config(flock_slam::testing::source_dir() + "/config/thesis_step.yaml");
  }

  // thesis_step: the thesis's local step (config/thesis_step.yaml: every
  // return a point, sampled to the budget, a free observation per beam, no
  // young-map prior), whatever the default: the laps below are pinned to it.
  // records: the scans and odometry fed to the agent, for a second consumer.
  Run drive(bool loop_closure, double range_m, double odometry_scale, bool background = false,
            bool thesis_step = false, std::vector<ScanRecord>* records = nullptr) {
    lidar_.range_max_m = range_m;
    SlamConfig config = thesis_step ? thesis_step_config() : SlamConfig();
    config.loop_closure.enabled = loop_closure;
    config.loop_closure.background = background;
    std::unique_ptr<Agent> agent = make_agent(config);
    common::Random noise(3);
    random_ = common::Random(11);  // the same scans with and without the global layer
    const std::vector<Pose2> truth = route();
    const Pose2 start = truth.front();
    Pose2 odom;
    std::vector<geometry::StampNs> stamps;
    std::vector<Pose2> step_poses;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      if (i > 0) {
        const Pose2 step = truth[i - 1].between(truth[i]);
        // Long by the scale and turning 0.02 rad per metre: 70° of heading error a lap.
        odom = odom * Pose2(step.x() * odometry_scale, step.y(), step.theta() + 0.02 * step.translation_norm() +
                                                           noise.gaussian(0.002));
      }
      const geometry::StampNs stamp = 1000000000LL + static_cast<geometry::StampNs>(i) * 100000000LL;
      const geometry::LaserScan scan = flock_slam::testing::simulated_scan(world_, lidar_, truth[i], &random_, stamp);
      if (records) records->push_back({scan, true, odom});
      const StepResult r = agent->process(scan, odom);
      EXPECT_NE(r.status, StepStatus::kSkipped) << r.reason;
      stamps.push_back(stamp);
      step_poses.push_back(r.pose);
    }
    Run run;
    run.stats = agent->global_stats();
    const std::vector<TimedPose> optimized = agent->optimized_trajectory();
    run.optimized = optimized;
    EXPECT_EQ(optimized.size(), loop_closure ? truth.size() : 0u);
    for (std::size_t i = truth.size() / 2; i < truth.size(); ++i) {
      if (!optimized.empty()) {
        EXPECT_EQ(optimized[i].stamp_ns, stamps[i]);
      }
      const Pose2 estimate = optimized.empty() ? step_poses[i] : optimized[i].pose;
      run.worst_m = std::max(run.worst_m, start.between(truth[i]).between(estimate).translation_norm());
    }
    return run;
  }

  // Where the drive's truth is at a stamp of it (second lap: the worst error).
  static double worst_second_lap(const io::Trajectory& estimate) {
    const std::vector<Pose2> truth = route();
    double worst = 0.0;
    for (std::size_t i = truth.size() / 2; i < truth.size(); ++i) {
      worst = std::max(worst, truth.front().between(truth[i]).between(estimate[i].pose).translation_norm());
    }
    return worst;
  }

  sim::World world_ = sim::World::load(flock_slam::testing::source_dir() + "/bags/worlds/office.yaml");
  sim::LidarConfig lidar_ = [] {
    sim::LidarConfig l;
    l.beams = 270;
    return l;
  }();
  common::Random random_{11};
};

// The loop edges alone: fed the true poses, the global layer must find its
// loops and leave every submap where it is.
TEST_F(LoopInOffice, LoopEdgesAgreeWithTheTruth) {
  LoopClosureConfig config;
  const SlamConfig slam;
  LoopClosure loop(config, slam.cell_size_m, slam.map_update, slam.scan_points);
  const std::vector<Pose2> truth = route();
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const geometry::StampNs stamp = 1000000000LL + static_cast<geometry::StampNs>(i) * 100000000LL;
    const geometry::LaserScan scan = flock_slam::testing::simulated_scan(world_, lidar_, truth[i], &random_, stamp);
    const Pose2 pose = truth[0].between(truth[i]);
    loop.add_pose(stamp, pose);
    loop.add_map_scan(scan, pose);
    loop.maybe_close(pose);
  }
  EXPECT_GE(loop.loop_closures(), 10);
  double worst = 0.0;
  for (int k = 0; k < loop.graph().nodes(); ++k) {
    const Pose2 expected = truth[0].between(truth[static_cast<std::size_t>(k * config.submap_scans)]);
    worst = std::max(worst, expected.between(loop.graph().pose(k)).translation_norm());
  }
  // Every loop edge is honest about its error: at the true poses, its
  // chi² (3 degrees of freedom) stays below the 99.9 % quantile.
  PoseGraph at_truth = loop.graph();
  for (int k = 0; k < at_truth.nodes(); ++k) {
    at_truth.set_pose(k, truth[0].between(truth[static_cast<std::size_t>(k * config.submap_scans)]));
  }
  int loop_edges = 0;
  for (int e = 0; e < static_cast<int>(at_truth.edges().size()); ++e) {
    if (at_truth.edges()[static_cast<std::size_t>(e)].kind != EdgeKind::kLoop) continue;
    ++loop_edges;
    EXPECT_LT(at_truth.chi2(e), 16.3) << "loop edge " << e;
  }
  EXPECT_GE(loop_edges, 10);
  EXPECT_LT(worst, 0.03);
}

// The loop search sees a scan's points as they are: the local matcher's
// merge of close points (scan_points.merge_within_m) gives a merged point
// the summed weight of its run, and the query, which keeps one point a
// square of its own, would then weigh the walls next to the robot by how
// densely the lidar sampled them (on intel that made a wrong match look
// unambiguous). Fed the same scans at the true poses, a global layer built
// with merging and one without find the same loops at the same poses.
TEST_F(LoopInOffice, TheLoopSearchIgnoresTheMatchersMergeOfClosePoints) {
  LoopClosureConfig config;
  config.background = false;
  const SlamConfig slam;
  matching::ScanPointsConfig merged = slam.scan_points;
  merged.merge_within_m = 0.05;
  matching::ScanPointsConfig every = slam.scan_points;
  every.merge_within_m = 0.0;
  LoopClosure plain(config, slam.cell_size_m, slam.map_update, every);
  LoopClosure with_merge(config, slam.cell_size_m, slam.map_update, merged);
  const std::vector<Pose2> truth = route();
  int merged_away = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const geometry::StampNs stamp = 1000000000LL + static_cast<geometry::StampNs>(i) * 100000000LL;
    const geometry::LaserScan scan = flock_slam::testing::simulated_scan(world_, lidar_, truth[i], &random_, stamp);
    merged_away += static_cast<int>(matching::make_scan_points(scan, every).size() -
                                    matching::make_scan_points(scan, merged).size());
    const Pose2 pose = truth[0].between(truth[i]);
    for (LoopClosure* loop : {&plain, &with_merge}) {
      loop->add_pose(stamp, pose);
      loop->add_map_scan(scan, pose);
      loop->maybe_close(pose);
    }
  }
  EXPECT_GT(merged_away, 1000);  // the matcher's points do differ
  EXPECT_GE(plain.loop_closures(), 10);
  EXPECT_EQ(with_merge.loop_closures(), plain.loop_closures());
  ASSERT_EQ(with_merge.graph().nodes(), plain.graph().nodes());
  ASSERT_EQ(with_merge.graph().edges().size(), plain.graph().edges().size());
  for (std::size_t e = 0; e < plain.graph().edges().size(); ++e) {
    const Pose2 a = plain.graph().edges()[e].relative, b = with_merge.graph().edges()[e].relative;
    EXPECT_EQ(a.x(), b.x()) << "edge " << e;
    EXPECT_EQ(a.y(), b.y()) << "edge " << e;
    EXPECT_EQ(a.theta(), b.theta()) << "edge " << e;
  }
}

// Poses that drift metres off by the end of the first lap (a heading bias
// on every step, 0.3 rad a lap): the first match back at the start asks for
// a correction of metres and 0.2-0.3 rad, which a second match must confirm
// before the graph moves; then the second lap sits on the first. (In this
// small office the submaps nearest the drifted estimate still hold the
// place, so the search around the first match's place is not what this
// test needs: aces seed 2 is where that matters, docs/loop_closure.md.)
TEST_F(LoopInOffice, ClosesALoopLeftMetresOpen) {
  constexpr double kBiasRadPerM = 0.005;
  LoopClosureConfig config;
  config.background = false;
  config.window_per_m = 0.06;  // the drift below: metres in a lap
  config.window_max_m = 5.0;
  config.window_rad_per_m = 0.006;
  config.window_max_rad = 0.45;
  const SlamConfig slam;
  LoopClosure loop(config, slam.cell_size_m, slam.map_update, slam.scan_points);
  const std::vector<Pose2> truth = route();
  Pose2 pose, drifted;  // the local SLAM's estimate, and the same never corrected
  std::vector<Pose2> open;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (i > 0) {
      const Pose2 t = truth[i - 1].between(truth[i]);
      const Pose2 step(t.x(), t.y(), t.theta() + kBiasRadPerM * t.translation_norm());
      pose = pose * step;
      drifted = drifted * step;
    }
    const geometry::StampNs stamp = 1000000000LL + static_cast<geometry::StampNs>(i) * 100000000LL;
    loop.add_pose(stamp, pose);
    loop.add_map_scan(flock_slam::testing::simulated_scan(world_, lidar_, truth[i], &random_, stamp), pose);
    open.push_back(drifted);
    // As the agent does: after a correction the robot goes on from where the graph put it.
    if (loop.maybe_close(pose).optimised) pose = loop.corrected(pose);
  }
  // Across the loop: second-lap poses relative to first-lap poses half the
  // route earlier (near the same place).
  const std::vector<TimedPose> optimized = loop.trajectory();
  const std::size_t lap = truth.size() / 2;
  double worst_open = 0.0, worst = 0.0;
  for (std::size_t i = lap + 100; i + 1 < truth.size(); i += 10) {
    const Pose2 expected = truth[i - lap].between(truth[i]);
    worst_open = std::max(worst_open, expected.between(open[i - lap].between(open[i])).translation_norm());
    worst = std::max(worst, expected.between(optimized[i - lap].pose.between(optimized[i].pose)).translation_norm());
  }
  std::printf("across the loop: left open %.2f m, optimised %.3f m (%d corrections)\n", worst_open, worst,
              loop.corrections());
  EXPECT_GT(worst_open, 1.5);
  EXPECT_GE(loop.corrections(), 1);
  EXPECT_LT(worst, 0.15);
}

// With a 12 m lidar the local SLAM finds the start area again by itself:
// every loop match agrees with it, is kept as an anchor, and nothing moves.
TEST_F(LoopInOffice, ChangesNothingWhereTheLocalSlamClosesItsLoops) {
  const Run open = drive(false, 12.0, 1.03);
  const Run closed = drive(true, 12.0, 1.03);
  EXPECT_FALSE(open.stats.enabled);
  EXPECT_GE(closed.stats.loop_anchors, 10);
  EXPECT_EQ(closed.stats.loop_closures, 0);
  EXPECT_EQ(closed.stats.rerenders, 0);
  EXPECT_NEAR(closed.worst_m, open.worst_m, 1e-9);
  EXPECT_LT(closed.worst_m, 0.1);
  std::printf("second lap worst %.3f m, %d anchors\n", closed.worst_m, closed.stats.loop_anchors);
}

// With a 5 m lidar the corridors hold the heading but not the position
// along them: the local SLAM comes back to the start off by decimetres.
// This is the lap where that holds for the thesis's step (pinned here);
// with close points merged (the agent's default merge_within_m) the local
// SLAM brings the same lap back within 0.15 m, and there the one correction
// makes the second lap worse (0.21 m); with the Newton steps and one free
// per scan too (issue 18's seventh step) the second lap was 0.22 m worst
// without loop closure and 0.24 with it.
// A single correction spread along the graph is no better than the local
// SLAM at this scale in most of the drifted laps tried (docs/loop_closure.md,
// "Decimetre loops"): an open problem, not what this test is about.
TEST_F(LoopInOffice, ClosesTheLoopThatTheLocalSlamLeavesOpen) {
  const Run open = drive(false, 5.0, 1.03, false, true);
  const Run closed = drive(true, 5.0, 1.03, false, true);
  EXPECT_GT(open.worst_m, 0.2);
  EXPECT_GE(closed.stats.loop_closures, 1);
  EXPECT_GE(closed.stats.rerenders, 1);
  EXPECT_GE(closed.stats.submaps, 20);
  EXPECT_LT(closed.worst_m, 0.85 * open.worst_m);
  std::printf("second lap worst without loop closure %.3f m, with it %.3f m (%d loops, %d re-renders)\n",
              open.worst_m, closed.worst_m, closed.stats.loop_closures, closed.stats.rerenders);
}

// The searches on the worker thread close the same loop as on the scan
// path, a map scan later, and the run does not depend on the thread's
// timing: twice the same run, the same trajectory bit for bit.
TEST_F(LoopInOffice, ABackgroundSearchClosesTheLoopAndIsReproducible) {
  // The thesis's step, where the lap has a loop to close (with the default
  // step the local SLAM ends this lap within 0.1 m and no loop is closed).
  const Run inline_run = drive(true, 5.0, 1.03, false, true);
  const Run first = drive(true, 5.0, 1.03, true, true);
  const Run second = drive(true, 5.0, 1.03, true, true);
  EXPECT_GE(first.stats.loop_closures, 1);
  EXPECT_LT(first.worst_m, inline_run.worst_m + 0.05);
  // On the worker: the scan path paid for planning and optimising only.
  EXPECT_GT(first.stats.loop_cpu_ms, 2.0 * first.stats.loop_scan_path_cpu_ms);
  EXPECT_DOUBLE_EQ(inline_run.stats.loop_cpu_ms, inline_run.stats.loop_scan_path_cpu_ms);
  ASSERT_EQ(first.optimized.size(), second.optimized.size());
  for (std::size_t i = 0; i < first.optimized.size(); ++i) {
    ASSERT_EQ(first.optimized[i].pose.x(), second.optimized[i].pose.x()) << i;
    ASSERT_EQ(first.optimized[i].pose.y(), second.optimized[i].pose.y()) << i;
    ASSERT_EQ(first.optimized[i].pose.theta(), second.optimized[i].pose.theta()) << i;
  }
  EXPECT_EQ(first.stats.loop_closures, second.stats.loop_closures);
  EXPECT_EQ(first.stats.loop_anchors, second.stats.loop_anchors);
  std::printf("second lap worst: searches on the scan path %.3f m, on the worker %.3f m\n", inline_run.worst_m,
              first.worst_m);
}

// The offline flock writes what `flock offline --bag` and the node write: with
// the global layer each pose as the last optimisation left it, not the pose
// its step returned before a later loop closure moved it (it did, and the
// thesis's experiments then scored a first half of intel whose loops had
// closed as if they had not).
TEST_F(LoopInOffice, TheFlockRunnerWritesTheOptimisedTrajectory) {
  std::vector<ScanRecord> records;
  const Run direct = drive(true, 5.0, 1.03, false, true, &records);
  ASSERT_GE(direct.stats.loop_closures, 1);
  class Records : public ScanSource {
   public:
    explicit Records(const std::vector<ScanRecord>& r) : records_(r) {}
    std::optional<ScanRecord> next() override {
      if (next_ == records_.size()) return std::nullopt;
      return records_[next_++];
    }
   private:
    const std::vector<ScanRecord>& records_;
    std::size_t next_ = 0;
  };
  flock::FlockScenario scenario;
  scenario.path = "office.yaml";
  scenario.slam = thesis_step_config();  // the drive's
  scenario.slam.loop_closure.background = false;
  scenario.agents.push_back(flock::AgentPart{});
  scenario.agents.back().name = "robot";
  scenario.agents.back().bag = "office";
  const std::string out = flock_slam::testing::temp_dir() + "/flock";
  flock::run_flock_scenario(
      scenario,
      [&records](const flock::AgentPart&, const SlamConfig&) { return std::make_unique<Records>(records); },
      out, -1);
  const io::Trajectory written = io::read_tum(out + "/robot/trajectory.tum");
  // The runner's agent saw the same scans at the same stamps (its flock
  // clock starts at 1 s, as the drive's stamps do): the same run.
  ASSERT_EQ(written.size(), direct.optimized.size());
  for (std::size_t i = 0; i < written.size(); ++i) {
    ASSERT_EQ(written[i].stamp_ns, direct.optimized[i].stamp_ns) << i;
    ASSERT_NEAR(written[i].pose.x(), direct.optimized[i].pose.x(), 1e-6) << i;
    ASSERT_NEAR(written[i].pose.y(), direct.optimized[i].pose.y(), 1e-6) << i;
  }
  EXPECT_NEAR(worst_second_lap(written), direct.worst_m, 1e-5);
  std::printf("second lap worst, the runner's trajectory.tum: %.3f m\n", worst_second_lap(written));
}

}  // namespace
}  // namespace flock_slam::slam
