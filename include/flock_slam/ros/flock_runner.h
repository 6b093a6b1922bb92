// Offline flock runs (flock_offline --scenario): N agents, each replaying a
// bag or a part of one (cut at given times, played forwards or backwards,
// started after a delay), on one shared clock, with a schedule of
// rendezvous. Deterministic for a seed, no roscore. Writes
//   DIR/<agent>/trajectory.tum (stamps of the bag), map.{yaml,pgm}, map.tbm
//   DIR/merged/map.{yaml,pgm}: the first agent's map at the end (its frame)
//   DIR/merged/<agent>.tum: each agent linked to the first by merges, in
//     the first agent's map frame; DIR/merged/trajectory.tum all of them
//     (one pose per stamp: the earlier agent's)
//   DIR/merge_reports.json, DIR/summary.json
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "flock_slam/flock/rendezvous.h"
#include "flock_slam/slam/config.h"

namespace flock_slam::ros_bridge {

struct AgentPart {
  std::string name;
  std::string bag;
  std::string scan_topic;  // "" = the bag's only scan topic
  double begin_s = 0.0;    // the part, from the bag's first scan
  double end_s = std::numeric_limits<double>::infinity();
  bool reverse = false;    // played backwards: from end_s to begin_s
  double delay_s = 0.0;    // starts this late on the flock clock
};

struct RendezvousEvent {
  double time_s = 0.0;  // flock clock
  bool bag_time = false;  // time_s is a stamp of agent_a's bag (the simulator's rendezvous file)
  std::string agent_a;  // sends its scan
  std::string agent_b;  // computes the relative pose
  std::string source = "schedule";
  double first_time_s = -1.0;  // of the first attempt, when this one is a retry
  double together_s = -1.0;    // how long after time_s the two are still together (retries stop then);
                               // < 0: the scenario's retry_window_s. From the simulator's file: its end.
};

struct FlockScenario {
  std::string path;
  slam::SlamConfig slam;
  flock::FlockConfig flock;
  std::vector<AgentPart> agents;
  std::vector<RendezvousEvent> events;
  bool merge_both = true;  // false: only the computing agent takes the merged map
  // A match rejected as weak or ambiguous is tried again this often while
  // the two are still together (the proximity lasts), up to the window.
  double retry_period_s = 1.0;
  double retry_window_s = 5.0;  // 0: one attempt
};

// Paths in the file are relative to it. Throws std::runtime_error naming the
// file and key on a bad scenario (unknown keys, missing bag, bad part).
// Events naming an unknown agent are kept: the run rejects them in its report.
FlockScenario load_flock_scenario(const std::string& path);

struct FlockRunSummary {
  int merges_accepted = 0;
  int merges_rejected = 0;
};

// `seed` >= 0 overrides the SLAM seed (agent k gets seed + k).
FlockRunSummary run_flock_scenario(const FlockScenario& scenario, const std::string& out_dir, long long seed);

}  // namespace flock_slam::ros_bridge
