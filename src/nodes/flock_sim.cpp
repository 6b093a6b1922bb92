// flock_sim: simulates robots with a 2D lidar and wheel odometry in a world
// map and writes a bag, ground-truth TUM files and a rendezvous file.
#include <cstdio>
#include <iostream>
#include <limits>

#include <unistd.h>

#include "flock_slam/io/cli.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/ros/sim_bag_writer.h"
#include "flock_slam/sim/scenario.h"
#include "flock_slam/sim/simulator.h"

namespace {

constexpr const char* kUsage =
    "usage: flock sim --scenario FILE.yaml --out PREFIX [--seed N] [--duration S] [--no-compress]\n"
    "  writes PREFIX.bag, PREFIX.<robot>.gt.tum (ground truth at every scan)\n"
    "  and, with several robots, PREFIX.rendezvous.yaml\n";

using flock_slam::geometry::Pose2;
using flock_slam::geometry::StampNs;

// Passes everything on to the bag and prints a progress line to stderr.
class ProgressSink : public flock_slam::sim::SimulationSink {
 public:
  ProgressSink(flock_slam::sim::SimulationSink* inner, StampNs begin, double duration_s)
      : inner_(inner), begin_(begin), duration_s_(duration_s) {}
  void on_scan(const flock_slam::sim::RobotConfig& robot, StampNs stamp,
               const std::vector<float>& ranges) override {
    inner_->on_scan(robot, stamp, ranges);
    const double elapsed = flock_slam::geometry::to_seconds(stamp - begin_);
    if (elapsed >= next_report_s_) {
      // A live line on a terminal, a line every 30 s in a log.
      std::fprintf(stderr, tty_ ? "\rflock_sim: %6.1f s simulated (at most %.0f s)"
                                : "flock_sim: %6.1f s simulated (at most %.0f s)\n",
                   elapsed, duration_s_);
      next_report_s_ = elapsed + (tty_ ? 5.0 : 30.0);
    }
  }
  void on_odometry(const flock_slam::sim::RobotConfig& robot, StampNs stamp, const Pose2& pose,
                   const flock_slam::sim::Velocity& velocity) override {
    inner_->on_odometry(robot, stamp, pose, velocity);
  }
  void on_ground_truth(const flock_slam::sim::RobotConfig& robot, StampNs stamp, const Pose2& pose,
                       const flock_slam::sim::Velocity& velocity) override {
    inner_->on_ground_truth(robot, stamp, pose, velocity);
  }

 private:
  flock_slam::sim::SimulationSink* inner_;
  StampNs begin_;
  double duration_s_;
  double next_report_s_ = 0.0;
  bool tty_ = isatty(fileno(stderr)) != 0;
};

}  // namespace

int main(int argc, char** argv) {
  using namespace flock_slam;
  return io::run_tool("flock sim", kUsage, [&]() -> int {
    const io::CommandLine cli(argc, argv, {"scenario", "out", "seed", "duration"}, {"no-compress"});
    if (cli.help()) {
      std::cout << kUsage;
      return 0;
    }
    sim::Scenario scenario = sim::load_scenario(cli.required("scenario"));
    const std::string prefix = cli.required("out");
    if (cli.has("seed")) scenario.seed = static_cast<std::uint64_t>(cli.get_int("seed", 1, 0, std::numeric_limits<long long>::max()));
    if (cli.has("duration")) {
      scenario.duration_s = cli.get_double("duration", scenario.duration_s, 1e-3, 1e7);
      if (!(scenario.duration_s > 0.0)) throw io::UsageError("--duration must be positive");
    }
    const sim::World world = sim::World::load(scenario.world_yaml);
    sim::check_routes(scenario, world);  // before any output is created
    ros_bridge::SimBagWriter bag(prefix + ".bag", scenario, !cli.flag("no-compress"));
    ProgressSink progress(&bag, geometry::from_seconds(scenario.start_time_s), scenario.duration_s);
    const sim::SimulationResult result = sim::simulate(scenario, world, &progress);
    bag.close();
    if (isatty(fileno(stderr))) std::fprintf(stderr, "\n");
    for (const sim::RobotResult& robot : result.robots) {
      io::write_tum(prefix + "." + robot.name + ".gt.tum", robot.ground_truth);
      std::printf("%s: %d scans, %.1f m travelled\n", robot.name.c_str(), robot.scans, robot.distance_m);
    }
    if (scenario.robots.size() > 1) {
      sim::write_rendezvous(prefix + ".rendezvous.yaml", scenario, result);
      std::printf("%zu rendezvous within %.1f m\n", result.rendezvous.size(), scenario.rendezvous_distance_m);
    }
    std::printf("simulated %.1f s (seed %llu) -> %s.bag\n",
                geometry::to_seconds(result.end_ns - result.begin_ns),
                static_cast<unsigned long long>(scenario.seed), prefix.c_str());
    return 0;
  });
}
