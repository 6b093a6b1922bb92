// The flock's parts without ROS: relative pose between two agents' maps,
// map merging, conflict detection, and what a peer's bad data does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "../sim_scan.h"
#include "../test_util.h"
#include "flock_slam/flock/conflict.h"
#include "flock_slam/flock/map_merge.h"
#include "flock_slam/flock/peer_layers.h"
#include "flock_slam/flock/place_recognition.h"
#include "flock_slam/flock/places.h"
#include "flock_slam/flock/relative_pose.h"
#include "flock_slam/flock/rendezvous.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/sim/world.h"
#include "flock_slam/slam/agent.h"

namespace flock_slam::flock {
namespace {

using geometry::Pose2;

std::vector<Pose2> route(const std::vector<Pose2>& corners, double step_m) {
  std::vector<Pose2> poses;
  for (std::size_t i = 0; i + 1 < corners.size(); ++i) {
    const Pose2& a = corners[i];
    const Pose2& b = corners[i + 1];
    const double length = std::hypot(b.x() - a.x(), b.y() - a.y());
    const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
    for (double s = 0; s < length; s += step_m) {
      poses.emplace_back(a.x() + s * std::cos(heading), a.y() + s * std::sin(heading), heading);
    }
  }
  return poses;
}

// The same with the turns at the corners made in steps of at most
// `turn_rad` (a robot turns in place; an agent's step should not turn 90°).
std::vector<Pose2> smooth_route(const std::vector<Pose2>& corners, double step_m, double turn_rad) {
  std::vector<Pose2> poses;
  for (const Pose2& p : route(corners, step_m)) {
    if (!poses.empty()) {
      const Pose2 last = poses.back();
      const double turn = geometry::normalize_angle(p.theta() - last.theta());
      const int steps = static_cast<int>(std::ceil(std::abs(turn) / turn_rad));
      for (int k = 1; k < steps; ++k) poses.emplace_back(last.x(), last.y(), last.theta() + turn * k / steps);
    }
    poses.push_back(p);
  }
  return poses;
}

// Two agents in the office world, each on its own loop; they share the
// cross corridor (x = 14.7 and 15.3). Agent A's map frame is the world;
// agent B's map frame sits at `b_frame_` in the world.
class TwoAgents : public ::testing::Test {
 protected:
  void SetUp() override {
    lidar_.beams = 541;
    lidar_.fov_rad = 1.5 * M_PI;
    lidar_.mount = Pose2(0.15, 0.0, 0.0);
    common::Random random(7);
    for (const Pose2& p : route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 15, 0}, {5, 15, 0}, {5, 5, 0}, {9, 5, 0}}, 0.4)) {
      map::add_scan(&map_a_, scan(p, &random), p, map::ScanUpdateConfig());
    }
    for (const Pose2& p : route({{21, 15, 0}, {15.3, 15, 0}, {15.3, 5, 0}, {25, 5, 0}, {25, 15, 0}, {21, 15, 0}}, 0.4)) {
      map::add_scan(&map_b_, scan(p, &random), b_frame_.inverse() * p, map::ScanUpdateConfig());
    }
    a_pose_ = Pose2(14.7, 10.0, M_PI / 2);
    b_world_ = Pose2(16.5, 15.0, M_PI);
    b_scan_ = scan(b_world_, &random);
  }
  geometry::LaserScan scan(const Pose2& pose, common::Random* random) {
    return flock_slam::testing::simulated_scan(world_, lidar_, pose, random);
  }
  // The share of a map's wall cells (world frame) within 0.1 m of a wall of the world.
  double wall_share_on_world_walls(const TbmGrid& map) const {
    const map::CellBounds bounds = map.bounds();
    int walls = 0, on_walls = 0;
    for (int y = bounds.min_y; y <= bounds.max_y; ++y) {
      for (int x = bounds.min_x; x <= bounds.max_x; ++x) {
        if (map.at(x, y).probability() <= 0.65) continue;
        ++walls;
        const geometry::Point2 c{(x + 0.5) * 0.05, (y + 0.5) * 0.05};
        bool near = false;
        for (double dx = -0.1; dx <= 0.1 && !near; dx += 0.05) {
          for (double dy = -0.1; dy <= 0.1 && !near; dy += 0.05) near = world_.is_wall({c.x + dx, c.y + dy});
        }
        on_walls += near;
      }
    }
    return walls ? static_cast<double>(on_walls) / walls : 0.0;
  }
  PeerView peer() const { return {"b", &map_b_, &b_scan_, b_frame_.inverse() * b_world_}; }
  // The office's halves are each other's image turned 180° about the cross
  // corridor's centre (15, 10), and this meeting's range cannot tell B from
  // its mirror (5.3 m from A to the truth, 5.1 m to the mirror): the paired
  // ambiguity test (the default) calls it ambiguous
  // (AMeetingInTheMirroredOfficeIsAmbiguousByThePairedTest); the ratio takes
  // the truth, which puts more of the query on walls this map holds. Tests
  // about what follows a match take the ratio.
  static FlockConfig ratio_config() {
    FlockConfig config;
    config.relative_pose.ambiguity_min_t = 0.0;
    return config;
  }

  sim::World world_ = sim::World::load(flock_slam::testing::source_dir() + "/bags/worlds/office.yaml");
  sim::LidarConfig lidar_;
  Pose2 b_frame_{3.0, -2.0, 1.0};
  TbmGrid map_a_{0.05}, map_b_{0.05};
  Pose2 a_pose_, b_world_;
  geometry::LaserScan b_scan_;
};

void expect_near(const Pose2& truth, const Pose2& found, double metres, double degrees) {
  const Pose2 error = truth.between(found);
  EXPECT_LT(error.translation_norm(), metres) << "truth " << truth << ", found " << found;
  EXPECT_LT(std::abs(error.theta()) * 180 / M_PI, degrees) << "truth " << truth << ", found " << found;
}

TEST_F(TwoAgents, RelativePoseFromFarPriorsAnyHeading) {
  RelativePoseConfig config;
  const RelativePoseEstimator estimator(map_a_, config);
  const QueryPoints query = make_query(&b_scan_, &map_b_, b_frame_.inverse() * b_world_, config);
  for (const Pose2& offset : {Pose2(2.0, -1.5, 2.5), Pose2(-2.5, 1.0, -1.2), Pose2(0.5, 2.5, 3.1), Pose2(0, 0, 0)}) {
    const Pose2 prior(b_world_.x() + offset.x(), b_world_.y() + offset.y(), b_world_.theta() + offset.theta());
    const RelativePoseResult r = estimator.estimate(query, prior);
    EXPECT_TRUE(r.accepted) << r.reason;
    expect_near(b_world_, r.pose, 0.10, 1.0);
    for (const RelativePoseResult::Contender& k : r.contenders) EXPECT_FALSE(k.competes) << k.share << " " << k.t;
  }
}

TEST_F(TwoAgents, AlignPeerGivesThePeersMapFrame) {
  const Alignment a = align_peer(map_a_, a_pose_, peer(), ratio_config());
  ASSERT_TRUE(a.accepted) << a.reason;
  EXPECT_EQ(a.reason, "merged");
  expect_near(b_frame_, a.peer_map_in_this_map, 0.10, 1.0);
  EXPECT_LT(a.conflicts.flagged_share, 0.02) << "clean maps: almost nothing flagged";
}

// The default ambiguity test on the office's mirror (see ratio_config):
// the best is the truth and the one rival is B's mirror image, which the
// truth leads by less than two standard errors, so the meeting is
// ambiguous (retryable); with B's range from A it stays ambiguous, as the
// mirror is at that range too.
TEST_F(TwoAgents, AMeetingInTheMirroredOfficeIsAmbiguousByThePairedTest) {
  const FlockConfig config;
  ASSERT_GT(config.relative_pose.ambiguity_min_t, 0.0) << "the paired test is the default";
  const Pose2 mirror(30.0 - b_world_.x(), 20.0 - b_world_.y(), b_world_.theta() + M_PI);
  const double range = std::hypot(b_world_.x() - a_pose_.x(), b_world_.y() - a_pose_.y());
  EXPECT_LT(std::abs(std::hypot(mirror.x() - a_pose_.x(), mirror.y() - a_pose_.y()) - range),
            config.relative_pose.range_tolerance_m);
  const PeerRange reading = range_reading(range, 0.0, 0.0, 0.0);
  for (const PeerRange* r : {static_cast<const PeerRange*>(nullptr), &reading}) {
    SCOPED_TRACE(r ? "with the range" : "without a range");
    const Alignment a = align_peer(map_a_, a_pose_, peer(), config, nullptr, r);
    EXPECT_EQ(a.verdict, AlignVerdict::kAmbiguous) << a.reason;
    EXPECT_TRUE(retryable(a.verdict));
    expect_near(b_world_, a.match.pose, 0.10, 1.0);  // the best is the truth ...
    ASSERT_FALSE(a.match.contenders.empty());
    bool mirror_competes = false;
    for (const RelativePoseResult::Contender& k : a.match.contenders) {
      if (k.competes) {
        EXPECT_LT(k.t, config.relative_pose.ambiguity_min_t);
        mirror_competes |= std::hypot(k.pose.x() - mirror.x(), k.pose.y() - mirror.y()) < 0.3 &&
                           std::abs(geometry::normalize_angle(k.pose.theta() - mirror.theta())) < 0.05;
      }
    }
    EXPECT_TRUE(mirror_competes) << "... and its mirror image is the rival";
  }
}

TEST_F(TwoAgents, AScanFromAnotherWorldIsRejected) {
  const sim::World hall = sim::World::load(flock_slam::testing::source_dir() + "/bags/worlds/hall.yaml");
  common::Random random(3);
  TbmGrid hall_map(0.05);
  for (const Pose2& p : route({{6, 6, 0}, {14, 6, 0}, {14, 12, 0}}, 0.5)) {
    map::add_scan(&hall_map, flock_slam::testing::simulated_scan(hall, lidar_, p, &random), p, map::ScanUpdateConfig());
  }
  const geometry::LaserScan stranger = flock_slam::testing::simulated_scan(hall, lidar_, Pose2(14, 9, 1.5), &random);
  const PeerView view{"hall", &hall_map, &stranger, Pose2(14, 9, 1.5)};
  const Alignment a = align_peer(map_a_, a_pose_, view, FlockConfig());
  EXPECT_FALSE(a.accepted);
  EXPECT_TRUE(a.reason.find("weak") != std::string::npos || a.reason.find("ambiguous") != std::string::npos) << a.reason;
}

TEST_F(TwoAgents, RecentScansKeepTheirPointsWhereTheyWereSeen) {
  RelativePoseConfig config;
  config.recent_scans = 40;
  RecentScans recent(config);
  common::Random random(11);
  // B's way to the meeting, world frame, round a corner (a view left in the
  // wrong frame would not land on the walls).
  const std::vector<Pose2> path = route({{15.3, 11, 0}, {15.3, 15, 0}, {21, 15, 0}}, 0.4);
  ASSERT_LT(path.size(), 40u);
  for (const Pose2& p : path) recent.add(scan(p, &random), b_frame_.inverse() * p);
  EXPECT_EQ(recent.size(), path.size()) << "0.4 m apart: every one kept";
  const Pose2 now = b_frame_.inverse() * path.back();
  recent.add(scan(path.back(), &random), now);
  EXPECT_EQ(recent.size(), path.size()) << "a scan where the last one was is not kept again";
  const std::vector<geometry::Point2> view = recent.view(now);
  ASSERT_GT(view.size(), 2000u);
  int on_walls = 0;
  for (const geometry::Point2& q : view) {
    const geometry::Point2 w = path.back() * q;  // B's base at `now` is path.back() in the world
    bool near = false;
    for (double dx = -0.1; dx <= 0.1 && !near; dx += 0.05) {
      for (double dy = -0.1; dy <= 0.1 && !near; dy += 0.05) near = world_.is_wall({w.x + dx, w.y + dy});
    }
    on_walls += near;
  }
  EXPECT_GT(static_cast<double>(on_walls) / view.size(), 0.95) << "the older scans' points, moved into the frame of now";
  // At most recent_scans, the newest.
  RelativePoseConfig five = config;
  five.recent_scans = 5;
  RecentScans last(five);
  for (const Pose2& p : path) last.add(scan(p, &random), b_frame_.inverse() * p);
  EXPECT_EQ(last.size(), 5u);
  // The scan at `now` is the query's own: the view leaves it out.
  RecentScans one(config);
  one.add(scan(path.back(), &random), now);
  EXPECT_TRUE(one.view(now).empty());
  // A step whose loop closure moved the frame starts them afresh with its own scan.
  last.add(scan(path.front(), &random), b_frame_.inverse() * path.front(), true);
  EXPECT_EQ(last.size(), 1u);
  recent.clear();
  EXPECT_EQ(recent.size(), 0u);
  EXPECT_TRUE(recent.view(now).empty());
}

TEST_F(TwoAgents, RecentScansAreJudgedWhereThisMapCanJudgeThem) {
  // B's last scans along its own corridor, much of it never seen by A, up to
  // where it takes the scan it offers (b_world_).
  RelativePoseConfig config;
  config.recent_scans = 20;
  config.score_observed_only = true;
  RecentScans recent(config);
  common::Random random(12);
  std::vector<Pose2> path = route({{25, 15, 0}, {16.5, 15, 0}}, 0.4);
  path.push_back(b_world_);
  for (const Pose2& p : path) recent.add(scan(p, &random), b_frame_.inverse() * p);
  const Pose2 b_pose = b_frame_.inverse() * b_world_;
  const std::vector<geometry::Point2> view = recent.view(b_pose);
  const QueryPoints query = make_query(&b_scan_, &map_b_, b_pose, config, &view);
  const QueryPoints without = make_query(&b_scan_, &map_b_, b_pose, config);
  EXPECT_GT(query.refine.size(), without.refine.size() + 500) << "the last scans are in the query";
  const RelativePoseEstimator estimator(map_a_, config);
  const Pose2 prior(15.5, 14.0, 2.0);
  const RelativePoseResult r = estimator.estimate(query, prior);
  ASSERT_TRUE(r.accepted) << r.reason;
  expect_near(b_world_, r.pose, 0.10, 1.0);
  EXPECT_LT(r.observed_share, 0.95) << "some of B's points fall where A never looked";
  EXPECT_GE(r.observed_share, config.min_observed_share);
  // Judged over every point, the unseen ones pull the same match below min_score.
  EXPECT_LT(r.score, config.min_score);
  RelativePoseConfig every = config;
  every.score_observed_only = false;
  const RelativePoseResult all = RelativePoseEstimator(map_a_, every).estimate(query, prior);
  EXPECT_FALSE(all.accepted);
  EXPECT_NE(all.reason.find("below min_score"), std::string::npos) << all.reason;
  // Its kind said as such (a layer's counters read it; with score_observed_only
  // off there is no observed share to tell it by).
  EXPECT_EQ(all.weak, WeakReason::kLowScore);
  EXPECT_EQ(r.weak, WeakReason::kNone);
  // And too little of the query where A can judge it is weak, whatever it scores there.
  RelativePoseConfig strict = config;
  strict.min_observed_share = 0.99;
  const RelativePoseResult few = RelativePoseEstimator(map_a_, strict).estimate(query, prior);
  EXPECT_FALSE(few.accepted);
  EXPECT_NE(few.reason.find("cells this map observed"), std::string::npos) << few.reason;
  EXPECT_EQ(few.weak, WeakReason::kUnobserved);
}

TEST_F(TwoAgents, BadPeerDataIsRejectedWithAReason) {
  const FlockConfig config;
  TbmGrid coarse(0.1);
  coarse.mutable_at(0, 0).set(map::Masses{0.9, 0.0, 0.1});
  PeerView view = peer();
  view.map = &coarse;
  EXPECT_NE(align_peer(map_a_, a_pose_, view, config).reason.find("cells are 0.1"), std::string::npos);
  const TbmGrid empty(0.05);
  view.map = &empty;
  EXPECT_NE(align_peer(map_a_, a_pose_, view, config).reason.find("empty"), std::string::npos);
  view = peer();
  view.pose = Pose2(std::numeric_limits<double>::quiet_NaN(), 0, 0);
  EXPECT_NE(align_peer(map_a_, a_pose_, view, config).reason.find("not finite"), std::string::npos);
  view = peer();
  view.scan = nullptr;
  EXPECT_FALSE(align_peer(map_a_, a_pose_, view, config).accepted);
  // Nothing was merged anywhere: align_peer never writes.
  EXPECT_FALSE(map_a_.at(map_a_.index({20.0, 10.0}).x, map_a_.index({20.0, 10.0}).y).known());
}

// An ambiguous match (made so here: any candidate above 0.7 of the best
// competes) is settled by the memory of earlier attempts only when its
// best pose alone agrees with it.
TEST_F(TwoAgents, AnAmbiguousMatchIsTakenWhenOnlyItsBestAgreesWithTheLastMerge) {
  FlockConfig config;
  config.relative_pose.ambiguity_min_t = 0.0;  // the ratio's ambiguity, made strict: rivals to tell apart
  config.relative_pose.max_ambiguity = 0.7;
  config.relative_pose.coarse_share = 0.7;
  config.relative_pose.max_candidates = 100;
  const Alignment alone = align_peer(map_a_, a_pose_, peer(), config);
  ASSERT_EQ(alone.verdict, AlignVerdict::kAmbiguous) << alone.reason;
  ASSERT_TRUE(alone.match.contenders_complete);
  ASSERT_FALSE(alone.match.contenders.empty());
  expect_near(b_frame_, alone.peer_map_in_this_map, 0.10, 1.0);

  PeerHypotheses merged_here;
  merged_here.merged = Pose2(b_frame_.x() + 0.1, b_frame_.y() - 0.1, b_frame_.theta() + 0.01);  // a little drift
  const Alignment settled = align_peer(map_a_, a_pose_, peer(), config, &merged_here);
  ASSERT_TRUE(settled.accepted) << settled.reason;
  EXPECT_TRUE(settled.settled_by_memory);
  EXPECT_NE(settled.reason.find("the last merge did"), std::string::npos) << settled.reason;
  expect_near(b_frame_, settled.peer_map_in_this_map, 0.10, 1.0);
  expect_near(b_frame_, *merged_here.merged, 0.10, 1.0);  // the memory now holds this merge

  PeerHypotheses merged_elsewhere;
  merged_elsewhere.merged = Pose2(b_frame_.x() + 1.0, b_frame_.y(), b_frame_.theta());
  EXPECT_EQ(align_peer(map_a_, a_pose_, peer(), config, &merged_elsewhere).verdict, AlignVerdict::kAmbiguous);
  // The last merge put the peer where a rival of the best does: that rival's.
  const Pose2 peer_pose = peer().pose;
  const auto rival = std::find_if(alone.match.contenders.begin(), alone.match.contenders.end(),
                                  [&](const auto& k) { return k.competes; });
  ASSERT_NE(rival, alone.match.contenders.end());
  PeerHypotheses merged_at_rival;
  merged_at_rival.merged = rival->pose * peer_pose.inverse();
  const Alignment held = align_peer(map_a_, a_pose_, peer(), config, &merged_at_rival);
  EXPECT_EQ(held.verdict, AlignVerdict::kAmbiguous) << held.reason;
  EXPECT_FALSE(held.settled_by_memory);

  // No merge yet: the last attempt's candidates. The same offer again
  // (nobody moved) brings every candidate back: still ambiguous.
  PeerHypotheses attempts;
  EXPECT_EQ(align_peer(map_a_, a_pose_, peer(), config, &attempts).verdict, AlignVerdict::kAmbiguous);
  EXPECT_EQ(attempts.last_attempt.size(), alone.match.contenders.size() + 1);
  EXPECT_FALSE(attempts.merged);
  EXPECT_EQ(align_peer(map_a_, a_pose_, peer(), config, &attempts).verdict, AlignVerdict::kAmbiguous);
  // Only the best's relation seen before: taken.
  attempts.last_attempt = {alone.peer_map_in_this_map, Pose2(40.0, 40.0, 0.0)};
  EXPECT_TRUE(align_peer(map_a_, a_pose_, peer(), config, &attempts).settled_by_memory);

  // A weak attempt (nothing reaches min_score) leaves the memory as it was.
  FlockConfig strict = config;
  strict.relative_pose.min_score = 0.99;
  PeerHypotheses before;
  before.merged = b_frame_;
  before.last_attempt = {Pose2(1, 2, 3)};
  ASSERT_EQ(align_peer(map_a_, a_pose_, peer(), strict, &before).verdict, AlignVerdict::kWeak);
  ASSERT_EQ(before.last_attempt.size(), 1u);
  EXPECT_EQ(before.last_attempt[0].x(), 1.0);
  EXPECT_EQ(before.merged->x(), b_frame_.x());

  config.relative_pose.hypothesis_tolerance_m = 0.0;  // off
  PeerHypotheses off;
  off.merged = b_frame_;
  EXPECT_EQ(align_peer(map_a_, a_pose_, peer(), config, &off).verdict, AlignVerdict::kAmbiguous);
}

// relative_pose.ambiguity_min_t: a room that is its own mirror image (180°
// about its centre) but for a partition standing out of one wall. Without
// the partition the best pose and its mirror explain the scan alike: the
// paired test finds no lead (ambiguous, as the ratio is). With it, most of
// the walls still fit both poses — the ratio of their scores stays near 1
// and calls the match ambiguous — but the blocks that differ, the
// partition's, all favour the truth: the paired test accepts it.
sim::World mirrored_room(bool partition) {
  io::MapImage image;
  image.width = 320;   // 16 x 10 m
  image.height = 200;
  image.resolution_m = 0.05;
  image.pixels.assign(static_cast<std::size_t>(image.width) * image.height, 254);
  const auto wall = [&](double x0, double y0, double x1, double y1) {
    for (int row = 0; row < image.height; ++row) {
      for (int col = 0; col < image.width; ++col) {
        const double x = (col + 0.5) * 0.05, y = (image.height - row - 0.5) * 0.05;
        if (x >= x0 && x <= x1 && y >= y0 && y <= y1) image.pixels[static_cast<std::size_t>(row) * image.width + col] = 0;
      }
    }
  };
  wall(1.0, 1.0, 15.0, 1.1);
  wall(1.0, 8.9, 15.0, 9.0);
  wall(1.0, 1.0, 1.1, 9.0);
  wall(14.9, 1.0, 15.0, 9.0);
  if (partition) wall(11.0, 6.8, 11.1, 9.0);  // 2.2 m out of the north wall, east of the centre
  return sim::World(image);
}

TEST(PairedAmbiguity, ShareEvidenceDoesNotHideWhatTellsTwoPosesApart) {
  sim::LidarConfig lidar;
  lidar.beams = 541;
  lidar.fov_rad = 1.5 * M_PI;
  const Pose2 truth(9.0, 4.0, 0.9);  // facing the partition (north-east)
  RelativePoseConfig ratio;
  ratio.ambiguity_min_t = 0.0;
  RelativePoseConfig paired = ratio;
  paired.ambiguity_min_t = 2.0;
  for (const bool partition : {false, true}) {
    const sim::World world = mirrored_room(partition);
    common::Random random(11);
    TbmGrid map(0.05);
    for (const Pose2& p : route({{3, 3.5, 0}, {13, 3.5, 0}, {13, 6.5, 0}, {3, 6.5, 0}, {3, 3.5, 0}}, 0.4)) {
      map::add_scan(&map, flock_slam::testing::simulated_scan(world, lidar, p, &random), p, map::ScanUpdateConfig());
    }
    const geometry::LaserScan scan = flock_slam::testing::simulated_scan(world, lidar, truth, &random);
    const Pose2 prior(truth.x() + 1.0, truth.y() - 0.5, truth.theta() + 0.5);
    const RelativePoseResult by_ratio = RelativePoseEstimator(map, ratio).estimate(scan, prior);
    const RelativePoseResult by_lead = RelativePoseEstimator(map, paired).estimate(scan, prior);
    SCOPED_TRACE(partition ? "with the partition" : "a mirror image of itself");
    // The truth and its mirror are both found (either may come out best in
    // the room without the partition), and the ratio cannot tell them apart.
    ASSERT_TRUE(by_ratio.contenders_complete);
    const Pose2 mirror(16.0 - truth.x(), 10.0 - truth.y(), truth.theta() + M_PI);
    const auto found = [&](const Pose2& where) {
      return std::hypot(by_lead.pose.x() - where.x(), by_lead.pose.y() - where.y()) < 0.2 ||
             std::any_of(by_lead.contenders.begin(), by_lead.contenders.end(), [&](const auto& k) {
               return std::hypot(k.pose.x() - where.x(), k.pose.y() - where.y()) < 0.2;
             });
    };
    EXPECT_TRUE(found(truth) && found(mirror)) << "the truth and its mirror are the best and a contender";
    EXPECT_EQ(by_ratio.verdict, MatchVerdict::kAmbiguous) << by_ratio.reason;
    if (!partition) {
      EXPECT_EQ(by_lead.verdict, MatchVerdict::kAmbiguous) << by_lead.reason;
      EXPECT_LT(by_lead.distinct_t, paired.ambiguity_min_t);  // no lead beyond chance's (about 1 here)
    } else {
      EXPECT_TRUE(by_lead.accepted) << by_lead.reason;
      EXPECT_GE(by_lead.distinct_t, paired.ambiguity_min_t);
      expect_near(truth, by_lead.pose, 0.05, 0.5);
      EXPECT_GT(by_ratio.ambiguity, ratio.max_ambiguity);
    }
  }
}

// A proximity reading limits the search to the peer's bases at its
// distance: at the true distance the ambiguous match above is found there
// with every contender in the ring; at a distance 1.5 m off, whatever is
// found is in that ring, not at the truth.
TEST_F(TwoAgents, AMeasuredRangeLimitsTheSearchToItsRing) {
  FlockConfig config;
  config.relative_pose.ambiguity_min_t = 0.0;  // the ratio's ambiguity, made strict: rivals to tell apart
  config.relative_pose.max_ambiguity = 0.7;
  config.relative_pose.coarse_share = 0.7;
  config.relative_pose.max_candidates = 100;
  const Alignment alone = align_peer(map_a_, a_pose_, peer(), config);
  ASSERT_GT(alone.match.contenders.size(), 0u);
  ASSERT_FALSE(alone.match.ringed);
  const double d = std::hypot(b_world_.x() - a_pose_.x(), b_world_.y() - a_pose_.y());
  const auto from_a = [&](const Pose2& p) { return std::hypot(p.x() - a_pose_.x(), p.y() - a_pose_.y()); };
  const double tolerance = config.relative_pose.range_tolerance_m;
  const PeerRange true_range{d, 0.0};
  const Alignment ranged = align_peer(map_a_, a_pose_, peer(), config, nullptr, &true_range);
  EXPECT_TRUE(ranged.match.ringed);
  expect_near(b_world_, ranged.match.pose, 0.10, 1.0);
  for (const auto& k : ranged.match.contenders) EXPECT_NEAR(from_a(k.pose), d, tolerance + 1e-6);
  EXPECT_LT(ranged.match.contenders.size(), alone.match.contenders.size());
  EXPECT_LT(ranged.match.nodes, alone.match.nodes);
  const PeerRange wrong{d + 1.5, 0.0};
  const Alignment off = align_peer(map_a_, a_pose_, peer(), config, nullptr, &wrong);
  EXPECT_FALSE(off.accepted && off.match.pose.between(b_world_).translation_norm() < 0.3) << off.reason;
  EXPECT_EQ(off.verdict, AlignVerdict::kAmbiguous) << off.reason;  // corridor poses in the ring, none standing out
  EXPECT_NEAR(from_a(off.match.pose), d + 1.5, tolerance + 1e-6);
  for (const auto& k : off.match.contenders) EXPECT_NEAR(from_a(k.pose), d + 1.5, tolerance + 1e-6);

  // The ring: the tolerance grows with the reading's age; unusable readings give none.
  const RelativePoseConfig& c = config.relative_pose;
  const std::optional<RangeRing> fresh = range_ring(a_pose_, {2.0, 0.0}, c);
  ASSERT_TRUE(fresh);
  EXPECT_DOUBLE_EQ(fresh->min_m, 2.0 - c.range_tolerance_m);
  EXPECT_DOUBLE_EQ(fresh->max_m, 2.0 + c.range_tolerance_m);
  const std::optional<RangeRing> older = range_ring(a_pose_, range_reading(0.2, 10.0, 10.4, 10.1), c);
  ASSERT_TRUE(older);
  EXPECT_DOUBLE_EQ(older->min_m, 0.0);
  EXPECT_NEAR(older->max_m, 0.2 + c.range_tolerance_m + (0.4 + 0.1) * c.range_speed_mps, 1e-12);  // both gaps
  EXPECT_FALSE(range_ring(a_pose_, {std::numeric_limits<double>::quiet_NaN(), 0.0}, c));
  EXPECT_FALSE(range_ring(a_pose_, {-1.0, 0.0}, c));
  EXPECT_FALSE(range_ring(a_pose_, {2.0, c.range_max_age_s + 0.1}, c));
  RelativePoseConfig unused = c;
  unused.range_tolerance_m = 0.0;
  EXPECT_FALSE(range_ring(a_pose_, {2.0, 0.0}, unused));
}

TEST(FlockConfig, ShippedFileLoadsAndBadValuesAreErrors) {
  const FlockConfig shipped = load_flock_config(flock_slam::testing::source_dir() + "/config/flock.yaml");
  const FlockConfig defaults;
  EXPECT_EQ(shipped.relative_pose.min_score, defaults.relative_pose.min_score);
  EXPECT_EQ(shipped.relative_pose.max_ambiguity, defaults.relative_pose.max_ambiguity);
  EXPECT_EQ(shipped.relative_pose.map_query_radius_m, defaults.relative_pose.map_query_radius_m);
  EXPECT_EQ(shipped.merge.rule, defaults.merge.rule);
  EXPECT_EQ(shipped.merge.track_composed, defaults.merge.track_composed);
  EXPECT_EQ(shipped.merge.refine_every_scans, defaults.merge.refine_every_scans);
  EXPECT_EQ(shipped.merge.refine_local_m, defaults.merge.refine_local_m);
  EXPECT_EQ(shipped.conflicts.min_cluster_matches, defaults.conflicts.min_cluster_matches);
  EXPECT_EQ(shipped.place_recognition, defaults.place_recognition);
  EXPECT_EQ(shipped.places.min_inliers, defaults.places.min_inliers);
  EXPECT_EQ(shipped.places.spacing_m, defaults.places.spacing_m);
  EXPECT_EQ(shipped.places.max_verifications_per_min, defaults.places.max_verifications_per_min);
  EXPECT_EQ(shipped.places.max_comparisons_per_min, defaults.places.max_comparisons_per_min);
  const std::string dir = flock_slam::testing::temp_dir();
  for (const char* bad : {"merge: {rule: max}\n", "relative_pose: {max_ambiguity: 2}\n", "relativ_pose: {}\n",
                                 "relative_pose: {hypothesis_tolerance_m: -1}\n", "relative_pose: {hypothesis_tolerance_rad: 4}\n",
                                 "relative_pose: {range_tolerance_m: -1}\n", "relative_pose: {range_max_age_s: 100}\n",
                                 "relative_pose: {ambiguity_min_t: -1}\n", "relative_pose: {ambiguity_block_m: 0}\n",
                                 "conflicts: {min_cluster_matches: 1}\n", "places: {spacing_m: 0}\n",
                                 "places: {min_inliers: 2}\n", "places: {ratio: 1.5}\n", "places: {radius: 8}\n",
                                 "places: {radius_m: 60}\n", "places: {min_inliers: 120}\n",
                                 "places: {min_keypoints: 300}\n", "places: {max_comparisons_per_min: -1}\n",
                                 "merge: {refine_every_scans: -1}\n",
                                 "merge: {refine_window_m: 0}\n", "merge: {refine_min_score: 1.5}\n",
                                 "merge: {refine_local_m: -2}\n", "merge: {refine_sigma_rad: 0}\n"}) {
    flock_slam::testing::write_file(dir + "/bad.yaml", bad);
    EXPECT_THROW(load_flock_config(dir + "/bad.yaml"), std::runtime_error) << bad;
  }
}

TEST_F(TwoAgents, MergedMapAgreesWithOneBuiltFromBothRoutes) {
  const Alignment a = align_peer(map_a_, a_pose_, peer(), ratio_config());
  ASSERT_TRUE(a.accepted) << a.reason;
  TbmGrid merged = copy_map(map_a_);
  const MergeStats stats = merge_maps(&merged, map_b_, a.peer_map_in_this_map, MergeConfig());
  EXPECT_GT(stats.cells_added, 10000u);
  EXPECT_GT(stats.cells_combined, 1000u) << "the shared corridor";
  // The same scans, all in the world frame, straight into one map.
  TbmGrid truth_map = copy_map(map_a_);
  merge_maps(&truth_map, map_b_, b_frame_, MergeConfig());
  EXPECT_GT(agreement(merged, truth_map), 0.97);
  // Merged walls are where the world's walls are, as much as in a single
  // agent's map (the update's blur puts some a cell or two off).
  EXPECT_GT(wall_share_on_world_walls(merged), wall_share_on_world_walls(map_a_) - 0.02);
  EXPECT_GT(wall_share_on_world_walls(merged), 0.9);
}

TEST(MapMerge, RulesAndExcludedRegions) {
  TbmGrid into(0.05), other(0.05);
  into.mutable_at(0, 0).set({0.6, 0.0, 0.4});
  other.mutable_at(0, 0).set({0.6, 0.0, 0.4});
  other.mutable_at(10, 0).set({0.0, 0.8, 0.2});
  other.mutable_at(20, 0).set({0.9, 0.0, 0.1});
  TbmGrid half = copy_map(into);
  MergeConfig dempster;
  CellRegions excluded;
  excluded.boxes.push_back({20, 0, 20, 0});
  const MergeStats s = merge_maps(&into, other, Pose2(), dempster, excluded);
  EXPECT_EQ(s.cells_combined, 1u);
  EXPECT_EQ(s.cells_added, 1u);
  EXPECT_EQ(s.cells_excluded, 1u);
  EXPECT_NEAR(into.at(0, 0).masses().occupied, 1 - 0.4 * 0.4, 1e-3);  // Dempster: 0.84
  EXPECT_NEAR(into.at(10, 0).masses().empty, 0.8, 1e-3);
  EXPECT_FALSE(into.at(20, 0).known());
  MergeConfig half_sum;
  half_sum.rule = "half_sum";
  merge_maps(&half, other, Pose2(), half_sum);
  EXPECT_NEAR(half.at(0, 0).masses().occupied, 0.6, 1e-3);
  // A transform: the other map's cell (10, 0) lands 1 m up after a quarter turn about the origin.
  TbmGrid turned(0.05);
  merge_maps(&turned, other, Pose2(0, 0, M_PI / 2), dempster);
  EXPECT_TRUE(turned.at(-1, 10).known());
  EXPECT_NEAR(turned.at(-1, 10).masses().empty, 0.8, 1e-3);
  // Cautious: idempotent - a map merged with itself (or with what it already
  // holds) is unchanged, and the stronger support of each kind is kept.
  MergeConfig cautious;
  cautious.rule = "cautious";
  TbmGrid same = copy_map(other), stronger(0.05);
  merge_maps(&same, other, Pose2(), cautious);
  for (int x : {0, 10, 20}) {
    EXPECT_NEAR(same.at(x, 0).masses().occupied, other.at(x, 0).masses().occupied, 1e-4) << x;
    EXPECT_NEAR(same.at(x, 0).masses().empty, other.at(x, 0).masses().empty, 1e-4) << x;
  }
  stronger.mutable_at(0, 0).set({0.3, 0.0, 0.7});
  merge_maps(&stronger, other, Pose2(), cautious);
  EXPECT_NEAR(stronger.at(0, 0).masses().occupied, 0.6, 1e-3);
  // Opposing supports: occupied 0.6 against free 0.8, normalised.
  TbmGrid opposed(0.05);
  opposed.mutable_at(0, 0).set({0.0, 0.8, 0.2});
  merge_maps(&opposed, other, Pose2(), cautious);
  const double wo = 0.4, wf = 0.2, k = (1 - wo) * wf + wo * (1 - wf) + wo * wf;
  EXPECT_NEAR(opposed.at(0, 0).masses().occupied, (1 - wo) * wf / k, 1e-3);
  EXPECT_NEAR(opposed.at(0, 0).masses().empty, wo * (1 - wf) / k, 1e-3);
  MergeConfig bad;
  bad.rule = "max";
  EXPECT_THROW(merge_maps(&turned, other, Pose2(), bad), std::invalid_argument);
}

// A region of one map displaced by 0.6 m (a wrong match never fixed): the
// detector finds it and the merge leaves it out.
// The number of cells whose 16-bit masses differ between two grids.
int cells_differing(const TbmGrid& a, const TbmGrid& b) {
  map::CellBounds box = a.bounds();
  const map::CellBounds other = b.bounds();
  box.min_x = std::min(box.min_x, other.min_x), box.min_y = std::min(box.min_y, other.min_y);
  box.max_x = std::max(box.max_x, other.max_x), box.max_y = std::max(box.max_y, other.max_y);
  int differ = 0;
  for (int y = box.min_y; y <= box.max_y; ++y) {
    for (int x = box.min_x; x <= box.max_x; ++x) {
      differ += a.at(x, y).raw_occupied() != b.at(x, y).raw_occupied() || a.at(x, y).raw_empty() != b.at(x, y).raw_empty();
    }
  }
  return differ;
}

// The peers' maps kept as layers: a peer met again replaces its layer (its
// evidence counts once; fused twice it counts twice), the agent's own map
// stays its own, and what it sends a peer leaves that peer's layer out.
TEST_F(TwoAgents, APeersLayerIsReplacedNotFusedAgain) {
  slam::SlamConfig config;
  config.seed = 3;
  std::unique_ptr<slam::Agent> agent = slam::make_agent(config);
  common::Random random(5);
  geometry::StampNs stamp = 1'000'000'000;
  for (const Pose2& p : route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 12, 0}}, 0.3)) {
    geometry::LaserScan s = scan(p, &random);
    s.stamp_ns = stamp += 200'000'000;
    agent->process(s, p);
  }
  const TbmGrid own = copy_map(*agent->tbm_map());
  PeerLayers layers;
  layers.attach(agent.get());
  const MergeStats first = layers.merge("b", copy_map(map_b_), b_frame_);
  EXPECT_GT(first.cells_added, 1000u);
  const TbmGrid once = copy_map(*agent->tbm_map());
  EXPECT_GT(cells_differing(once, own), 1000);
  EXPECT_EQ(cells_differing(*agent->own_tbm_map(), own), 0) << "the agent's own map holds its own evidence only";
  layers.merge("b", copy_map(map_b_), b_frame_);
  EXPECT_EQ(cells_differing(*agent->tbm_map(), once), 0) << "met again: replaced, not fused again";
  TbmGrid twice = copy_map(once);
  merge_maps(&twice, map_b_, b_frame_, MergeConfig());
  EXPECT_GT(cells_differing(twice, once), 1000) << "fused again, the shared evidence counts twice";
  // What goes to b: this agent's own evidence; to anyone else: b's too.
  EXPECT_EQ(cells_differing(layers.offer_for("b"), own), 0);
  EXPECT_EQ(cells_differing(layers.offer_for("c"), once), 0);
  ASSERT_NE(layers.find("b"), nullptr);
  EXPECT_EQ(layers.find("c"), nullptr);
  layers.detach();
  agent->recompose();
  EXPECT_EQ(cells_differing(*agent->tbm_map(), own), 0) << "detached: the agent's own map alone";
  // Reset, the agent forgets its compose; attached again, it composes.
  layers.attach(agent.get());
  agent->reset();
  EXPECT_FALSE(agent->composing());
  layers.attach(agent.get());
  EXPECT_TRUE(agent->composing());
}

// merge.track_composed: false. The agent tracks against its own evidence:
// after a merge at a relation 0.3 m off, it goes on exactly as the same
// agent would alone, while the map it shows holds the peer's layer; tracking
// against the composed map, the offset walls move it.
TEST_F(TwoAgents, AnAgentTrackingItsOwnMapIsNotMovedByAPeersLayer) {
  const std::vector<Pose2> before = smooth_route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 12, 0}}, 0.3, 0.2);
  const std::vector<Pose2> after = smooth_route({{14.7, 12, 0}, {14.7, 15, 0}, {8, 15, 0}}, 0.3, 0.2);
  // b's map in the agent's map frame (its first pose), then 0.3 m off.
  const Pose2 off_relation = Pose2(0.3, 0.0, 0.0) * before.front().inverse() * b_frame_;
  const auto run = [&](int layers_mode) {  // 0 alone, 1 tracking its own map, 2 tracking the composed map
    slam::SlamConfig config;
    config.seed = 3;
    std::unique_ptr<slam::Agent> agent = slam::make_agent(config);
    MergeConfig merge;
    merge.track_composed = layers_mode == 2;
    PeerLayers layers(merge);
    common::Random random(5);
    geometry::StampNs stamp = 1'000'000'000;
    std::vector<Pose2> poses;
    for (const std::vector<Pose2>* part : {&before, &after}) {
      if (part == &after && layers_mode > 0) layers.merge_into(agent.get(), "b", copy_map(map_b_), off_relation, {}, {});
      for (const Pose2& p : *part) {
        geometry::LaserScan s = scan(p, &random);
        s.stamp_ns = stamp += 200'000'000;
        poses.push_back(agent->process(s, p).pose);
      }
    }
    if (layers_mode > 0) {
      EXPECT_GT(cells_differing(*agent->tbm_map(), *agent->own_tbm_map()), 1000) << "the map shown holds the layer";
    }
    return poses;
  };
  const std::vector<Pose2> alone = run(0), own = run(1), composed = run(2);
  ASSERT_EQ(alone.size(), own.size());
  ASSERT_EQ(alone.size(), composed.size());
  double moved = 0.0;
  for (std::size_t i = 0; i < alone.size(); ++i) {
    ASSERT_EQ(alone[i].x(), own[i].x()) << i;
    ASSERT_EQ(alone[i].y(), own[i].y()) << i;
    ASSERT_EQ(alone[i].theta(), own[i].theta()) << i;
    moved = std::max(moved, alone[i].between(composed[i]).translation_norm());
  }
  EXPECT_GT(moved, 0.005) << "tracking the composed map, the layer's offset walls move the agent";
  std::printf("tracking the composed map: up to %.3f m from the agent alone\n", moved);
}

// merge.refine_every_scans: the layer's relation from the agent's own scans.
// A layer merged 0.3 m and 1.7 degrees off (where they meet) is moved to
// within a few centimetres of the true relation (0.36 -> 0.05 m at worst
// along the route after the meeting) by the scans of the corridors both
// saw, and the agent (tracking its own map) goes on exactly as alone.
TEST_F(TwoAgents, ALayerMergedOffIsMovedWhereTheAgentsScansFitIt) {
  const std::vector<Pose2> before = smooth_route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 8, 0}}, 0.3, 0.2);
  const std::vector<Pose2> after = smooth_route({{14.7, 8, 0}, {14.7, 15, 0}, {8, 15, 0}}, 0.3, 0.2);
  const Pose2 truth = before.front().inverse() * b_frame_;  // b's map in the agent's map frame (its first pose)
  // 0.3 m and 1.7 degrees off where they meet (the end of `before`).
  const Pose2 meeting = before.front().inverse() * before.back();
  const Pose2 off_relation = meeting * Pose2(0.3, 0.0, 0.03) * meeting.inverse() * truth;
  const auto run = [&](bool refine, PeerLayers* layers) {
    slam::SlamConfig config;
    config.seed = 3;
    std::unique_ptr<slam::Agent> agent = slam::make_agent(config);
    common::Random random(5);
    geometry::StampNs stamp = 1'000'000'000;
    std::vector<Pose2> poses;
    int moves = 0;
    for (const std::vector<Pose2>* part : {&before, &after}) {
      if (part == &after && refine) layers->merge_into(agent.get(), "b", copy_map(map_b_), off_relation, {}, {});
      for (const Pose2& p : *part) {
        geometry::LaserScan s = scan(p, &random);
        s.stamp_ns = stamp += 200'000'000;
        const slam::StepResult step = agent->process(s, p);
        if (refine) moves += layers->observe(s, step);
        poses.push_back(step.pose);
      }
    }
    if (refine) {
      EXPECT_GT(moves, 0);
      layers->detach();
    }
    return poses;
  };
  MergeConfig merge;
  merge.track_composed = false;
  merge.refine_every_scans = 2;
  merge.refine_min_samples = 3;
  PeerLayers layers(merge);
  const std::vector<Pose2> alone = run(false, nullptr), refined = run(true, &layers);
  ASSERT_EQ(alone.size(), refined.size());
  for (std::size_t i = 0; i < alone.size(); ++i) {
    ASSERT_EQ(alone[i].x(), refined[i].x()) << i;
    ASSERT_EQ(alone[i].theta(), refined[i].theta()) << i;
  }
  const PeerLayer* layer = layers.find("b");
  ASSERT_NE(layer, nullptr);
  EXPECT_GE(layer->fit_used, 3);
  // Every match is a sample or a rejection of one kind.
  EXPECT_EQ(layer->tried, static_cast<int>(layer->samples.size()) + layer->weak_nothing + layer->weak_unobserved +
                              layer->weak_score + layer->rejected_ambiguous + layer->rejected_too_few);
  EXPECT_LE(layer->ambiguous_on_a_line, layer->rejected_ambiguous);
  // Compared along the route after the meeting, in b's map.
  double off_before = 0.0, off_after = 0.0;
  for (const Pose2& p : after) {
    const Pose2 at = b_frame_.inverse() * p;
    off_before = std::max(off_before, (off_relation * at).between(truth * at).translation_norm());
    off_after = std::max(off_after, (layer->peer_map_in_this_map * at).between(truth * at).translation_norm());
  }
  std::printf("layer relation: %.3f m off as merged, %.3f m after %d of %d matches (%d moves)\n", off_before,
              off_after, layer->fit_used, layer->tried, layer->moved);
  EXPECT_GT(off_before, 0.3);
  EXPECT_LT(off_after, 0.08);
  EXPECT_LT(std::abs(geometry::normalize_angle(layer->peer_map_in_this_map.theta() - truth.theta())), 0.005);
}

TEST(LayerRelation, TheFitIsTheRigidTransformAndLeavesOutliersOut) {
  const Pose2 truth(3.0, -2.0, 0.7);
  common::Random random(11);
  std::vector<RelationSample> exact, noisy;
  for (int i = 0; i < 40; ++i) {
    const Pose2 in_layer(20.0 * random.uniform() - 10.0, 20.0 * random.uniform() - 10.0, 6.0 * random.uniform() - 3.0);
    exact.push_back({i, truth * in_layer, in_layer});
    Pose2 seen = truth * in_layer * Pose2(random.gaussian(0.02), random.gaussian(0.02), random.gaussian(0.005));
    if (i % 5 == 0) seen = Pose2(1.0, -0.5, 0.0) * seen;  // a wrong match
    noisy.push_back({i, seen, in_layer});
  }
  Pose2 fit;
  int used = 0;
  ASSERT_TRUE(fit_relation(exact, 0.05, 0.01, &fit, &used));
  EXPECT_EQ(used, 40);
  EXPECT_NEAR(fit.x(), truth.x(), 1e-9);
  EXPECT_NEAR(fit.y(), truth.y(), 1e-9);
  EXPECT_NEAR(fit.theta(), truth.theta(), 1e-12);
  ASSERT_TRUE(fit_relation(noisy, 0.05, 0.01, &fit, &used));
  EXPECT_EQ(used, 32) << "the eight wrong matches left out";
  const Pose2 error = truth.between(fit);
  EXPECT_LT(error.translation_norm(), 0.02);
  EXPECT_LT(std::abs(error.theta()), 0.003);
  EXPECT_FALSE(fit_relation({}, 0.05, 0.01, &fit));
}

// merge.refine_line_samples: a match along a corridor lands anywhere along
// it, so its sample counts its heading and its position across the line.
// Samples slid along their lines by up to 0.8 m: counted across the lines
// the fit is the truth; taken whole it is not. Two corridors at right angles
// fix the relation with line samples alone; parallel ones leave the position
// along them where the fit started, and fix the rest.
TEST(LayerRelation, ALineSampleFixesItsHeadingAndItsPositionAcrossTheLine) {
  const Pose2 truth(3.0, -2.0, 0.7);
  common::Random random(3);
  const auto slid = [&](double line_rad, int i, bool whole_too) {
    const Pose2 in_layer(20.0 * random.uniform() - 10.0, 20.0 * random.uniform() - 10.0, 6.0 * random.uniform() - 3.0);
    const double along = 1.6 * random.uniform() - 0.8;
    RelationSample s{i, truth * in_layer,
                     Pose2(in_layer.x() + along * std::cos(line_rad), in_layer.y() + along * std::sin(line_rad),
                           in_layer.theta())};
    if (!whole_too) s.line_rad = line_rad;
    return s;
  };
  std::vector<RelationSample> mixed, taken_whole, crossed, parallel;
  for (int i = 0; i < 30; ++i) {
    const RelationSample line = slid(0.3, i, false);
    mixed.push_back(i % 3 == 0 ? RelationSample{i, line.in_this, truth.inverse() * line.in_this} : line);
    taken_whole.push_back(mixed.back());
    taken_whole.back().line_rad = std::numeric_limits<double>::quiet_NaN();
    crossed.push_back(slid(i % 2 ? 0.3 : 0.3 + M_PI / 2, i, false));
    parallel.push_back(slid(0.3, i, false));
  }
  Pose2 fit;
  int used = 0;
  ASSERT_TRUE(fit_relation(mixed, 0.05, 0.01, &fit, &used));
  EXPECT_EQ(used, 30);
  EXPECT_NEAR(fit.x(), truth.x(), 1e-6);
  EXPECT_NEAR(fit.y(), truth.y(), 1e-6);
  EXPECT_NEAR(fit.theta(), truth.theta(), 1e-9);
  ASSERT_TRUE(fit_relation(taken_whole, 0.05, 0.01, &fit, &used));
  EXPECT_GT(truth.between(fit).translation_norm(), 0.02) << "slid samples taken whole pull the fit along the line";
  ASSERT_TRUE(fit_relation(crossed, 0.05, 0.01, &fit, &used));
  EXPECT_EQ(used, 30);
  EXPECT_NEAR(fit.x(), truth.x(), 1e-6);
  EXPECT_NEAR(fit.y(), truth.y(), 1e-6);
  EXPECT_NEAR(fit.theta(), truth.theta(), 1e-9);
  ASSERT_TRUE(fit_relation(parallel, 0.05, 0.01, &fit, &used));
  ASSERT_TRUE(std::isfinite(fit.x()) && std::isfinite(fit.y()));
  EXPECT_NEAR(fit.theta(), truth.theta(), 1e-9);
  const Pose2 off = truth.between(fit);  // in the layer's frame, where the lines are
  EXPECT_NEAR(-std::sin(0.3) * off.x() + std::cos(0.3) * off.y(), 0.0, 1e-6) << "across the lines: fixed";
  // Given a start (the layer gives the meeting's relation) 0.25 m along the
  // lines, 0.1 m across them and 0.02 rad turned: the heading and the
  // position across are fitted, and along the lines it stays near where it
  // started (the turn moves it a little), not where the slid samples put it.
  const double along0 = 0.25, across0 = 0.1;
  const Pose2 start = truth * Pose2(along0 * std::cos(0.3) - across0 * std::sin(0.3),
                                    along0 * std::sin(0.3) + across0 * std::cos(0.3), 0.02);
  ASSERT_TRUE(fit_relation(parallel, 0.05, 0.01, &fit, &used, nullptr, &start));
  const Pose2 moved = truth.between(fit);
  EXPECT_NEAR(moved.theta(), 0.0, 1e-9);
  EXPECT_NEAR(-std::sin(0.3) * moved.x() + std::cos(0.3) * moved.y(), 0.0, 1e-6);
  EXPECT_NEAR(std::cos(0.3) * moved.x() + std::sin(0.3) * moved.y(), along0, 0.02);
}

TEST(LayerRelation, OnlyRivalsAlongOneLineAtTheSameHeadingMakeALine) {
  RelativePoseResult m;
  m.verdict = MatchVerdict::kAmbiguous;
  m.pose = Pose2(1.0, 2.0, 0.4);
  const auto rival = [&](double along, double dir, double turn, double share) {
    return RelativePoseResult::Contender{
        Pose2(1.0 + along * std::cos(dir), 2.0 + along * std::sin(dir), 0.4 + turn), share, 0.0, share > 0.9};
  };
  m.contenders = {rival(0.8, 0.5, 0.01, 0.97), rival(-0.6, 0.52, -0.02, 0.95), rival(0.5, 2.0, 0.0, 0.5)};
  double line = 0.0;
  ASSERT_TRUE(along_a_line(m, 0.1, 0.17, &line));  // the third does not compete (below max_ambiguity): not a rival
  EXPECT_NEAR(line, 0.51, 0.02);
  RelativePoseResult turned = m;
  turned.contenders[1] = rival(-0.6, 0.52, 0.3, 0.95);  // the corridor's far end seen turned: not a slide
  EXPECT_FALSE(along_a_line(turned, 0.1, 0.17, &line));
  RelativePoseResult corner = m;
  corner.contenders[1] = rival(0.7, 0.5 + M_PI / 2, 0.0, 0.95);  // two directions: a room, not a corridor
  EXPECT_FALSE(along_a_line(corner, 0.1, 0.17, &line));
  RelativePoseResult incomplete = m;
  incomplete.contenders_complete = false;
  EXPECT_FALSE(along_a_line(incomplete, 0.1, 0.17, &line));
  RelativePoseResult accepted = m;
  accepted.verdict = MatchVerdict::kAccepted;
  EXPECT_FALSE(along_a_line(accepted, 0.1, 0.17, &line));
  RelativePoseResult weak = m;
  weak.verdict = MatchVerdict::kWeak;
  EXPECT_FALSE(along_a_line(weak, 0.1, 0.17, &line));
}

// merge.refine_local_m: two maps bent apart (the relation turns by 0.02 rad
// over 40 m) are fitted place by place: each block's relation follows the
// bend where samples are, and takes the base relation where none are.
TEST(LayerRelation, TheFieldFollowsMapsThatBendApart) {
  const auto truth_at = [](double x) { return Pose2(1.0, 2.0, 0.3 + 0.0005 * x); };  // layer frame in this map, near x
  std::vector<RelationSample> samples;
  for (int i = 0; i <= 80; ++i) {
    const double x = 0.5 * i;  // along a 40 m corridor of this map, y = 0
    const Pose2 in_this(x, 0.0, 0.1 * i);
    samples.push_back({i, in_this, truth_at(x).inverse() * in_this});
  }
  const std::vector<char> kept(samples.size(), 1);
  Pose2 global;
  ASSERT_TRUE(fit_relation(samples, 0.05, 0.01, &global));
  const RelationField field = fit_field(samples, kept, global, 2.0, 1.0, 0.05, 0.01, -5.0, -20.0, 45.0, 20.0);
  ASSERT_FALSE(field.blocks.empty());
  double worst_field = 0.0, worst_global = 0.0;
  for (const RelationSample& sample : samples) {
    const Pose2 p = sample.in_this;
    worst_field = std::max(worst_field, (field.at(p.x(), p.y()) * sample.in_layer).between(p).translation_norm());
    worst_global = std::max(worst_global, (global * sample.in_layer).between(p).translation_norm());
  }
  std::printf("a bent pair of maps: the global fit up to %.3f m off at the samples, the field %.3f m\n", worst_global,
              worst_field);
  EXPECT_GT(worst_global, 0.05);
  EXPECT_LT(worst_field, 0.35 * worst_global);  // 0.162 and 0.049: the one-sided ends of the corridor bias it
  // Far from every sample (15 m off the corridor): the base it was given (here the global fit).
  const Pose2& far = field.at(20.0, 15.5);
  EXPECT_NEAR(far.x(), global.x(), 1e-6);
  EXPECT_NEAR(far.theta(), global.theta(), 1e-6);
  // Outside the blocks: the fallback.
  EXPECT_EQ(field.at(500.0, 0.0).x(), global.x());
}

// fit_field looks only at the samples in the squares around a block: every
// sample within reach (3 widths) of a block's centre still counts, and the
// left-out ones none. A block's weight is its samples' summed Gaussian, here
// summed over every sample in their order, as the fit sums them: equal to
// the bit. Samples over a 120 x 80 m run, some left out, many of them on the
// squares' edges (multiples of the 6 m reach) and at the reach itself.
TEST(LayerRelation, TheFieldsBlocksSeeEverySampleWithinReachAndNoOther) {
  common::Random random(5);
  const double local_m = 2.0, reach = 3.0 * local_m;
  std::vector<RelationSample> samples;
  std::vector<char> kept;
  for (int i = 0; i < 3000; ++i) {
    double x = 120.0 * random.uniform() - 40.0, y = 80.0 * random.uniform() - 30.0;
    if (i % 3 == 0) x = reach * std::round(x / reach);  // on a square's edge
    if (i % 7 == 0) x = (std::floor(x) + 0.5) + reach, y = std::floor(y) + 0.5;  // at the reach of a block's centre
    const Pose2 in_this(x, y, 6.0 * random.uniform() - 3.0);
    samples.push_back({i, in_this, Pose2(1.0, -2.0, 0.2).inverse() * in_this});
    kept.push_back(i % 11 != 0);
  }
  const Pose2 base(1.0, -2.0, 0.2);
  const RelationField field = fit_field(samples, kept, base, local_m, 1.0, 0.05, 0.01, -45.0, -35.0, 85.0, 55.0);
  ASSERT_EQ(field.blocks.size(), static_cast<std::size_t>(131 * 91));
  int with_samples = 0, at_reach = 0;
  for (int by = 0; by < field.height; ++by) {
    for (int bx = 0; bx < field.width; ++bx) {
      const double cx = (field.min_bx + bx + 0.5), cy = (field.min_by + by + 0.5);
      double total = 0.0;
      for (std::size_t i = 0; i < samples.size(); ++i) {
        const double dx = samples[i].in_this.x() - cx, dy = samples[i].in_this.y() - cy;
        const double d2 = dx * dx + dy * dy;
        if (!kept[i] || d2 > 9.0 * local_m * local_m) continue;
        total += std::exp(-0.5 * d2 / (local_m * local_m));
        at_reach += d2 == 9.0 * local_m * local_m;
      }
      const std::size_t k = static_cast<std::size_t>(by) * field.width + bx;
      ASSERT_EQ(field.weights[k], static_cast<float>(total)) << "block at " << cx << ", " << cy;
      with_samples += total > 0.0;
    }
  }
  EXPECT_GT(with_samples, 9000);
  EXPECT_GT(at_reach, 100) << "samples exactly at the reach were tried";
}

// A field whose every block is one relation merges as that rigid relation does.
TEST_F(TwoAgents, AFieldOfOneRelationMergesAsTheRigidOne) {
  const Pose2 relation = b_frame_;
  RelationField field;
  field.min_bx = -10, field.min_by = -10, field.width = 60, field.height = 50;
  field.blocks.assign(static_cast<std::size_t>(field.width) * field.height, relation);
  field.fallback = relation;
  TbmGrid rigid = copy_map(map_a_), placed = copy_map(map_a_);
  const MergeStats a = merge_maps(&rigid, map_b_, relation, MergeConfig());
  const MergeStats b = merge_maps(&placed, map_b_, field, MergeConfig());
  EXPECT_EQ(a.cells_combined, b.cells_combined);
  EXPECT_EQ(a.cells_added, b.cells_added);
  EXPECT_EQ(cells_differing(rigid, placed), 0);
}

// IoU of the flagged cells with a box displaced by (sx, sy) cells: where it
// was and where it went.
double displaced_iou(const CellRegions& flagged, const map::CellBounds& box, int sx, int sy) {
  CellRegions truth;
  truth.boxes = {box, {box.min_x + sx, box.min_y + sy, box.max_x + sx, box.max_y + sy}};
  std::size_t inter = 0, uni = 0;
  for (int y = box.min_y - 200; y <= box.max_y + 200; ++y) {
    for (int x = box.min_x - 200; x <= box.max_x + 200; ++x) {
      const bool f = flagged.contains(x, y), t = truth.contains(x, y);
      inter += f && t;
      uni += f || t;
    }
  }
  return uni ? static_cast<double>(inter) / uni : 0.0;
}

TEST_F(TwoAgents, DisplacedRegionIsDetectedAndExcluded) {
  const map::CellBounds box{static_cast<int>(4.0 / 0.05), static_cast<int>(11.0 / 0.05), static_cast<int>(10.0 / 0.05),
                            static_cast<int>(16.0 / 0.05)};
  const int shift = static_cast<int>(0.6 / 0.05);
  TbmGrid wrong = copy_map(map_a_);
  for (int y = box.min_y; y <= box.max_y; ++y) {
    for (int x = box.min_x; x <= box.max_x; ++x) wrong.mutable_at(x, y) = map::TbmCell();
  }
  for (int y = box.min_y; y <= box.max_y; ++y) {
    for (int x = box.min_x; x <= box.max_x; ++x) wrong.mutable_at(x + shift, y) = map_a_.at(x, y);
  }
  const ConflictReport report = detect_conflicts(map_a_, wrong, ConflictConfig());
  ASSERT_FALSE(report.regions.empty()) << report.matches << " matches, " << report.consistent << " consistent";
  // The regions of ORB's clusters come first and are those found without the walls' search.
  ConflictConfig clusters_only;
  clusters_only.seed_min_walls = 0;
  const ConflictReport orb = detect_conflicts(map_a_, wrong, clusters_only);
  ASSERT_EQ(orb.regions.size() + report.seeded_regions, report.regions.size());
  for (std::size_t i = 0; i < orb.regions.size(); ++i) {
    EXPECT_FALSE(report.regions[i].from_walls);
    EXPECT_EQ(report.regions[i].cells.min_x, orb.regions[i].cells.min_x);
    EXPECT_EQ(report.regions[i].cells.max_y, orb.regions[i].cells.max_y);
  }
  EXPECT_EQ(orb.cluster_flagged_share, orb.flagged_share);
  const CellRegions flagged = report.cells();
  EXPECT_GE(displaced_iou(flagged, box, shift, 0), 0.5) << report.regions.size() << " regions";
  EXPECT_NEAR(report.regions[0].offset_x_m, 0.6, 0.1);
  // The merge leaves the wrong map's region out.
  TbmGrid merged = copy_map(map_a_);
  const MergeStats stats = merge_maps(&merged, wrong, Pose2(), MergeConfig(), flagged);
  EXPECT_GT(stats.cells_excluded, 1000u);
  // A clean copy: nothing (or almost) flagged.
  const ConflictReport clean = detect_conflicts(map_a_, copy_map(map_a_), ConflictConfig());
  EXPECT_LT(clean.flagged_share, 0.02);
  // A copy 0.1 m off, as a merge's relation a little wrong leaves it: still
  // clean (its walls are in place within the matches' tolerance).
  TbmGrid off(0.05);
  const map::CellBounds all = map_a_.bounds();
  for (int y = all.min_y; y <= all.max_y; ++y) {
    for (int x = all.min_x; x <= all.max_x; ++x) {
      if (map_a_.at(x, y).known()) off.mutable_at(x + 2, y - 1) = map_a_.at(x, y);
    }
  }
  const ConflictReport slightly_off = detect_conflicts(map_a_, off, ConflictConfig());
  EXPECT_LT(slightly_off.flagged_share, 0.02) << slightly_off.regions.size() << " regions";
  ConflictConfig one_cell;
  one_cell.consistent_tolerance_m = 0.05;
  one_cell.min_offset_m = 0.3;
  // ... where a wall in place only within a cell flagged the slide of a chance offset (4.7 %).
  EXPECT_GT(detect_conflicts(map_a_, off, one_cell).flagged_share, 0.02);
}

// Regions found from the walls alone (ORB's clusters switched off): b's
// walls that contradict what a observed are searched for the offset that
// puts them on a's walls where b holds none.
TEST_F(TwoAgents, DisplacedRegionIsFoundByTheWallsThatContradictTheMap) {
  ConflictConfig walls_only;
  walls_only.min_cluster_matches = 1000000;  // no cluster of ORB matches is ever this large
  walls_only.seed_min_walls = 20;
  const map::CellBounds box{static_cast<int>(4.0 / 0.05), static_cast<int>(11.0 / 0.05), static_cast<int>(10.0 / 0.05),
                            static_cast<int>(16.0 / 0.05)};
  const int sx = static_cast<int>(0.5 / 0.05), sy = static_cast<int>(-0.4 / 0.05);
  TbmGrid wrong = copy_map(map_a_);
  for (int y = box.min_y; y <= box.max_y; ++y) {
    for (int x = box.min_x; x <= box.max_x; ++x) wrong.mutable_at(x, y) = map::TbmCell();
  }
  for (int y = box.min_y; y <= box.max_y; ++y) {
    for (int x = box.min_x; x <= box.max_x; ++x) wrong.mutable_at(x + sx, y + sy) = map_a_.at(x, y);
  }
  ConflictConfig off = walls_only;
  off.seed_min_walls = 0;
  ASSERT_TRUE(detect_conflicts(map_a_, wrong, off).regions.empty()) << "ORB's clusters are off";
  const ConflictReport report = detect_conflicts(map_a_, wrong, walls_only);
  ASSERT_FALSE(report.regions.empty()) << report.seeds << " blocks searched";
  EXPECT_EQ(report.seeded_regions, static_cast<int>(report.regions.size()));
  const CellRegions flagged = report.cells();
  EXPECT_GE(displaced_iou(flagged, box, sx, sy), 0.5) << report.regions.size() << " regions";
  for (const ConflictRegion& r : report.regions) {  // the offset itself, within less than a cell
    EXPECT_NEAR(r.offset_x_m, 0.5, 0.03);
    EXPECT_NEAR(r.offset_y_m, -0.4, 0.03);
  }
  // A place verification refuses on ORB's clusters' share only: none here.
  EXPECT_GT(report.flagged_share, 0.02);
  EXPECT_EQ(report.cluster_flagged_share, 0.0);
  // New content is not displaced content: a wall 2 m long where a saw free
  // space (a door closed, a cupboard moved in) contradicts a, and no offset
  // puts it where a holds a wall that b lacks.
  TbmGrid closed = copy_map(map_a_);
  int contradicting = 0;
  map::TbmCell wall;
  map::Masses solid;
  solid.occupied = 0.9, solid.empty = 0.0, solid.unknown = 0.1;
  wall.set(solid);
  for (int y = static_cast<int>(4.0 / 0.05); y < static_cast<int>(6.0 / 0.05); ++y) {  // across a's route at x = 12
    for (int x = 240; x <= 241; ++x) {  // two cells thick at x = 12 m
      contradicting += map_a_.at(x, y).known() && map_a_.at(x, y).probability() < 0.35;
      closed.mutable_at(x, y) = wall;
    }
  }
  ASSERT_GE(contradicting, 2 * walls_only.seed_min_walls) << "the new wall stands where a saw free space";
  const ConflictReport new_wall = detect_conflicts(map_a_, closed, walls_only);
  EXPECT_TRUE(new_wall.regions.empty()) << new_wall.seeds << " blocks searched";
  // Clean copies: in place, and 0.1 m off as a merge's relation leaves them.
  EXPECT_LT(detect_conflicts(map_a_, copy_map(map_a_), walls_only).flagged_share, 0.02);
  TbmGrid slightly(0.05);
  const map::CellBounds all = map_a_.bounds();
  for (int y = all.min_y; y <= all.max_y; ++y) {
    for (int x = all.min_x; x <= all.max_x; ++x) {
      if (map_a_.at(x, y).known()) slightly.mutable_at(x + 2, y - 1) = map_a_.at(x, y);
    }
  }
  EXPECT_LT(detect_conflicts(map_a_, slightly, walls_only).flagged_share, 0.02);
}

// Place recognition: B has driven A's loop too, an hour later (its own
// noise, its own map frame). The place each describes on the loop, in its
// own map frame and a metre apart, gives B's map frame in A's from the
// descriptors alone (no prior), and verified by the relative pose search
// around where it puts B, the same.
TEST_F(TwoAgents, PlacesOfTheSameLoopGiveThePeersMapFrame) {
  const PlaceConfig config;
  common::Random random(5);
  for (const Pose2& p : route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 15, 0}, {5, 15, 0}, {5, 5, 0}, {9, 5, 0}}, 0.4)) {
    map::add_scan(&map_b_, scan(p, &random), b_frame_.inverse() * p, map::ScanUpdateConfig());
  }
  // On the west corridor (x = 5), which only the loop passes; near the
  // cross corridor B's own loop adds walls A never saw (9 of 23 agree there).
  const Pose2 a_here(5.0, 11.0, M_PI / 2), b_here = b_frame_.inverse() * Pose2(5.0, 12.0, M_PI / 2);
  const PlaceDescriptor own = describe_place(map_a_, a_here, config);
  const PlaceDescriptor peer = describe_place(map_b_, b_here, config);
  ASSERT_GE(own.keypoints.size(), static_cast<std::size_t>(config.min_keypoints));
  ASSERT_EQ(own.keypoints.size(), own.descriptors.size());
  EXPECT_LE(own.keypoints.size(), static_cast<std::size_t>(config.orb_features));
  EXPECT_LT(own.encoded_bytes(), 8000u) << "a few kB a place";
  const PlaceMatch m = match_places(own, peer, config);
  ASSERT_TRUE(m.candidate(config)) << m.inliers << " of " << m.matches << " matches agree";
  EXPECT_LT(m.rms_m, config.inlier_tolerance_m);
  // Compared where B was (a frame's origin is metres away: a turn moves it).
  expect_near(b_frame_ * b_here, m.peer_map_in_this_map * b_here, 0.3, 2.0);
  EXPECT_TRUE(relations_within(m.peer_map_in_this_map, b_frame_, b_here, config.agree_m, config.agree_rad));
  EXPECT_FALSE(relations_within(Pose2(0.7, 0.0, 0.0) * m.peer_map_in_this_map, b_frame_, b_here, config.agree_m,
                                config.agree_rad));
  // The verification: B's scan at its place, searched around where the candidate puts it.
  random = common::Random(11);
  const geometry::LaserScan at_place = scan(b_frame_ * b_here, &random);
  const Alignment a = align_peer(map_a_, m.peer_map_in_this_map * b_here, {"b", &map_b_, &at_place, b_here}, FlockConfig());
  ASSERT_TRUE(a.accepted) << a.reason;
  expect_near(b_frame_ * b_here, a.peer_map_in_this_map * b_here, 0.1, 1.0);
  EXPECT_TRUE(relations_within(a.peer_map_in_this_map, m.peer_map_in_this_map, b_here, config.agree_m, config.agree_rad));
  // The same place matched with itself: the identity, every match agreeing
  // (the best max_matches of them enter the transform search).
  const PlaceMatch self = match_places(own, own, config);
  EXPECT_EQ(self.inliers, std::min(self.matches, config.max_matches));
  EXPECT_GT(self.matches, static_cast<int>(own.keypoints.size()) * 9 / 10);
  expect_near(Pose2(), self.peer_map_in_this_map, 1e-6, 1e-6);
}

// What a place sends is what it compares: describe_place rounds each
// keypoint to the centimetre offsets from its pose that travel; offsets
// beyond 16 bits, or an odd count of them, are refused.
TEST_F(TwoAgents, APlacesKeypointsAreWhatTravels) {
  const PlaceConfig config;
  const Pose2 here(5.0, 11.0, M_PI / 2);
  const PlaceDescriptor place = describe_place(map_a_, here, config);
  ASSERT_FALSE(place.keypoints.empty());
  const std::vector<std::int16_t> cm = keypoint_offsets_cm(place);
  ASSERT_EQ(cm.size(), 2 * place.keypoints.size());
  const std::vector<geometry::Point2> back = keypoints_from_offsets(place.pose, cm);
  for (std::size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].x, place.keypoints[i].x) << i;  // bit for bit: the same expression on both sides
    EXPECT_EQ(back[i].y, place.keypoints[i].y) << i;
    EXPECT_LE(std::abs(place.keypoints[i].x - here.x()), config.radius_m + 0.1);
  }
  PlaceDescriptor far = place;
  far.keypoints[0].x += 400.0;
  EXPECT_THROW(keypoint_offsets_cm(far), std::invalid_argument);
  EXPECT_THROW(keypoints_from_offsets(here, {1, 2, 3}), std::invalid_argument);
}

// The judgement of a verification, and what the two recognizers tell each
// other: A's first verified place waits; told to B, it confirms B's own
// verification of another pair of places 12 m on, at the same relation seen
// from B, so B merges. A search that lands away from the candidate, or
// whose maps disagree, is refused whatever its score.
TEST(PlaceRecognizer, AVerificationToldToThePeerConfirmsItsOwn) {
  const PlaceConfig config;
  PlaceRecognizer a("a", config), b("b", config);
  const Pose2 b_in_a(3.0, -2.0, 1.0);  // b's map frame in a's
  const auto found = [](const Pose2& relation, double flagged) {
    Alignment x;
    x.accepted = true;
    x.reason = "merged";
    x.peer_map_in_this_map = relation;
    x.conflicts.flagged_share = flagged;
    x.conflicts.cluster_flagged_share = flagged;  // flagged by ORB's clusters
    return x;
  };
  PlaceRecognizer::Candidate k{"b", 7, 2, PlaceMatch(), Pose2(1, 1, 0)};
  k.match.inliers = 20;
  k.match.peer_map_in_this_map = Pose2(0.1, 0.0, 0.01) * b_in_a;
  const PlaceRecognizer::Verdict first = a.judge(k, found(b_in_a, 0.0), k.peer_place_pose, Pose2(4, 5, 0));
  EXPECT_FALSE(first.alignment.accepted);
  ASSERT_TRUE(first.to_confirm);
  ASSERT_TRUE(first.verified.has_value());
  EXPECT_EQ(a.earlier("b").size(), 1u);
  b.told("a", *first.verified);
  const std::vector<VerifiedPlace> seen = b.earlier("a");
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].own_place, 7);   // b's place
  EXPECT_EQ(seen[0].peer_place, 2);  // a's
  expect_near(b_in_a.inverse(), seen[0].relation, 1e-9, 1e-9);
  // b verifies a's place 12 m from a's first: confirmed by what a told it.
  const Pose2 a_place(16, 5, 0);
  PlaceRecognizer::Candidate back{"a", 3, 9, PlaceMatch(), a_place};
  back.match.peer_map_in_this_map = b_in_a.inverse();
  const PlaceRecognizer::Verdict second = b.judge(back, found(b_in_a.inverse(), 0.0), a_place, Pose2());
  EXPECT_TRUE(second.alignment.accepted) << second.alignment.reason;
  EXPECT_NE(second.alignment.reason.find("confirmed by a#2 -> b#7"), std::string::npos) << second.alignment.reason;
  EXPECT_EQ(b.counts().merges, 1);
  // Refused: the search 1 m from the candidate; the maps flagged 5 %.
  PlaceRecognizer c("c", config);
  const PlaceRecognizer::Verdict away = c.judge(back, found(Pose2(1.0, 0, 0) * b_in_a.inverse(), 0.0), a_place, Pose2());
  EXPECT_EQ(away.refused, "disagrees with the place match");
  EXPECT_FALSE(away.alignment.accepted);
  const PlaceRecognizer::Verdict flagged = c.judge(back, found(b_in_a.inverse(), 0.05), a_place, Pose2());
  EXPECT_EQ(flagged.refused, "conflicting");
  EXPECT_TRUE(c.earlier("a").empty()) << "a refused verification is not kept";
  // ... but not 5 % found by contradicting walls alone (where either map bends): kept, to confirm.
  Alignment local = found(b_in_a.inverse(), 0.05);
  local.conflicts.cluster_flagged_share = 0.0;
  const PlaceRecognizer::Verdict bent = c.judge(back, local, a_place, Pose2());
  EXPECT_TRUE(bent.refused.empty()) << bent.refused;
  EXPECT_TRUE(bent.to_confirm);
}

// The node compares a few pairs of places at a time (its SLAM thread takes
// the same lock): in chunks, the recognizer makes the same comparisons in
// the same order, the same candidates and the same verification as in one
// go; and the budget of a minute binds either way.
TEST_F(TwoAgents, ComparisonsInChunksAreTheComparisonsInOneGo) {
  PlaceConfig config;
  PlaceRecognizer whole("a", config), chunked("a", config), peer("b", config);
  geometry::StampNs stamp = 0;
  for (const Pose2& p : route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 15, 0}, {5, 15, 0}, {5, 5, 0}}, 0.5)) {
    whole.observe(map_a_, ++stamp, p);
    chunked.observe(map_a_, stamp, p);
  }
  // The peer drives A's loop too, in its own frame.
  for (const Pose2& p : route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 15, 0}, {5, 15, 0}, {5, 5, 0}}, 0.5)) {
    peer.observe(map_a_, ++stamp, Pose2(2.0, 1.0, 0.3) * p);
  }
  ASSERT_GT(whole.own().size(), 5u);
  ASSERT_GT(peer.own().size(), 5u);
  for (const PlaceDescriptor& d : peer.own()) {
    PlaceDescriptor moved = d;  // the peer's map: A's walls seen from 2 m, 1 m, 0.3 rad away
    moved.agent = "b";
    for (geometry::Point2& k : moved.keypoints) {
      const Pose2 q = Pose2(2.0, 1.0, 0.3).inverse() * Pose2(k.x, k.y, 0.0);
      k = {q.x(), q.y()};
    }
    moved.pose = Pose2(2.0, 1.0, 0.3).inverse() * d.pose;
    whole.hear(moved, 1.0);
    chunked.hear(moved, 1.0);
  }
  const auto never = [](const std::string&) { return false; };
  EXPECT_FALSE(whole.compare(1.0, never));
  int calls = 0;
  while (chunked.compare(1.0, never, 3)) ++calls;
  EXPECT_GT(calls, 10);
  EXPECT_EQ(chunked.counts().comparisons, whole.counts().comparisons);
  EXPECT_EQ(chunked.counts().candidates, whole.counts().candidates);
  EXPECT_GT(whole.counts().candidates, 0);
  const auto k1 = whole.next_verification(1.0, never), k2 = chunked.next_verification(1.0, never);
  ASSERT_TRUE(k1 && k2);
  EXPECT_EQ(k1->own_place, k2->own_place);
  EXPECT_EQ(k1->peer_place, k2->peer_place);
  EXPECT_EQ(k1->match.inliers, k2->match.inliers);
  // A budget of 7 a minute: 7 now in either way, the rest the next minute.
  config.max_comparisons_per_min = 7;
  PlaceRecognizer tight("a", config), tight_chunked("a", config);
  for (const Pose2& p : route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 15, 0}, {5, 15, 0}, {5, 5, 0}}, 0.5)) {
    tight.observe(map_a_, ++stamp, p);
    tight_chunked.observe(map_a_, stamp, p);
  }
  ASSERT_GT(tight.own().size(), 7u);
  PlaceDescriptor heard = peer.own().front();
  heard.agent = "b";
  tight.hear(heard, 1.0);
  tight_chunked.hear(heard, 1.0);
  tight.compare(1.0, never);
  while (tight_chunked.compare(1.0, never, 2)) {
  }
  EXPECT_EQ(tight.counts().comparisons, 7);
  EXPECT_EQ(tight_chunked.counts().comparisons, 7);
}

// A verified place merges when a second, independent one bears out the same
// relation: another own place, a peer place 8 m away, within 2 m / 0.1 rad
// at both peer places; the ghost of a corridor turned 180° does not.
TEST(Places, ASecondIndependentPlaceConfirmsAVerifiedOne) {
  const PlaceConfig config;
  const Pose2 relation(3.0, -2.0, 1.0);
  const std::vector<VerifiedPlace> earlier{{4, 10, Pose2(0, 0, 0), relation, Pose2()}};
  const auto now = [&](int own, const Pose2& at, const Pose2& r) { return VerifiedPlace{own, 20, at, r, Pose2()}; };
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(12, 0, 0), relation), config), 0);
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(12, 0, 0), Pose2(0.5, 0.0, 0.05) * relation), config), 0)
      << "the two maps' drift between the places";
  EXPECT_EQ(confirmed_by(earlier, now(4, Pose2(12, 0, 0), relation), config), -1) << "the same own place";
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(5, 0, 0), relation), config), -1) << "places 5 m apart: one region";
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(12, 0, 0), Pose2(2.5, 0.0, 0.0) * relation), config), -1);
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(12, 0, 0), Pose2(0, 0, 0.2) * relation), config), -1);
  const Pose2 turned = relation * Pose2(12, 0, M_PI);  // maps place (12, 0) onto where the truth puts (0, 0), turned
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(12, 0, 0), turned), config), -1);
  // Turned 0.09 rad about the earlier place: the same there, 2.7 m off at a place 30 m away.
  const Pose2 pivoted = relation * Pose2(0, 0, 0.09);
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(30, 0, 0), pivoted), config), -1);
  EXPECT_EQ(confirmed_by(earlier, now(5, Pose2(8, 0, 0), pivoted), config), 0) << "0.7 m off at 8 m";
  EXPECT_EQ(confirmed_by({}, now(5, Pose2(12, 0, 0), relation), config), -1);
}

// A place of another building (the hall) is no candidate for any place of
// A's office, and a place with too little on its walls is not described.
TEST_F(TwoAgents, APlaceOfAnotherBuildingIsNoCandidate) {
  const PlaceConfig config;
  const sim::World hall = sim::World::load(flock_slam::testing::source_dir() + "/bags/worlds/hall.yaml");
  common::Random random(3);
  TbmGrid hall_map(0.05);
  for (const Pose2& p : route({{6, 6, 0}, {14, 6, 0}, {14, 12, 0}, {6, 12, 0}}, 0.4)) {
    map::add_scan(&hall_map, flock_slam::testing::simulated_scan(hall, lidar_, p, &random), p, map::ScanUpdateConfig());
  }
  const PlaceDescriptor stranger = describe_place(hall_map, Pose2(10, 9, 0), config);
  ASSERT_FALSE(stranger.keypoints.empty());
  int compared = 0;
  for (const Pose2& p : route({{9, 5, 0}, {14.7, 5, 0}, {14.7, 15, 0}, {5, 15, 0}, {5, 5, 0}}, 2.0)) {
    const PlaceDescriptor own = describe_place(map_a_, p, config);
    if (own.keypoints.empty()) continue;
    ++compared;
    const PlaceMatch m = match_places(own, stranger, config);
    EXPECT_FALSE(m.candidate(config)) << "at " << p << ": " << m.inliers << " of " << m.matches << " agree";
  }
  EXPECT_GT(compared, 10);
  EXPECT_TRUE(describe_place(map_a_, Pose2(100, 100, 0), config).keypoints.empty()) << "nothing mapped there";
}

}  // namespace
}  // namespace flock_slam::flock
