// Offline flock runs (flock offline --scenario), ROS-free: N agents, each
// reading a ScanSource (a bag, or a part of one: cut at given times, played
// forwards or backwards, started after a delay), on one simulated clock.
// Every agent runs the flock's protocol (flock::Exchange) as flock_slam_node
// does, with its messages delivered at once: the same roles, sessions,
// retries and schedule as online, and the same matching and merging code.
// Deterministic for a seed. Writes
//   DIR/<agent>/trajectory.tum (stamps of the bag), map.{yaml,pgm}, map.tbm
//   DIR/merged/map.{yaml,pgm}: the first agent's map at the end (its frame)
//   DIR/merged/<agent>.tum: each agent linked to the first by merges, in
//     the first agent's map frame; DIR/merged/trajectory.tum all of them
//     (one pose per stamp: the earlier agent's)
//   DIR/merge_reports.json (one entry per match attempt), DIR/summary.json
#pragma once

#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "flock_slam/flock/rendezvous.h"
#include "flock_slam/slam/config.h"
#include "flock_slam/slam/scan_source.h"

namespace flock_slam::flock {

struct AgentPart {
  std::string name;
  std::string bag;
  std::string scan_topic;  // "" = the bag's only scan topic
  double begin_s = 0.0;    // the part, from the bag's first scan
  double end_s = std::numeric_limits<double>::infinity();
  bool reverse = false;    // played backwards: from end_s to begin_s
  double delay_s = 0.0;    // starts this late on the flock clock
  std::string ground_truth;  // TUM file of the robot's true poses (bag stamps): its proximity readings
};

// A meeting of the scenario: announced at time_s by the computing agent (the
// greater name) as the node announces the simulator's schedule.
struct RendezvousEvent {
  double time_s = 0.0;    // flock clock
  bool bag_time = false;  // time_s is a stamp of agent_a's bag (the simulator's rendezvous file)
  std::string agent_a, agent_b;
  Source source = Source::kSchedule;  // schedule or command
  double together_s = -1.0;  // how long after time_s the two are still together (retries stop then);
                             // < 0: the retry window alone. From the simulator's file: its end.
};

struct FlockScenario {
  std::string path;
  slam::SlamConfig slam;
  FlockConfig flock;  // its protocol: the scenario's retry_period_s / retry_window_s override
  std::vector<AgentPart> agents;
  std::vector<RendezvousEvent> events;
  bool merge_both = true;  // false: the sending agent does not merge the reply (a one-sided experiment)
  // > 0: every agent with a ground_truth gets the distance to every other
  // such agent at this rate (flock clock k / rate), what a range beacon
  // gives (flock_sim_proximity online); an attempt uses the last reading
  // before the peer's scan (flock.relative_pose's range_*). 0: none.
  double proximity_rate_hz = 0.0;
  // Place recognition (flock.place_recognition and flock.places,
  // place_recognition.h): on with the scenario's place_recognition key or
  // the flock config's places.enabled;
  // every agent describes its places, compares its peers', and merges what
  // a verification bears out, with or without meetings. summary.json
  // counts it per agent; merge_reports.json has each verification
  // (source "place").
};

// Paths in the file are relative to it. Throws std::runtime_error naming the
// file and key on a bad scenario (unknown keys, missing bag, bad part).
// Events naming an unknown agent are kept: the run rejects them in its report.
FlockScenario load_flock_scenario(const std::string& path);

struct FlockRunSummary {
  int merges_accepted = 0;
  int merges_rejected = 0;
};

// Opens the scans of one agent's bag (all of them; the run cuts the part).
using ScanSourceFactory = std::function<std::unique_ptr<slam::ScanSource>(const AgentPart& part, const slam::SlamConfig&)>;

// `seed` >= 0 overrides the SLAM seed (agent k gets seed + k).
FlockRunSummary run_flock_scenario(const FlockScenario& scenario, const ScanSourceFactory& open,
                                   const std::string& out_dir, long long seed);

}  // namespace flock_slam::flock
