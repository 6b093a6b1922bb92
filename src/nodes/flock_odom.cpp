// flock_odom: the odometry-only baseline. Reads a bag and writes the
// odom → base_link pose at every scan stamp as a TUM trajectory.
#include <cstdio>
#include <iostream>

#include "flock_slam/io/cli.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/ros/bag_reader.h"

namespace {

constexpr const char* kUsage =
    "usage: flock odom --bag BAG --out FILE.tum [--scan-topic T] [--odom-source auto|tf|odom_topic]\n"
    "                  [--odom-topic T] [--odom-frame F] [--base-frame F] [--max-extrapolation S]\n"
    "  writes the odometry pose of base_link at every scan stamp (dead reckoning)\n";

}  // namespace

int main(int argc, char** argv) {
  using namespace flock_slam;
  return io::run_tool("flock odom", kUsage, [&]() -> int {
    const io::CommandLine cli(argc, argv,
                              {"bag", "out", "scan-topic", "odom-source", "odom-topic", "odom-frame",
                               "base-frame", "max-extrapolation"});
    if (cli.help()) {
      std::cout << kUsage;
      return 0;
    }
    ros_bridge::BagReaderOptions options;
    options.scan_topic = cli.get("scan-topic", "");
    options.odom_source = cli.get("odom-source", "auto");
    if (options.odom_source == "none") throw io::UsageError("flock odom needs odometry");
    options.odom_topic = cli.get("odom-topic", "");
    options.odom_frame = cli.get("odom-frame", "");
    options.base_frame = cli.get("base-frame", "");
    options.max_extrapolation_s = cli.get_double("max-extrapolation", options.max_extrapolation_s, 0.0, 3600.0);
    const std::string out = cli.required("out");
    ros_bridge::BagReader reader(cli.required("bag"), options);
    std::fprintf(stderr, "flock_odom: %s (%zu scans), laser '%s' on '%s', odometry '%s' from %s\n",
                 reader.scan_topic().c_str(), reader.scan_messages(), reader.laser_frame().c_str(),
                 reader.base_frame().c_str(), reader.odom_frame().c_str(), reader.odom_source().c_str());
    io::Trajectory trajectory;
    while (const auto record = reader.next()) {
      trajectory.push_back({record->scan.stamp_ns, record->odom_pose});
    }
    io::write_tum(out, trajectory);
    const auto& stats = reader.stats();
    std::printf("%zu poses -> %s (%zu scans outside the odometry span, %zu malformed, skipped)\n",
                trajectory.size(), out.c_str(), stats.scans_without_odom, stats.scans_malformed);
    return trajectory.empty() ? 1 : 0;
  });
}
