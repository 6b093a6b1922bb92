// flock_offline --scenario's runner on the simulated three-robot bag (two of its robots): the
// merge at the rendezvous recovers the robots' relative frames, bad events
// are rejected in the report while the agents keep running, bad scenarios
// are errors naming the file.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "../test_util.h"
#include "flock_slam/flock/exchange.h"
#include "flock_slam/geometry/pose_timeline.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/ros/bag_reader.h"
#include "flock_slam/ros/flock_runner.h"
#include "flock_slam/slam/agent.h"

namespace flock_slam::ros_bridge {
namespace {

using flock_slam::testing::source_dir;
using flock_slam::testing::write_file;


TEST(FlockRunner, TwoRobotsMergeAtTheirRendezvous) {
  // (sim_two's office is 180-degree symmetric about its centre and its two
  // routes mirror each other: that meeting is ambiguous, and is rejected.)
  const std::string dir = flock_slam::testing::temp_dir();
  const std::string bags = source_dir() + "/bags";
  write_file(dir + "/scenario.yaml",
             "slam_config: " + source_dir() + "/config/slam.yaml\n"
             "flock_config: " + source_dir() + "/config/flock.yaml\n"
             "agents:\n"
             "  - {name: robot2, bag: " + bags + "/sim_three.bag, scan_topic: /robot2/scan, end_s: 25}\n"
             "  - {name: robot3, bag: " + bags + "/sim_three.bag, scan_topic: /robot3/scan, end_s: 25, delay_s: 0.05}\n"
             "rendezvous_file: " + bags + "/sim_three.rendezvous.yaml\n"
             "rendezvous:\n"
             "  - {time_s: 10, agents: [robot2, robot9]}\n"
             "  - {time_s: 0, agents: [robot2, robot3]}\n"
             "  - {time_s: 6, agents: [robot3, robot2], together_s: 1.5}\n");
  const FlockScenario scenario = load_flock_scenario(dir + "/scenario.yaml");
  ASSERT_EQ(scenario.agents.size(), 2u);
  const FlockRunSummary summary = run_flock_scenario(scenario, dir + "/out", 1);
  const YAML::Node reports = YAML::LoadFile(dir + "/out/merge_reports.json");
  ASSERT_GE(reports.size(), 4u);  // 2 explicit, the rest from the file, in time order
  // At 0 s robot3 has no map; robot9 does not exist; robot1 is in the file
  // but not in this scenario: all rejected with the reason, the run goes on.
  const auto find = [&](const std::string& text) {
    for (const YAML::Node& r : reports) {
      if (r["reason"].as<std::string>().find(text) != std::string::npos) return r;
    }
    return YAML::Node();
  };
  ASSERT_TRUE(find("no map yet")) << "no 'no map yet' report";
  EXPECT_FALSE(find("no map yet")["accepted"].as<bool>());
  ASSERT_TRUE(find("unknown agent 'robot9'"));
  EXPECT_FALSE(find("unknown agent 'robot9'")["accepted"].as<bool>());
  EXPECT_TRUE(find("unknown agent 'robot1'"));
  // At 6 s the two are far apart: a weak match, tried again every second
  // while they are together (1.5 s here), then given up. The greater name
  // computes, whatever the event's order: robot3, as the node would.
  int early = 0;
  for (const YAML::Node& r : reports) {
    const double t = r["time_s"].as<double>();
    if (t < 5.9 || t > 12.0 || !r["verdict"]) continue;  // (robot9 at 10 s: no match, no verdict)
    ++early;
    EXPECT_EQ(r["computed_by"].as<std::string>(), "robot3");
    EXPECT_EQ(r["agent_a"].as<std::string>(), "robot2");
    EXPECT_FALSE(r["accepted"].as<bool>());
    EXPECT_EQ(r["verdict"].as<std::string>(), "weak") << r["reason"].as<std::string>();
    EXPECT_EQ(r["source"].as<std::string>(), early == 1 ? "schedule" : "retry");
  }
  EXPECT_EQ(early, 2) << "attempts at 6 and 7 s";
  // The first meeting (18.3 s): robot3 computes; merged, with the robots'
  // true relative frames (each map's frame is its robot's first pose).
  YAML::Node meeting;
  for (const YAML::Node& r : reports) {
    if (std::abs(r["time_s"].as<double>() - 18.3) < 0.2) meeting = r;
  }
  ASSERT_TRUE(meeting) << "no report at 18.3 s";
  ASSERT_TRUE(meeting["accepted"].as<bool>()) << meeting["reason"].as<std::string>();
  EXPECT_EQ(meeting["computed_by"].as<std::string>(), "robot3");
  geometry::PoseTimeline gt2, gt3;
  for (const auto& p : io::read_tum(bags + "/sim_three.robot2.gt.tum")) gt2.add(p.stamp_ns, p.pose);
  for (const auto& p : io::read_tum(bags + "/sim_three.robot3.gt.tum")) gt3.add(p.stamp_ns, p.pose);
  const io::Trajectory t1 = io::read_tum(dir + "/out/robot2/trajectory.tum");
  const io::Trajectory t2 = io::read_tum(dir + "/out/robot3/trajectory.tum");
  const geometry::Pose2 truth = gt3.at(t2.front().stamp_ns, 0)->inverse() * *gt2.at(t1.front().stamp_ns, 0);
  const YAML::Node rel = meeting["relative_pose"];
  const geometry::Pose2 found(rel[0].as<double>(), rel[1].as<double>(), rel[2].as<double>());
  const geometry::Pose2 error = truth.between(found);
  EXPECT_LT(error.translation_norm(), 0.15) << "truth " << truth << " found " << found;
  EXPECT_LT(std::abs(error.theta()), 1.0 * M_PI / 180);
  EXPECT_GT(meeting["estimated_bytes_exchanged"].as<double>(), 10000);
  EXPECT_TRUE(meeting["merged_by_robot2"].as<bool>());  // the reply, merged by the other
  EXPECT_GE(summary.merges_accepted, 1);
  // Both agents ran to the end of their part, and the merged trajectory holds both.
  EXPECT_GT(t1.size(), 200u);
  EXPECT_GT(t2.size(), 200u);
  EXPECT_EQ(io::read_tum(dir + "/out/merged/robot3.tum").size(), t2.size());
  EXPECT_TRUE(flock_slam::testing::exists(dir + "/out/merged/map.pgm"));
  // The layers were refined from the agents' own scans after the merge
  // (merge.refine_every_scans), and the merged trajectory puts robot3 where
  // the truth does in robot2's map frame (robot2's first pose).
  const YAML::Node agents = YAML::LoadFile(dir + "/out/summary.json")["agents"];
  ASSERT_TRUE(agents[0]["layers"]["robot3"]) << "robot2 holds robot3's layer";
  EXPECT_GT(agents[0]["layers"]["robot3"]["samples"].as<int>(), 5);
  EXPECT_GT(agents[0]["layers"]["robot3"]["moves"].as<int>(), 0);
  const geometry::Pose2 frame2 = *gt2.at(t1.front().stamp_ns, 0);
  double sum = 0.0, worst = 0.0;
  int n = 0;
  for (const io::StampedPose& p : io::read_tum(dir + "/out/merged/robot3.tum")) {
    const auto truth3 = gt3.at(p.stamp_ns, 0);
    if (!truth3) continue;
    const double e = (frame2.inverse() * *truth3).between(p.pose).translation_norm();
    sum += e, worst = std::max(worst, e), ++n;
  }
  ASSERT_GT(n, 200);
  std::printf("robot3 in robot2's frame, merged trajectory: mean %.3f m, worst %.3f m\n", sum / n, worst);
  EXPECT_LT(sum / n, 0.15);
}

namespace {

// One attempt of a sim_two run, from its merge_reports.json.
struct Attempt {
  double time_s;
  bool accepted, settled_by_memory;
  std::string verdict, reason;
  geometry::Pose2 relation;  // robot1's map frame in robot2's
  double range_m;            // the proximity reading used (NaN: none)
  double flagged_share;      // of the maps' cells, inside regions conflict detection flagged
};

// sim_two offline, seed 1, with `flock_yaml` as its flock config; with
// `ranges`, the robots' ground truth gives proximity readings at 10 Hz.
std::vector<Attempt> sim_two_attempts(const std::string& flock_yaml, bool ranges) {
  const std::string bags = source_dir() + "/bags";
  const std::string dir = flock_slam::testing::temp_dir();
  write_file(dir + "/flock.yaml", flock_yaml);
  const std::string truth1 = ranges ? ", ground_truth: " + bags + "/sim_two.robot1.gt.tum" : "";
  const std::string truth2 = ranges ? ", ground_truth: " + bags + "/sim_two.robot2.gt.tum" : "";
  write_file(dir + "/scenario.yaml",
             "slam_config: " + source_dir() + "/config/slam.yaml\n"
             "flock_config: " + dir + "/flock.yaml\n"
             "agents:\n"
             "  - {name: robot1, bag: " + bags + "/sim_two.bag, scan_topic: /robot1/scan" + truth1 + "}\n"
             "  - {name: robot2, bag: " + bags + "/sim_two.bag, scan_topic: /robot2/scan" + truth2 + "}\n" +
             (ranges ? "proximity_rate_hz: 10\n" : "") +
             "rendezvous_file: " + bags + "/sim_two.rendezvous.yaml\n");
  run_flock_scenario(load_flock_scenario(dir + "/scenario.yaml"), dir + "/out", 1);
  std::vector<Attempt> out;
  for (const YAML::Node& r : YAML::LoadFile(dir + "/out/merge_reports.json")) {
    const YAML::Node p = r["relative_pose"];
    out.push_back({r["time_s"].as<double>(), r["accepted"].as<bool>(), r["settled_by_memory"].as<bool>(false),
                   r["verdict"].as<std::string>(""), r["reason"].as<std::string>(),
                   geometry::Pose2(p[0].as<double>(), p[1].as<double>(), p[2].as<double>()),
                   r["range_m"] ? r["range_m"].as<double>() : std::numeric_limits<double>::quiet_NaN(),
                   r["flagged_share"].as<double>(0.0)});
  }
  return out;
}

// The truth: robot1's map frame (its first pose) in robot2's.
geometry::Pose2 sim_two_truth() {
  const std::string bags = source_dir() + "/bags";
  geometry::PoseTimeline gt1, gt2;
  for (const auto& p : io::read_tum(bags + "/sim_two.robot1.gt.tum")) gt1.add(p.stamp_ns, p.pose);
  for (const auto& p : io::read_tum(bags + "/sim_two.robot2.gt.tum")) gt2.add(p.stamp_ns, p.pose);
  const std::int64_t first = io::read_tum(bags + "/sim_two.robot1.gt.tum").front().stamp_ns;
  return gt2.at(first, 0)->inverse() * *gt1.at(first, 0);
}

// The meetings' first attempts (on the runner's clock: s from the bag's first scan).
std::vector<const Attempt*> first_attempts(const std::vector<Attempt>& attempts) {
  const std::string bags = source_dir() + "/bags";
  const double start_s = io::read_tum(bags + "/sim_two.robot1.gt.tum").front().stamp_ns * 1e-9;
  std::vector<const Attempt*> out;
  for (const flock::Meeting& m : flock::read_rendezvous_file(bags + "/sim_two.rendezvous.yaml")) {
    const auto a = std::find_if(attempts.begin(), attempts.end(),
                                [&](const Attempt& x) { return std::abs(x.time_s - (m.at_s - start_s)) < 0.05; });
    out.push_back(a == attempts.end() ? nullptr : &*a);
  }
  return out;
}

// Every accepted meeting at the true relation; `merges` of them (at least
// `merges` with at_least).
void expect_true_relations(const std::vector<Attempt>& attempts, int merges, bool at_least = false) {
  const geometry::Pose2 truth = sim_two_truth();
  int merged = 0;
  for (const Attempt& a : attempts) {
    if (!a.accepted) continue;
    ++merged;
    const geometry::Pose2 error = truth.between(a.relation);
    EXPECT_LT(error.translation_norm(), 0.3) << "at " << a.time_s << " s: truth " << truth << ", found " << a.relation;
    EXPECT_LT(std::abs(error.theta()), 1.0 * M_PI / 180);
  }
  if (at_least) {
    EXPECT_GE(merged, merges);
  } else {
    EXPECT_EQ(merged, merges) << "every meeting merges";
  }
}

// A robot driving off from standstill (every simulated robot does): its
// first scans' map has an occupied blur in front of every wall, inside which
// a match can slide back towards where those scans were taken and stay
// there, shifting the whole map (issue 18's eighth step: 17 of 48 starts of
// the simulated robots with the default's step, 12 with the thesis's). Held
// to odometry until it has left that blur (young_map), no start drifts;
// without it some do, which is what this scenario is here to show.
TEST(YoungMap, ARobotDrivingOffFromStandstillKeepsItsStart) {
  const std::string bags = source_dir() + "/bags";
  struct Robot {
    std::string bag, name;
  };
  const std::vector<Robot> robots = {{"sim_two", "robot1"}, {"sim_two", "robot2"}, {"sim_three", "robot1"},
                                     {"sim_three", "robot2"}, {"sim_three", "robot3"}};
  int lagging_without = 0;
  for (const bool young : {true, false}) {
    for (const Robot& robot : robots) {
      geometry::PoseTimeline truth;
      for (const auto& p : io::read_tum(bags + "/" + robot.bag + "." + robot.name + ".gt.tum")) truth.add(p.stamp_ns, p.pose);
      for (const std::uint64_t seed : {1u, 2u, 3u, 4u}) {
        slam::SlamConfig config;
        config.seed = seed;
        if (!young) config.young_map.travel_m = 0.0;
        std::unique_ptr<slam::Agent> agent = slam::make_agent(config);
        BagReaderOptions options;
        options.scan_topic = "/" + robot.name + "/scan";
        BagReader reader(bags + "/" + robot.bag + ".bag", options);
        std::optional<geometry::Pose2> first;
        double error = 0.0;
        for (int i = 0; i < 60; ++i) {  // 6 s, 2.5-3 m driven
          const std::optional<slam::ScanRecord> r = reader.next();
          ASSERT_TRUE(r);
          ASSERT_TRUE(r->has_odom);  // the prior holds to odometry: it must be there
          const slam::StepResult step = agent->process(r->scan, r->odom_pose);
          const std::optional<geometry::Pose2> at = truth.at(r->scan.stamp_ns, 0);
          ASSERT_TRUE(at);
          if (!first) first = *at;
          error = first->between(*at).between(step.pose).translation_norm();
        }
        if (young) {
          EXPECT_LT(error, 0.06) << robot.bag << " " << robot.name << " seed " << seed;
        } else if (error > 0.07) {
          ++lagging_without;
        }
      }
    }
  }
  std::printf("without the young-map prior %d of %zu starts end more than 0.07 m off\n", lagging_without,
              4 * robots.size());
  EXPECT_GE(lagging_without, 2);
}

}  // namespace

// sim_two's office is its own mirror image about its centre, and the two
// robots start at mirrored poses: "each map's frame where the other's is"
// fits nearly as well as the truth, at every meeting. The first meeting
// takes retries; the later ones, with the memory of the first merge, merge
// at their first attempt, at the true relation.
// (Every meeting's relation is checked: none is the mirror's, 15.5 m off.)
// Nothing in the simulator moves, so no merge flags a conflict (the first
// one flagged 10.6 % of the maps when a wall counted as in place only within
// a cell of the peer's; its region left out changed every later meeting).
// Alone, a later meeting sits near the ambiguity bar (0.84-0.93 of the best
// for the mirror): which one comes out ambiguous depends on the maps, with
// the peers' maps kept as layers (merge.layers, the default) or fused for
// good, and on the matcher's points (with close points merged: the second
// meeting under layers, 0.903; every return a point: the third one fused,
// 0.905). So for both, every later meeting that is ambiguous alone must be
// settled by the memory at its first attempt, and at least one of them is.
TEST(FlockRunner, AMergedPairsLaterMeetingIsSettledByItsFirstMerge) {
  int settled = 0;
  for (const std::string& storage : {std::string(), std::string("merge: {layers: false}\n")}) {
    SCOPED_TRACE(storage.empty() ? "layers" : "fused");
    const std::vector<Attempt> with_memory =
        sim_two_attempts(storage + "relative_pose: {hypothesis_tolerance_m: 0.25}\n", false);
    expect_true_relations(with_memory, 3);
    for (const Attempt& a : with_memory) {
      if (a.accepted) {
        EXPECT_LT(a.flagged_share, 0.02) << a.time_s << " s";
      }
    }
    const std::vector<const Attempt*> firsts = first_attempts(with_memory);
    ASSERT_EQ(firsts.size(), 3u);
    for (std::size_t k = 1; k < firsts.size(); ++k) {
      ASSERT_NE(firsts[k], nullptr) << "no attempt at meeting " << k;
      EXPECT_TRUE(firsts[k]->accepted) << "meeting " << k << ": " << firsts[k]->reason;
    }
    // Without the memory a later meeting may stay ambiguous through all its
    // retries (under layers, with each agent tracking its own map, the third
    // one does: 0.907, 0.945 and 0.904 of the best for the mirror).
    const std::vector<Attempt> without = sim_two_attempts(storage + "relative_pose: {hypothesis_tolerance_m: 0}\n", false);
    expect_true_relations(without, 2, true);
    const std::vector<const Attempt*> alone = first_attempts(without);
    ASSERT_EQ(alone.size(), 3u);
    for (std::size_t k = 1; k < alone.size(); ++k) {
      ASSERT_NE(alone[k], nullptr);
      EXPECT_FALSE(alone[k]->settled_by_memory);
      if (alone[k]->accepted) continue;
      EXPECT_EQ(alone[k]->verdict, "ambiguous") << "meeting " << k << ": " << alone[k]->reason;
      EXPECT_TRUE(firsts[k]->settled_by_memory) << "meeting " << k << " is ambiguous alone: " << firsts[k]->reason;
      ++settled;
    }
  }
  EXPECT_GE(settled, 1) << "a later meeting ambiguous alone, for the memory to settle";
}

// The mirror puts robot2 where robot1 itself is (0 m away); the range
// beacon says 0.6 m. With the readings (and no memory), every meeting
// merges at its first attempt at the true relation, the reading in its
// report; with the range search off (tolerance 0), the first meeting's
// first attempt is the same ambiguous match as without readings.
TEST(FlockRunner, AMeasuredRangeTellsTheTruthFromTheMirror) {
  const std::vector<Attempt> ranged =
      sim_two_attempts("relative_pose: {hypothesis_tolerance_m: 0, range_tolerance_m: 0.3}\n", true);
  expect_true_relations(ranged, 3);
  EXPECT_EQ(ranged.size(), 3u) << "one attempt a meeting";
  for (const Attempt* a : first_attempts(ranged)) {
    ASSERT_NE(a, nullptr);
    EXPECT_TRUE(a->accepted && !a->settled_by_memory) << a->time_s << " s: " << a->reason;
    EXPECT_NEAR(a->range_m, 0.6, 0.1) << "the reading at the closest approach (0.59-0.60 m)";
    // Nothing in the simulator moves: a merge at the true relation is clean.
    // (The first one flagged 12.6 % of the maps when walls robot1 had
    // never looked at counted as displaced.)
    EXPECT_LT(a->flagged_share, 0.02) << a->time_s << " s";
  }
  const std::vector<Attempt> off =
      sim_two_attempts("relative_pose: {hypothesis_tolerance_m: 0, range_tolerance_m: 0}\n", true);
  const std::vector<const Attempt*> firsts = first_attempts(off);
  ASSERT_FALSE(firsts.empty());
  ASSERT_NE(firsts[0], nullptr);
  EXPECT_EQ(firsts[0]->verdict, "ambiguous") << firsts[0]->reason;
}

// Place recognition alone (no meeting, no schedule, no proximity): robot1
// of sim_two passes the same places twice (its first 120 s forwards, its
// last 117 s backwards, as two agents); they merge by places one described
// and the other verified and confirmed, at the true relation. A robot of
// the hall (sim_three, another building) merges with neither. (sim_two's
// two robots are not used: their office is its own mirror and they drive
// mirrored routes, so every place of one fits the other's mirrored place:
// no map evidence can tell that relation from the truth, only a meeting's
// range can; docs/benchmarks.md, issue 19, fourth step.)
TEST(FlockRunner, PlacesMergeAgentsThatNeverMeetAndNotAnotherBuilding) {
  const std::string bags = source_dir() + "/bags";
  const std::string dir = flock_slam::testing::temp_dir();
  write_file(dir + "/scenario.yaml",
             "slam_config: " + source_dir() + "/config/slam.yaml\n"
             "flock_config: " + source_dir() + "/config/flock.yaml\n"
             "place_recognition: true\n"
             "agents:\n"
             "  - {name: first, bag: " + bags + "/sim_two.bag, scan_topic: /robot1/scan, end_s: 120}\n"
             "  - {name: second, bag: " + bags + "/sim_two.bag, scan_topic: /robot1/scan, begin_s: 80, reverse: true}\n"
             "  - {name: stranger, bag: " + bags + "/sim_three.bag, scan_topic: /robot2/scan}\n");
  const FlockRunSummary summary = run_flock_scenario(load_flock_scenario(dir + "/scenario.yaml"), dir + "/out", 1);
  // Each agent's map frame is its base at its first scan (the second's: its last stamp).
  geometry::PoseTimeline truth;
  for (const auto& p : io::read_tum(bags + "/sim_two.robot1.gt.tum")) truth.add(p.stamp_ns, p.pose);
  const auto first_stamp = [&](const std::string& agent, bool reverse) {
    const auto t = io::read_tum(dir + "/out/" + agent + "/trajectory.tum");
    return reverse ? t.back().stamp_ns : t.front().stamp_ns;
  };
  const geometry::Pose2 first_frame = *truth.at(first_stamp("first", false), 0);
  const geometry::Pose2 second_frame = *truth.at(first_stamp("second", true), 0);
  int accepted = 0, to_confirm = 0;
  std::map<std::string, double> last_verification;  // by computing agent: the budget, one every 15 s
  for (const YAML::Node& r : YAML::LoadFile(dir + "/out/merge_reports.json")) {
    EXPECT_EQ(r["source"].as<std::string>(), "place");
    const std::string a = r["agent_a"].as<std::string>(), b = r["agent_b"].as<std::string>();
    const double t = r["time_s"].as<double>();
    if (last_verification.count(b)) {
      EXPECT_GE(t - last_verification[b], 15.0 - 1e-6) << b << " at " << t << " s";
    }
    last_verification[b] = t;
    to_confirm += r["verdict"].as<std::string>() == "to be confirmed";
    if (!r["accepted"].as<bool>()) continue;
    ++accepted;
    ASSERT_TRUE(a != "stranger" && b != "stranger") << r["reason"];
    const YAML::Node p = r["relative_pose"];
    const geometry::Pose2 found(p[0].as<double>(), p[1].as<double>(), p[2].as<double>());
    // The peer's map frame in the computing agent's, compared where the peer was at its place.
    const geometry::Pose2 relation =
        b == "second" ? second_frame.inverse() * first_frame : first_frame.inverse() * second_frame;
    const YAML::Node at = r["place"]["peer_place_pose"];
    const geometry::Pose2 place(at[0].as<double>(), at[1].as<double>(), at[2].as<double>());
    const geometry::Pose2 error = (relation * place).between(found * place);
    EXPECT_LT(error.translation_norm(), 0.2) << a << " in " << b << ": found " << found << ", truth " << relation;
    EXPECT_LT(std::abs(error.theta()), 1.0 * M_PI / 180);
    EXPECT_GE(r["place"]["inliers"].as<int>(), 12);
    EXPECT_NE(r["reason"].as<std::string>().find("confirmed by"), std::string::npos) << r["reason"];
  }
  EXPECT_EQ(accepted, 1) << "one merge: then the pair stops comparing";
  EXPECT_GE(to_confirm, 1) << "a first verification waits for its confirmation";
  EXPECT_EQ(summary.merges_accepted, accepted);
  const YAML::Node agents = YAML::LoadFile(dir + "/out/summary.json")["agents"];
  ASSERT_EQ(agents.size(), 3u);
  for (const YAML::Node& a : agents) {
    const YAML::Node places = a["places"];
    EXPECT_GT(places["described"].as<int>(), 3) << a["name"];
    EXPECT_GT(places["descriptor_kb_per_min"].as<double>(), 0.0);
    EXPECT_LT(places["descriptor_kb_per_min"].as<double>(), 200.0) << "bounded traffic";
  }
  EXPECT_TRUE(agents[1]["linked_to_first"].as<bool>());
  EXPECT_FALSE(agents[2]["linked_to_first"].as<bool>()) << "the hall's robot merged with the office";
}

// The comparisons' budget (places.max_comparisons_per_min): with 20 a
// minute the three agents of the test above compare no more than that in
// any minute of their clocks, heard places wait for it, and the two parts of
// sim_two's robot1 still merge, later; with the default (3000, far above
// the ~240 a minute of this run) nothing waits.
TEST(FlockRunner, PlaceComparisonsKeepToTheirBudgetAndStillMerge) {
  const std::string bags = source_dir() + "/bags";
  const std::string dir = flock_slam::testing::temp_dir();
  const auto run = [&](const std::string& name, const std::string& flock_config) {
    write_file(dir + "/" + name + ".yaml",
               "slam_config: " + source_dir() + "/config/slam.yaml\n"
               "flock_config: " + flock_config + "\n"
               "place_recognition: true\n"
               "agents:\n"
               "  - {name: first, bag: " + bags + "/sim_two.bag, scan_topic: /robot1/scan, end_s: 120}\n"
               "  - {name: second, bag: " + bags + "/sim_two.bag, scan_topic: /robot1/scan, begin_s: 80, reverse: true}\n"
               "  - {name: stranger, bag: " + bags + "/sim_three.bag, scan_topic: /robot2/scan}\n");
    const FlockRunSummary summary =
        run_flock_scenario(load_flock_scenario(dir + "/" + name + ".yaml"), dir + "/" + name, 1);
    return std::make_pair(summary, YAML::LoadFile(dir + "/" + name + "/summary.json")["agents"]);
  };
  write_file(dir + "/tight.flock.yaml", "places: {max_comparisons_per_min: 20}\n");
  const auto [tight, tight_agents] = run("tight", dir + "/tight.flock.yaml");
  const auto [loose, loose_agents] = run("loose", source_dir() + "/config/flock.yaml");
  ASSERT_EQ(tight_agents.size(), 3u);
  int waited = 0;
  for (const YAML::Node& a : tight_agents) {
    const YAML::Node p = a["places"];
    EXPECT_LE(p["peak_comparisons_per_min"].as<long>(), 20) << a["name"];
    EXPECT_GT(p["comparisons"].as<long>(), 20) << a["name"] << ": more than one minute's worth over the run";
    waited += p["comparisons_waited"].as<int>();
  }
  EXPECT_GT(waited, 0);
  long loose_peak = 0;
  for (const YAML::Node& a : loose_agents) {
    EXPECT_EQ(a["places"]["comparisons_waited"].as<int>(), 0) << a["name"];
    loose_peak = std::max(loose_peak, a["places"]["peak_comparisons_per_min"].as<long>());
  }
  EXPECT_GT(loose_peak, 20) << "the tight budget binds only if the run needs more";
  EXPECT_EQ(tight.merges_accepted, 1);
  EXPECT_EQ(loose.merges_accepted, 1);
  double tight_merge_s = -1.0, loose_merge_s = -1.0;
  for (const YAML::Node& r : YAML::LoadFile(dir + "/tight/merge_reports.json")) {
    if (r["accepted"].as<bool>()) tight_merge_s = r["time_s"].as<double>();
  }
  for (const YAML::Node& r : YAML::LoadFile(dir + "/loose/merge_reports.json")) {
    if (r["accepted"].as<bool>()) loose_merge_s = r["time_s"].as<double>();
  }
  EXPECT_GT(tight_merge_s, loose_merge_s) << "the comparisons that found the merge waited";
}

TEST(FlockRunner, BadScenariosNameTheFileAndKey) {
  const std::string dir = flock_slam::testing::temp_dir();
  const std::string bag = source_dir() + "/bags/sim_two.bag";
  const auto expect_error = [&](const std::string& text, const std::string& expected) {
    write_file(dir + "/s.yaml", text);
    try {
      load_flock_scenario(dir + "/s.yaml");
      ADD_FAILURE() << "no error for:\n" << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("s.yaml"), std::string::npos) << e.what();
    }
  };
  expect_error("agents: []\n", "at least one agent");
  expect_error("agents:\n  - {name: a, bag: /nonexistent.bag}\n", "does not exist");
  expect_error("agents:\n  - {name: a, bag: " + bag + ", colour: red}\n", "colour");
  expect_error("agents:\n  - {name: a, bag: " + bag + "}\n  - {name: a, bag: " + bag + "}\n", "used twice");
  expect_error("agents:\n  - {name: a, bag: " + bag + ", begin_s: 5, end_s: 2}\n", "end_s");
  expect_error("agents:\n  - {name: a, bag: " + bag + "}\nrendezvous:\n  - {time_s: 1, agents: [a, a]}\n",
               "two different agents");
}

}  // namespace
}  // namespace flock_slam::ros_bridge
