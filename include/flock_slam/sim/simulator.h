// The lidar simulator: drives robots along their routes in a World, casts
// their lidar beams, integrates wheel odometry with the scenario's error
// model, and hands every measurement, in time order, to a sink (the ROS
// layer turns them into a bag). Deterministic for a scenario and seed.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "flock_slam/geometry/time.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/common/random.h"
#include "flock_slam/sim/scenario.h"
#include "flock_slam/sim/world.h"

namespace flock_slam::sim {

using common::Random;

struct Velocity {
  double linear_mps = 0.0;
  double angular_radps = 0.0;
};

class SimulationSink {
 public:
  virtual ~SimulationSink() = default;
  virtual void on_scan(const RobotConfig& robot, geometry::StampNs stamp,
                       const std::vector<float>& ranges) = 0;
  virtual void on_odometry(const RobotConfig& robot, geometry::StampNs stamp,
                           const geometry::Pose2& odom_pose, const Velocity& velocity) = 0;
  virtual void on_ground_truth(const RobotConfig& robot, geometry::StampNs stamp,
                               const geometry::Pose2& pose, const Velocity& velocity) = 0;
};

struct RendezvousEvent {
  std::string robot_a;
  std::string robot_b;
  geometry::StampNs begin_ns = 0;
  geometry::StampNs end_ns = 0;
  geometry::StampNs closest_ns = 0;
  double closest_distance_m = 0.0;
  bool line_of_sight = false;  // at the closest approach
  geometry::Pose2 pose_a;      // ground truth at the closest approach
  geometry::Pose2 pose_b;
};

struct RobotResult {
  std::string name;
  io::Trajectory ground_truth;  // at every scan stamp
  io::Trajectory odometry;      // odom frame, at every scan stamp
  double distance_m = 0.0;
  int scans = 0;
};

struct SimulationResult {
  geometry::StampNs begin_ns = 0;
  geometry::StampNs end_ns = 0;
  std::vector<RobotResult> robots;
  std::vector<RendezvousEvent> rendezvous;
};

// Throws std::runtime_error naming the robot when a start or a waypoint lies
// in a wall or outside the world.
void check_routes(const Scenario& scenario, const World& world);

// Runs check_routes first; throws std::runtime_error when a robot would drive
// into a wall on the way.
SimulationResult simulate(const Scenario& scenario, const World& world, SimulationSink* sink);

// Simulates one lidar scan at a laser pose (world frame); used by simulate()
// and by the tests.
std::vector<float> simulate_scan(const World& world, const LidarConfig& lidar,
                                 const geometry::Pose2& laser_pose, Random* random);

// The rendezvous file: YAML with the threshold and one entry per event.
void write_rendezvous(const std::string& path, const Scenario& scenario,
                      const SimulationResult& result);

}  // namespace flock_slam::sim
