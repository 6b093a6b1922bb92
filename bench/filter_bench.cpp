// flock_bench_filter: the correlation filter's cost per scan, alone. Loads
// every scan of a bag first, then times CorrelationFilter::decide over all of
// them, several passes, and reports the median per scan and the drop rate.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <vector>

#include "flock_slam/filter/correlation_filter.h"
#include "flock_slam/io/cli.h"
#include "flock_slam/ros/bag_reader.h"
#include "flock_slam/slam/config.h"

int main(int argc, char** argv) {
  using namespace flock_slam;
  try {
    const io::CommandLine cli(argc, argv, {"bag", "config", "scan-topic", "passes"});
    if (cli.help()) {
      std::cout << "usage: flock bench_filter --bag BAG [--config YAML] [--scan-topic T] [--passes N]\n";
      return 0;
    }
    slam::SlamConfig config = cli.has("config") ? slam::load_slam_config(cli.required("config")) : slam::SlamConfig();
    ros_bridge::BagReaderOptions options;
    options.scan_topic = cli.get("scan-topic", "");
    ros_bridge::BagReader reader(cli.required("bag"), options);
    std::vector<geometry::LaserScan> scans;
    std::vector<double> travel;
    geometry::Pose2 last;
    while (const auto record = reader.next()) {
      travel.push_back(scans.empty() ? -1.0 : last.between(record->odom_pose).translation_norm());
      last = record->odom_pose;
      scans.push_back(record->scan);
    }
    const int passes = static_cast<int>(cli.get_int("passes", 5));
    std::vector<double> per_scan_us;
    std::size_t dropped = 0;
    for (int pass = 0; pass < passes; ++pass) {
      filter::CorrelationFilter filter(config.correlation_filter);
      const auto start = std::chrono::steady_clock::now();
      std::size_t pass_dropped = 0;
      for (std::size_t i = 0; i < scans.size(); ++i) pass_dropped += filter.decide(scans[i], travel[i]).keep ? 0 : 1;
      const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
      per_scan_us.push_back(us / scans.size());
      dropped = pass_dropped;
    }
    std::sort(per_scan_us.begin(), per_scan_us.end());
    std::printf("%zu scans of %zu beams: %.2f us per scan (median of %d passes, best %.2f), %zu dropped (%.1f %%)\n",
                scans.size(), scans.empty() ? 0 : scans[0].beams.size(), per_scan_us[per_scan_us.size() / 2], passes,
                per_scan_us.front(), dropped, 100.0 * dropped / std::max<std::size_t>(1, scans.size()));
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "flock bench_filter: error: " << error.what() << "\n";
    return 1;
  }
}
