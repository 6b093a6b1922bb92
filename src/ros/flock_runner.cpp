#include "flock_slam/ros/flock_runner.h"

#include <memory>

#include "flock_slam/ros/bag_reader.h"

namespace flock_slam::ros_bridge {

FlockRunSummary run_flock_scenario(const FlockScenario& scenario, const std::string& out_dir, long long seed) {
  const flock::ScanSourceFactory open = [](const AgentPart& part, const slam::SlamConfig& slam) {
    BagReaderOptions options = bag_options(slam);
    if (!part.scan_topic.empty()) options.scan_topic = part.scan_topic;
    return std::unique_ptr<slam::ScanSource>(std::make_unique<BagReader>(part.bag, options));
  };
  return flock::run_flock_scenario(scenario, open, out_dir, seed);
}

}  // namespace flock_slam::ros_bridge
