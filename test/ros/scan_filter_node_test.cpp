// rostest: scan_filter_node relays a played bag's scans, drops what the
// fast-robot preset drops, explains every decision, and decides exactly as
// the core filter does on the same scans read from the bag.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <std_msgs/String.h>

#include <map>
#include <mutex>
#include <set>

#include "flock_slam/filter/correlation_filter.h"
#include "flock_slam/ros/bag_reader.h"
#include "rostest_util.h"
#include "flock_slam/slam/config.h"

namespace {

using flock_slam::testing::param;

TEST(ScanFilterNode, RelaysAndDecidesAsTheCoreFilter) {
  ros::NodeHandle nh;
  std::mutex mutex;
  std::set<std::uint64_t> in, out;
  std::map<std::uint64_t, std::string> decisions;  // stamp → "kept ..." / "dropped ..."
  std::string statistics;
  ros::WallTime last_input = ros::WallTime::now();
  auto in_sub = nh.subscribe<sensor_msgs::LaserScan>("/robot1/scan", 1000, [&](const sensor_msgs::LaserScan::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex);
    in.insert(m->header.stamp.toNSec());
    last_input = ros::WallTime::now();
  });
  auto out_sub = nh.subscribe<sensor_msgs::LaserScan>(
      "/robot1/scan_filtered", 1000, [&](const sensor_msgs::LaserScan::ConstPtr& m) {
        std::lock_guard<std::mutex> lock(mutex);
        out.insert(m->header.stamp.toNSec());
      });
  auto decision_sub = nh.subscribe<std_msgs::String>("/scan_filter/decisions", 1000, [&](const std_msgs::String::ConstPtr& m) {
    // "<sec>.<9-digit nsec> kept|dropped <rule> (...)": the stamp exactly.
    const std::size_t dot = m->data.find('.'), space = m->data.find(' ');
    ASSERT_TRUE(dot != std::string::npos && space == dot + 10) << m->data;
    const std::uint64_t stamp =
        std::stoull(m->data.substr(0, dot)) * 1000000000ULL + std::stoull(m->data.substr(dot + 1, 9));
    std::lock_guard<std::mutex> lock(mutex);
    decisions[stamp] = m->data.substr(space + 1);
  });
  auto stats_sub = nh.subscribe<std_msgs::String>("/scan_filter/statistics", 10, [&](const std_msgs::String::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex);
    statistics = m->data;
  });
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(90.0);
  while (ros::WallTime::now() < deadline) {
    ros::WallDuration(0.2).sleep();
    std::lock_guard<std::mutex> lock(mutex);
    if (in.size() > 100 && ros::WallTime::now() - last_input > ros::WallDuration(3.0)) break;
  }
  std::lock_guard<std::mutex> lock(mutex);
  ASSERT_GT(in.size(), 300u) << "the bag did not play";
  ASSERT_FALSE(decisions.empty());
  // One decision per scan, from the node's first on (whichever of the node
  // and this test subscribed first may see a scan the other does not).
  const std::uint64_t first = decisions.begin()->first, last = *in.rbegin();
  EXPECT_LE(std::distance(in.begin(), in.lower_bound(first)), 2) << "the node missed scans at the start";
  for (auto it = in.lower_bound(first); it != in.end(); ++it) EXPECT_TRUE(decisions.count(*it)) << "no decision for " << *it;
  for (std::uint64_t stamp : out) EXPECT_TRUE(in.count(stamp)) << "relayed a scan that never came in: " << stamp;
  const double dropped = 1.0 - static_cast<double>(out.size()) / in.size();
  EXPECT_GT(dropped, 0.3) << out.size() << " of " << in.size() << " relayed";
  EXPECT_LT(dropped, 0.95);
  EXPECT_NE(statistics.find("dropped"), std::string::npos) << statistics;

  // The core filter on the same scans from the bag (the preset's window is
  // fixed, so travel does not enter the decisions).
  const flock_slam::slam::SlamConfig config = flock_slam::slam::load_slam_config(param("config"));
  ASSERT_GT(config.correlation_filter.window, 0);
  flock_slam::filter::CorrelationFilter filter(config.correlation_filter);
  flock_slam::ros_bridge::BagReaderOptions options;
  options.scan_topic = "/robot1/scan";
  flock_slam::ros_bridge::BagReader reader(param("bag"), options);
  int compared = 0, disagreements = 0;
  while (const auto record = reader.next()) {
    const auto stamp = static_cast<std::uint64_t>(record->scan.stamp_ns);
    if (stamp < first) continue;
    if (stamp > last) break;
    const flock_slam::filter::Decision d = filter.decide(record->scan, -1.0);
    const bool relayed = out.count(stamp) > 0;
    if (d.keep != relayed) ++disagreements;
    const auto it = decisions.find(stamp);
    if (it != decisions.end()) {
      ++compared;
      EXPECT_EQ(it->second.rfind(d.keep ? "kept " + d.rule : "dropped " + d.rule, 0), 0u)
          << "node: " << it->second << " | core: " << d.rule;
    }
  }
  EXPECT_EQ(compared, static_cast<int>(decisions.size()));
  EXPECT_EQ(disagreements, 0);
}

}  // namespace

int main(int argc, char** argv) { return flock_slam::testing::run_rostest(argc, argv, "scan_filter_node_test"); }
