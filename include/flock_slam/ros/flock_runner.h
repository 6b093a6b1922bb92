// flock offline --scenario on bags: the core's offline flock
// (flock/offline_flock.h) with each agent's scans read by a BagReader.
#pragma once

#include <string>

#include "flock_slam/flock/offline_flock.h"

namespace flock_slam::ros_bridge {

using flock::AgentPart;
using flock::FlockRunSummary;
using flock::FlockScenario;
using flock::load_flock_scenario;
using flock::RendezvousEvent;

// `seed` >= 0 overrides the SLAM seed (agent k gets seed + k).
FlockRunSummary run_flock_scenario(const FlockScenario& scenario, const std::string& out_dir, long long seed);

}  // namespace flock_slam::ros_bridge
