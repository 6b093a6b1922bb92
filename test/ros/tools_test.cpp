// End-to-end checks of the command-line tools: determinism of flock_sim,
// the shipped bags regenerated bit for bit, and clear failures on bad input.
#include <gtest/gtest.h>

#include <dirent.h>

#include <cstdio>

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/LaserScan.h>

#include "../test_util.h"
#include "flock_slam/filter/correlation_filter.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/ros/bag_reader.h"
#include "flock_slam/slam/config.h"

namespace {

using flock_slam::testing::exists;
using flock_slam::testing::read_file;
using flock_slam::testing::run;
using flock_slam::testing::RunResult;
using flock_slam::testing::source_dir;
using flock_slam::testing::temp_dir;
using flock_slam::testing::write_file;

const std::string kSim = FLOCK_SIM_EXE;
const std::string kOdom = FLOCK_ODOM_EXE;
const std::string kOffline = FLOCK_OFFLINE_EXE;

std::string short_scenario(const std::string& dir, int seed) {
  const std::string path = dir + "/short" + std::to_string(seed) + ".yaml";
  write_file(path, "world: " + source_dir() + "/bags/worlds/office.yaml\nseed: " + std::to_string(seed) +
                       "\nduration_s: 6\nlidar: {beams: 270, rate_hz: 20}\n"
                       "odometry: {translation_noise_m_per_sqrt_m: 0.01}\n"
                       "robots:\n  - {name: robot1, start: [8, 5, 0], route: [[12, 5]]}\n");
  return path;
}

TEST(FlockSim, SameSeedGivesTheSameBytes) {
  const std::string dir = temp_dir();
  const RunResult a = run(kSim + " --scenario " + short_scenario(dir, 4) + " --out " + dir + "/a");
  const RunResult b = run(kSim + " --scenario " + short_scenario(dir, 4) + " --out " + dir + "/b");
  const RunResult c = run(kSim + " --scenario " + short_scenario(dir, 5) + " --out " + dir + "/c");
  ASSERT_EQ(a.exit_code, 0) << a.output;
  ASSERT_EQ(b.exit_code, 0) << b.output;
  ASSERT_EQ(c.exit_code, 0) << c.output;
  EXPECT_GT(read_file(dir + "/a.bag").size(), 50000u);
  EXPECT_EQ(read_file(dir + "/a.bag"), read_file(dir + "/b.bag"));
  EXPECT_EQ(read_file(dir + "/a.robot1.gt.tum"), read_file(dir + "/b.robot1.gt.tum"));
  EXPECT_NE(read_file(dir + "/a.bag"), read_file(dir + "/c.bag"));
  // --seed overrides the scenario's seed.
  const RunResult d = run(kSim + " --scenario " + short_scenario(dir, 5) + " --seed 4 --out " + dir + "/d");
  ASSERT_EQ(d.exit_code, 0) << d.output;
  EXPECT_EQ(read_file(dir + "/a.bag"), read_file(dir + "/d.bag"));
}

TEST(FlockSim, ShippedBagsRegenerateBitForBit) {
  const std::string dir = temp_dir();
  const std::string bags = source_dir() + "/bags";
  const std::vector<std::pair<std::string, std::string>> shipped = {
      {"sim_single", "robot1"}, {"sim_two", "robot1"}, {"sim_three", "robot1"}, {"sim_stata", "pr2"},
      {"sim_places", "robot2"}};
  for (const auto& [name, robot] : shipped) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(exists(bags + "/" + name + ".bag"));
    const RunResult sim = run(kSim + " --scenario " + bags + "/scenarios/" + name + ".yaml --out " + dir + "/" + name);
    ASSERT_EQ(sim.exit_code, 0) << sim.output;
    EXPECT_TRUE(read_file(dir + "/" + name + ".bag") == read_file(bags + "/" + name + ".bag"))
        << "bags/" << name << ".bag differs from what its scenario now produces: run 'make bags'";
    EXPECT_EQ(read_file(dir + "/" + name + "." + robot + ".gt.tum"), read_file(bags + "/" + name + "." + robot + ".gt.tum"));
  }
  EXPECT_EQ(read_file(dir + "/sim_two.rendezvous.yaml"), read_file(bags + "/sim_two.rendezvous.yaml"));
  EXPECT_EQ(read_file(dir + "/sim_places.rendezvous.yaml"), read_file(bags + "/sim_places.rendezvous.yaml"));
}

TEST(FlockOdom, WritesOnePosePerScan) {
  const std::string dir = temp_dir();
  const RunResult odom = run(kOdom + " --bag " + source_dir() + "/bags/sim_single.bag --out " + dir + "/o.tum");
  ASSERT_EQ(odom.exit_code, 0) << odom.output;
  const auto trajectory = flock_slam::io::read_tum(dir + "/o.tum");
  const auto truth = flock_slam::io::read_tum(source_dir() + "/bags/sim_single.robot1.gt.tum");
  ASSERT_EQ(trajectory.size(), truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i) EXPECT_EQ(trajectory[i].stamp_ns, truth[i].stamp_ns);
  // Odometry starts at the odom origin; the truth at the start pose.
  EXPECT_NEAR(trajectory.front().pose.x(), 0.0, 1e-6);
  EXPECT_NEAR(truth.front().pose.x(), 8.0, 1e-6);
}

TEST(Tools, BadInputFailsClearly) {
  const std::string dir = temp_dir();
  struct Case {
    std::string command;
    int exit_code;
    std::string message;
  };
  write_file(dir + "/noworld.yaml", "world: " + dir + "/missing.yaml\nrobots:\n  - {start: [1, 1, 0], route: [[2, 2]]}\n");
  write_file(dir + "/broken.yaml", "world: [unclosed\n");
  const std::vector<Case> cases = {
      {kOdom + " --bag " + dir + "/missing.bag --out " + dir + "/x.tum", 1, "cannot open bag"},
      {kOdom + " --bag " + source_dir() + "/bags/sim_two.bag --out " + dir + "/x.tum", 1, "--scan-topic"},
      {kOdom + " --bag " + source_dir() + "/bags/sim_single.bag --scan-topic /scan --out " + dir + "/x.tum", 1,
       "/robot1/scan"},
      {kOdom + " --bag " + source_dir() + "/bags/sim_single.bag", 2, "missing required option --out"},
      {kOdom + " --bagg x", 2, "unknown option --bagg"},
      {kSim + " --scenario " + dir + "/missing.yaml --out " + dir + "/s", 1, "cannot open scenario file"},
      {kSim + " --scenario " + dir + "/noworld.yaml --out " + dir + "/s", 1, "cannot open map file"},
      {kSim + " --scenario " + dir + "/broken.yaml --out " + dir + "/s", 1, "not valid YAML"},
      {kSim + " --scenario " + short_scenario(dir, 1) + " --out " + dir + "/s --seed x", 2, "expects an integer"},
  };
  for (const Case& c : cases) {
    const RunResult r = run(c.command);
    EXPECT_EQ(r.exit_code, c.exit_code) << c.command << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.command << "\n" << r.output;
  }
  EXPECT_FALSE(exists(dir + "/s.bag"));  // nothing half-written on failure
}

// The layout check names what is wrong, and a failed run leaves an earlier
// result in the same folder as it was, byte for byte.
TEST(FlockOffline, AnUnusableBagLeavesAnEarlierResultUntouched) {
  const std::string dir = temp_dir();
  const std::string out = dir + "/result";
  const RunResult good = run(kOffline + " --bag " + source_dir() + "/bags/sim_single.bag --max-scans 40 --out " + out);
  ASSERT_EQ(good.exit_code, 0) << good.output;
  const std::vector<std::string> files = {"trajectory.tum", "map.yaml", "map.pgm", "map.tbm", "timings.csv",
                                          "summary.json"};
  std::vector<std::string> before;
  for (const std::string& f : files) before.push_back(read_file(out + "/" + f));
  {
    // The shipped bag's first scans with angle_increment ten times too large.
    rosbag::Bag in(source_dir() + "/bags/sim_single.bag");
    rosbag::Bag bad;
    bad.open(dir + "/bad.bag", rosbag::bagmode::Write);
    int scans = 0;
    for (const rosbag::MessageInstance& m : rosbag::View(in)) {
      if (const auto scan = m.instantiate<sensor_msgs::LaserScan>()) {
        if (++scans > 60) break;
        sensor_msgs::LaserScan wrong = *scan;
        wrong.angle_increment *= 10;
        bad.write(m.getTopic(), m.getTime(), wrong);
      } else {
        bad.write(m.getTopic(), m.getTime(), m);
      }
    }
    bad.close();
  }
  const RunResult failed = run(kOffline + " --bag " + dir + "/bad.bag --out " + out);
  EXPECT_EQ(failed.exit_code, 1) << failed.output;
  EXPECT_NE(failed.output.find("60 beam_count"), std::string::npos) << failed.output;
  EXPECT_NE(failed.output.find("has 1040 ranges, but its angles"), std::string::npos) << failed.output;
  for (std::size_t k = 0; k < files.size(); ++k) {
    EXPECT_EQ(read_file(out + "/" + files[k]), before[k]) << files[k] << " changed";
  }
  int entries = 0;
  for (DIR* d = opendir(dir.c_str()); d;) {
    const dirent* e = readdir(d);
    if (!e) {
      closedir(d);
      break;
    }
    entries += std::string(e->d_name) != "." && std::string(e->d_name) != "..";
  }
  EXPECT_EQ(entries, 2) << "result/ and bad.bag only: nothing half-written beside them";
  const RunResult range = run(kOffline + " --bag " + dir + "/bad.bag --out " + out + " --max-scans -5");
  EXPECT_EQ(range.exit_code, 2);
  EXPECT_NE(range.output.find("--max-scans expects an integer at least 1, got '-5'"), std::string::npos) << range.output;
}

// The filter reads a quarter of a 1040-beam scan (correlation_filter.max_beams
// 256). On the shipped 40 Hz bag, scan by scan, its histogram must be the
// full reading's shape and its corridor verdict the full reading's nearly
// always; over the bag it must drop as much as reading every beam does.
TEST(CorrelationFilter, AQuarterOfTheBeamsDecidesAsEveryBeamDoes) {
  using namespace flock_slam;
  const slam::SlamConfig config = slam::load_slam_config(source_dir() + "/config/filter_fast.yaml");
  const filter::FilterConfig& f = config.correlation_filter;
  ASSERT_EQ(f.max_beams, filter::kDefaultMaxBeams);
  filter::FilterConfig every_beam = f;
  every_beam.max_beams = 0;
  filter::CorrelationFilter quarter(f), full(every_beam);
  filter::CorridorTable table;
  ros_bridge::BagReader reader(source_dir() + "/bags/sim_single.bag", ros_bridge::BagReaderOptions());
  int scans = 0, alike_shape = 0, alike_corridor = 0, dropped_quarter = 0, dropped_full = 0;
  std::vector<double> strided;
  while (const auto record = reader.next()) {
    const geometry::LaserScan& scan = record->scan;
    ASSERT_EQ(scan.beams.size(), 1040u);
    ++scans;
    filter::make_histogram(scan, f.kind, f.bins, f.max_range_m, &strided, filter::beam_stride(1040, f.max_beams));
    alike_shape += filter::pearson(strided, filter::make_histogram(scan, f.kind, f.bins, f.max_range_m)) > 0.98;
    const double a = filter::corridor_score(scan, f.corridor.range_accuracy_m, &table, f.max_beams);
    const double b = filter::corridor_score(scan, f.corridor.range_accuracy_m, &table, 0);
    alike_corridor += (std::abs(a) > f.corridor.threshold) == (std::abs(b) > f.corridor.threshold);
    dropped_quarter += quarter.decide(scan).keep ? 0 : 1;
    dropped_full += full.decide(scan).keep ? 0 : 1;
  }
  ASSERT_GT(scans, 3000);
  EXPECT_GT(alike_shape, 0.99 * scans) << alike_shape << " of " << scans;
  EXPECT_GT(alike_corridor, 0.95 * scans) << alike_corridor << " of " << scans;
  EXPECT_GT(dropped_quarter, scans / 2);  // the bag's bar: at least half the scans dropped
  EXPECT_NEAR(dropped_quarter, dropped_full, 0.02 * scans);
}

}  // namespace
