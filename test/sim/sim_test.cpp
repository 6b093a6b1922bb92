#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <optional>

#include "../test_util.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/sim/perturbation.h"
#include "flock_slam/sim/scenario.h"
#include "flock_slam/sim/simulator.h"
#include "flock_slam/sim/world.h"

namespace flock_slam::sim {
namespace {

using flock_slam::testing::temp_dir;
using flock_slam::testing::write_file;
using geometry::Pose2;

// A 10 m x 10 m room (0.05 m pixels) whose border pixels are walls, so its
// free interior is [0.05, 9.95]^2.
io::MapImage box_image() { return flock_slam::testing::walled_rectangle(200, 200); }

// Distance from p along angle to the boundary of [lo, hi]^2, from inside.
double distance_to_box(double px, double py, double angle, double lo, double hi) {
  const double dx = std::cos(angle), dy = std::sin(angle);
  double t = std::numeric_limits<double>::infinity();
  if (dx > 1e-12) t = std::min(t, (hi - px) / dx);
  if (dx < -1e-12) t = std::min(t, (lo - px) / dx);
  if (dy > 1e-12) t = std::min(t, (hi - py) / dy);
  if (dy < -1e-12) t = std::min(t, (lo - py) / dy);
  return t;
}

std::string write_box_world(const std::string& dir) {
  io::write_map_image(dir + "/box.yaml", dir + "/box.pgm", box_image());
  return dir + "/box.yaml";
}

TEST(World, RaysStopAtTheFirstWall) {
  const World world(box_image());
  EXPECT_NEAR(world.cast_ray({5.0, 5.0}, 0.0, 30.0), 4.95, 1e-9);
  EXPECT_NEAR(world.cast_ray({5.0, 5.0}, M_PI, 30.0), 4.95, 1e-9);
  EXPECT_NEAR(world.cast_ray({2.0, 3.0}, -M_PI / 2, 30.0), 2.95, 1e-9);
  EXPECT_NEAR(world.cast_ray({5.0, 5.0}, M_PI / 4, 30.0), 4.95 * std::sqrt(2.0), 1e-9);
  EXPECT_TRUE(std::isinf(world.cast_ray({5.0, 5.0}, 0.0, 4.0)));
  EXPECT_TRUE(world.is_wall({0.01, 5.0}));
  EXPECT_FALSE(world.is_wall({5.0, 5.0}));
  EXPECT_TRUE(world.line_of_sight({1.0, 1.0}, {9.0, 9.0}));
  EXPECT_FALSE(world.line_of_sight({1.0, 1.0}, {11.0, 1.0}));
}

TEST(SimulateScan, RangesMatchTheWorldWithinTheNoise) {
  const World world(box_image());
  LidarConfig lidar;
  lidar.beams = 1040;
  lidar.noise_std_m = 0.01;
  lidar.no_return_probability = 0.0;
  lidar.range_max_m = 30.0;
  const Pose2 laser(3.3, 6.1, 0.7);
  Random random(3);
  const std::vector<float> ranges = simulate_scan(world, lidar, laser, &random);
  ASSERT_EQ(ranges.size(), 1040u);
  double sum_error = 0.0, sum_sq = 0.0;
  for (int i = 0; i < lidar.beams; ++i) {
    const double angle = laser.theta() + lidar.angle_min_rad() + i * lidar.angle_increment_rad();
    const double expected = distance_to_box(laser.x(), laser.y(), angle, 0.05, 9.95);
    const double error = ranges[i] - expected;
    EXPECT_LT(std::abs(error), 6 * lidar.noise_std_m + lidar.quantum_m) << "beam " << i;
    sum_error += error;
    sum_sq += error * error;
  }
  // The noise is unbiased and has the configured spread.
  EXPECT_NEAR(sum_error / lidar.beams, 0.0, 0.002);
  EXPECT_NEAR(std::sqrt(sum_sq / lidar.beams), lidar.noise_std_m, 0.002);
}

TEST(SimulateScan, NoReturnsAtTheConfiguredRateAndBeyondMaxRange) {
  const World world(box_image());
  LidarConfig lidar;
  lidar.beams = 2000;
  lidar.no_return_probability = 0.1;
  Random random(11);
  const std::vector<float> ranges = simulate_scan(world, lidar, Pose2(5, 5, 0), &random);
  const auto dropped = std::count_if(ranges.begin(), ranges.end(), [](float r) { return std::isinf(r); });
  EXPECT_NEAR(static_cast<double>(dropped) / ranges.size(), 0.1, 0.03);
  lidar.no_return_probability = 0.0;
  lidar.range_max_m = 4.0;  // every wall is farther than 4.9 m
  const std::vector<float> short_range = simulate_scan(world, lidar, Pose2(5, 5, 0), &random);
  for (float r : short_range) EXPECT_TRUE(std::isinf(r));
}

// Records everything the simulator emits, folded into a hash.
class HashSink : public SimulationSink {
 public:
  void on_scan(const RobotConfig& robot, geometry::StampNs stamp, const std::vector<float>& ranges) override {
    mix(robot.name, stamp);
    for (float r : ranges) mix_value(r);
    ++scans;
  }
  void on_odometry(const RobotConfig& robot, geometry::StampNs stamp, const Pose2& pose,
                   const Velocity&) override {
    mix(robot.name, stamp);
    mix_value(pose.x());
    mix_value(pose.y());
    mix_value(pose.theta());
    last_odom = pose;
  }
  void on_ground_truth(const RobotConfig& robot, geometry::StampNs stamp, const Pose2& pose,
                       const Velocity&) override {
    mix(robot.name, stamp);
    mix_value(pose.x());
    last_truth = pose;
  }
  std::size_t hash = 1469598103934665603ULL;
  int scans = 0;
  Pose2 last_odom, last_truth;

 private:
  void mix(const std::string& name, geometry::StampNs stamp) {
    hash = hash * 1099511628211ULL ^ std::hash<std::string>()(name);
    hash = hash * 1099511628211ULL ^ static_cast<std::size_t>(stamp);
  }
  template <typename T>
  void mix_value(T value) {
    hash = hash * 1099511628211ULL ^ std::hash<T>()(value);
  }
};

std::string scenario_yaml(const std::string& world, const std::string& robots, const std::string& extra = "") {
  return "world: " + world + "\nseed: 5\nduration_s: 90\nlidar: {beams: 90, rate_hz: 10}\n" +
         "odometry: {scale_error: 0.02, heading_bias_rad_per_m: 0.01, translation_noise_m_per_sqrt_m: 0.01}\n" +
         extra + "robots:\n" + robots;
}

const char* kOneRobot =
    "  - {name: r1, start: [2, 2, 0], route: [[8, 2], [8, 8, 1.0], [2, 8], [2, 2]]}\n";

TEST(Simulate, SameSeedSameDataOtherSeedOtherData) {
  const std::string dir = temp_dir();
  const std::string world_path = write_box_world(dir);
  write_file(dir + "/s.yaml", scenario_yaml(world_path, kOneRobot));
  Scenario scenario = load_scenario(dir + "/s.yaml");
  const World world = World::load(scenario.world_yaml);
  HashSink a, b, c;
  const SimulationResult ra = simulate(scenario, world, &a);
  simulate(scenario, world, &b);
  scenario.seed = 6;
  simulate(scenario, world, &c);
  EXPECT_EQ(a.hash, b.hash);
  EXPECT_NE(a.hash, c.hash);
  EXPECT_GT(a.scans, 100);
  // The route is a closed 24 m square: the robot ends where it started,
  // while its odometry has drifted by the configured scale and heading errors.
  ASSERT_EQ(ra.robots.size(), 1u);
  EXPECT_NEAR(ra.robots[0].distance_m, 24.0, 0.5);
  EXPECT_NEAR(a.last_truth.x(), 2.0, 0.05);
  EXPECT_NEAR(a.last_truth.y(), 2.0, 0.05);
  const double odom_end_error = std::hypot(a.last_odom.x(), a.last_odom.y());
  EXPECT_GT(odom_end_error, 0.1);
  EXPECT_LT(odom_end_error, 5.0);
  EXPECT_EQ(ra.robots[0].ground_truth.size(), static_cast<std::size_t>(a.scans));
}

TEST(Simulate, OdometryWithoutErrorsFollowsTheTruth) {
  const std::string dir = temp_dir();
  write_file(dir + "/s.yaml", "world: " + write_box_world(dir) +
                                  "\nrobots:\n  - {name: r1, start: [2, 2, 90], route: [[2, 8], [8, 8]]}\n");
  const Scenario scenario = load_scenario(dir + "/s.yaml");
  HashSink sink;
  const SimulationResult result = simulate(scenario, World::load(scenario.world_yaml), &sink);
  const auto& truth = result.robots[0].ground_truth;
  const auto& odom = result.robots[0].odometry;
  ASSERT_EQ(truth.size(), odom.size());
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const Pose2 in_odom = Pose2(2, 2, M_PI / 2).inverse() * truth[i].pose;
    EXPECT_NEAR(in_odom.x(), odom[i].pose.x(), 1e-6);
    EXPECT_NEAR(in_odom.y(), odom[i].pose.y(), 1e-6);
  }
  EXPECT_NEAR(truth.back().pose.x(), 8.0, 0.05);
  EXPECT_NEAR(truth.back().pose.y(), 8.0, 0.05);
}

TEST(Simulate, RendezvousWhenRoutesCross) {
  const std::string dir = temp_dir();
  write_file(dir + "/s.yaml",
             scenario_yaml(write_box_world(dir),
                           "  - {name: a, start: [1, 5, 0], route: [[9, 5]]}\n"
                           "  - {name: b, start: [9, 5.5, 180], route: [[1, 5.5]]}\n",
                           "rendezvous_distance_m: 2.0\n"));
  const Scenario scenario = load_scenario(dir + "/s.yaml");
  HashSink sink;
  const SimulationResult result = simulate(scenario, World::load(scenario.world_yaml), &sink);
  ASSERT_EQ(result.rendezvous.size(), 1u);
  const RendezvousEvent& e = result.rendezvous[0];
  EXPECT_EQ(e.robot_a, "a");
  EXPECT_EQ(e.robot_b, "b");
  EXPECT_NEAR(e.closest_distance_m, 0.5, 0.1);
  EXPECT_TRUE(e.line_of_sight);
  EXPECT_LT(e.begin_ns, e.closest_ns);
  EXPECT_LT(e.closest_ns, e.end_ns);
  const std::string path = dir + "/r.yaml";
  write_rendezvous(path, scenario, result);
  EXPECT_NE(flock_slam::testing::read_file(path).find("robots: [a, b]"), std::string::npos);
}

TEST(Scenario, BadInputIsRejectedWithItsPlace) {
  const std::string dir = temp_dir();
  const std::string world = write_box_world(dir);
  struct Case {
    std::string yaml;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {scenario_yaml(world, kOneRobot, "speed: 3\n"), "unknown key 'speed'"},
      {scenario_yaml(world, "  - {name: r1, start: [2, 2], route: [[8, 2]]}\n"), "start"},
      {scenario_yaml(world, "  - {name: r1, start: [2, 2, 0], route: []}\n"), "route"},
      {scenario_yaml(world, "  - {name: r1, start: [2, 2, 0], route: [[8]]}\n"), "route[0]"},
      {scenario_yaml(world, "  - {name: r1, start: [2, 2, 0], route: [[8, 2]], lidar: {rate_hz: 7}}\n"),
       "must divide"},
      {scenario_yaml(world, "  - {name: r1, start: [2, 2, 0], route: [[8, 2]]}\n"
                            "  - {name: r1, start: [3, 3, 0], route: [[8, 2]]}\n"),
       "duplicate"},
      {"world: " + world + "\nrobots: []\n", "robots"},
      {"robots:\n" + std::string(kOneRobot), "world"},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string path = dir + "/bad" + std::to_string(i++) + ".yaml";
    write_file(path, c.yaml);
    try {
      load_scenario(path);
      ADD_FAILURE() << "accepted:\n" << c.yaml;
    } catch (const std::runtime_error& error) {
      EXPECT_NE(std::string(error.what()).find(c.expected), std::string::npos) << error.what();
    }
  }
  EXPECT_THROW(load_scenario(dir + "/does_not_exist.yaml"), std::runtime_error);
}

TEST(Simulate, WaypointInAWallOrMissingWorldIsAnError) {
  const std::string dir = temp_dir();
  write_file(dir + "/s.yaml",
             scenario_yaml(write_box_world(dir), "  - {name: r1, start: [2, 2, 0], route: [[0.01, 2]]}\n"));
  const Scenario scenario = load_scenario(dir + "/s.yaml");
  HashSink sink;
  EXPECT_THROW(simulate(scenario, World::load(scenario.world_yaml), &sink), std::runtime_error);
  EXPECT_THROW(World::load(dir + "/no_world.yaml"), std::runtime_error);
}


// The robustness benchmark's degradations (sim/perturbation.h).
geometry::LaserScan perturbation_scan() {
  std::vector<float> ranges;
  for (int i = 0; i < 181; ++i) ranges.push_back(i % 2 ? 30.0f : 10.0f);
  return geometry::make_scan(5, "laser", -M_PI / 2, M_PI / 180, 0.1, 80.0, ranges, geometry::Pose2());
}

TEST(Perturbation, NamesAreCheckedAndCombine) {
  EXPECT_THROW(parse_perturbations("drop_half,odom_nois", 1), std::invalid_argument);
  const PerturbationConfig c = parse_perturbations("drop_half,range20,beams_third", 4);
  EXPECT_EQ(c.keep_every_scan, 2);
  EXPECT_EQ(c.keep_every_beam, 3);
  EXPECT_DOUBLE_EQ(c.max_range_m, 20.0);
  EXPECT_DOUBLE_EQ(c.odometry_noise_share, 0.0);
  EXPECT_EQ(c.seed, 4u);
  const PerturbationConfig none = parse_perturbations("as_recorded", 1);
  Perturbation p(none, 10);
  for (std::size_t i = 0; i < 10; ++i) EXPECT_TRUE(p.keep(i));
}

TEST(Perturbation, DropsScansAndStartsWhereAsked) {
  Perturbation half(parse_perturbations("drop_half", 1), 10);
  Perturbation middle(parse_perturbations("start_middle", 1), 10);
  for (std::size_t i = 0; i < 10; ++i) {
    EXPECT_EQ(half.keep(i), i % 2 == 0) << i;
    EXPECT_EQ(middle.keep(i), i >= 5) << i;
  }
}

TEST(Perturbation, ThinsBeamsAndShortensTheLidar) {
  Perturbation p(parse_perturbations("beams_third,range20", 1), 1);
  geometry::LaserScan scan = perturbation_scan();
  std::optional<geometry::Pose2> odom;
  p.apply(&scan, &odom);
  ASSERT_EQ(scan.beams.size(), 61u);
  EXPECT_NEAR(scan.beams[1].angle_rad - scan.beams[0].angle_rad, 3 * M_PI / 180, 1e-9);
  EXPECT_DOUBLE_EQ(scan.range_max_m, 20.0);
  for (std::size_t i = 0; i < scan.beams.size(); ++i) {
    // Beam 3i of the original: 30 m when odd, now no return.
    const bool far = (3 * i) % 2 == 1;
    EXPECT_EQ(scan.beams[i].status, far ? geometry::BeamStatus::kNoReturn : geometry::BeamStatus::kValid) << i;
  }
}

TEST(Perturbation, OdometryNoiseGrowsWithTheMotionAndIsSeeded) {
  const auto drive = [](std::uint64_t seed, double step_m) {
    Perturbation p(parse_perturbations("odom_noise", seed), 1);
    std::vector<geometry::Pose2> out;
    for (int i = 0; i <= 400; ++i) {
      geometry::LaserScan scan = perturbation_scan();
      std::optional<geometry::Pose2> odom = geometry::Pose2(step_m * i, 0.0, 0.0);
      p.apply(&scan, &odom);
      out.push_back(*odom);
    }
    return out;
  };
  const auto a = drive(3, 0.1), b = drive(3, 0.1), c = drive(4, 0.1), still = drive(3, 0.0);
  EXPECT_EQ(a.front().x(), 0.0);  // the first pose is the log's
  EXPECT_EQ(a.back().x(), b.back().x());
  EXPECT_EQ(a.back().theta(), b.back().theta());
  EXPECT_NE(a.back().theta(), c.back().theta());
  // Standing still: no noise at all.
  EXPECT_EQ(still.back().translation_norm(), 0.0);
  // 40 m in 0.1 m steps: the heading is a random walk of 400 steps of
  // 0.001 rad (0.02 rad expected); the position drifts by metres, not by
  // tens of metres.
  double spread = 0.0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) spread += std::pow(drive(seed, 0.1).back().theta(), 2);
  spread = std::sqrt(spread / 20);
  EXPECT_GT(spread, 0.01);
  EXPECT_LT(spread, 0.04);
  EXPECT_LT(std::abs(a.back().y()), 5.0);
}

}  // namespace
}  // namespace flock_slam::sim
