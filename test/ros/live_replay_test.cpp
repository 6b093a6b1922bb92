// rostest: a real log replayed through flock_slam_node at 4x is mapped as
// well as `flock offline` maps the same scans: every scan of the stretch is
// accounted for on ~statistics, at least 99 % of them are in the saved
// trajectory, and its relations error is within 10 % (or 0.01 m) of the
// offline run's with the same seed. Skipped when the log is absent.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <numeric>
#include <string>

#include "flock_slam/NodeStatistics.h"
#include "flock_slam/SaveMap.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/ros/bag_file.h"
#include "../test_util.h"
#include "rostest_util.h"

namespace {

using flock_slam::testing::param;
using flock_slam::testing::run;

// The mean translational error `flock eval relations` prints; -1 when none.
double relations_error(const std::string& relations, const std::string& tum) {
  const std::string out = run("/usr/bin/python3 " FLOCK_SOURCE_DIR "/scripts/flock_eval relations --relations " +
                              relations + " --est " + tum)
                              .output;
  const std::size_t at = out.find("translational error");
  if (at == std::string::npos) {
    ADD_FAILURE() << out;
    return -1.0;
  }
  return std::stod(out.substr(out.find_first_of("0123456789", at)));
}

TEST(LiveReplay, IntelAt4xMatchesTheOfflineRun) {
  const std::string bag = param("bag");
  if (!std::filesystem::exists(bag)) GTEST_SKIP() << "no " << bag << " (../shared/datasets is not beside the clone)";
  double seconds = 300.0;
  ros::NodeHandle("~").param("seconds", seconds, seconds);
  // The stretch rosbag plays: record times up to `seconds` after the first message.
  std::size_t expected = 0;
  {
    flock_slam::ros_bridge::BagFile file(bag);
    std::uint64_t first = ~0ull;
    for (const auto& [id, c] : file.connections()) {
      for (const auto& e : file.entries(c.topic)) first = std::min<std::uint64_t>(first, e.time_ns);
    }
    for (const auto& e : file.entries("/scan")) {
      if (e.time_ns <= first + static_cast<std::uint64_t>(seconds * 1e9)) ++expected;
    }
  }
  ASSERT_GT(expected, 100u);

  std::mutex mutex;
  flock_slam::NodeStatistics::ConstPtr latest;
  ros::NodeHandle nh;
  ros::Subscriber sub = nh.subscribe<flock_slam::NodeStatistics>(
      "/flock_slam/statistics", 5, [&](const flock_slam::NodeStatistics::ConstPtr& msg) {
        std::lock_guard<std::mutex> lock(mutex);
        latest = msg;
      });
  const auto accounted = [](const flock_slam::NodeStatistics& s) {
    return s.processed + s.dropped_behind + std::accumulate(s.skipped_counts.begin(), s.skipped_counts.end(), 0ull);
  };
  // Until the stretch is over: every scan accounted for, none new for 5 s.
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(seconds / 4.0 + 200.0);
  flock_slam::NodeStatistics stats;
  ros::WallTime changed = ros::WallTime::now();
  while (ros::WallTime::now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (latest && latest->received != stats.received) changed = ros::WallTime::now();
      if (latest) stats = *latest;
    }
    if (stats.received > 0 && accounted(stats) == stats.received && (ros::WallTime::now() - changed).toSec() > 5.0) {
      break;
    }
    ros::WallDuration(0.2).sleep();
  }
  // rosbag's -u may take the scan at the stretch's very end or not.
  EXPECT_NEAR(static_cast<double>(stats.received), static_cast<double>(expected), 1.0)
      << "scans of the stretch that reached the node";
  EXPECT_EQ(accounted(stats), stats.received) << "every scan received is processed, dropped or skipped";
  EXPECT_EQ(stats.dropped_behind, 0u);

  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("flock_live_replay_test_" + std::to_string(::getpid()));
  flock_slam::SaveMap save;
  save.request.prefix = (dir / "live").string();
  ASSERT_TRUE(ros::service::waitForService("/flock_slam/save_map", ros::Duration(10.0)));
  ASSERT_TRUE(ros::service::call("/flock_slam/save_map", save));
  ASSERT_TRUE(save.response.success) << save.response.message;
  const flock_slam::io::Trajectory live = flock_slam::io::read_tum(save.request.prefix + ".tum");
  EXPECT_GE(live.size(), static_cast<std::size_t>(0.99 * expected)) << "of " << expected << " scans";

  const std::string offline = (dir / "offline").string();
  const std::string out = run(std::string(FLOCK_OFFLINE_EXE) + " --bag " + bag + " --out " + offline +
                              " --seed 1 --max-scans " + std::to_string(expected))
                              .output;
  ASSERT_TRUE(std::filesystem::exists(offline + "/trajectory.tum")) << out;
  const double offline_error = relations_error(param("relations"), offline + "/trajectory.tum");
  const double live_error = relations_error(param("relations"), save.request.prefix + ".tum");
  std::printf("live replay: %zu of %zu scans in the trajectory, relations error %.4f m live, %.4f m offline\n",
              live.size(), expected, live_error, offline_error);
  RecordProperty("live_poses", static_cast<int>(live.size()));
  RecordProperty("scans", static_cast<int>(expected));
  RecordProperty("live_error_mm", static_cast<int>(std::lround(live_error * 1000)));
  RecordProperty("offline_error_mm", static_cast<int>(std::lround(offline_error * 1000)));
  ASSERT_GT(offline_error, 0.0);
  EXPECT_LE(live_error, offline_error + std::max(0.1 * offline_error, 0.01))
      << "live " << live_error << " m against offline " << offline_error << " m";
  std::filesystem::remove_all(dir);
}

}  // namespace

int main(int argc, char** argv) { return flock_slam::testing::run_rostest(argc, argv, "live_replay_test"); }
