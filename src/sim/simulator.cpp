#include "flock_slam/sim/simulator.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace flock_slam::sim {
namespace {

using geometry::Point2;
using geometry::Pose2;
using geometry::StampNs;

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double clamp_step(double current, double target, double max_change) {
  return current + std::clamp(target - current, -max_change, max_change);
}

// One robot's evolving state; the controller drives it along its route.
struct RobotState {
  const RobotConfig* config = nullptr;
  Pose2 truth;
  Pose2 odom;
  double v_mps = 0.0;
  double w_radps = 0.0;
  double odom_v_mps = 0.0;
  double odom_w_radps = 0.0;
  std::size_t waypoint = 0;
  int lap = 0;
  double pause_left_s = 0.0;
  bool arrived = false;  // at the current waypoint, pausing
  bool done = false;
  Random motion_random{0};
  Random lidar_random{0};
  RobotResult result;

  const Waypoint& target() const { return config->route[waypoint]; }
  bool last_waypoint() const {
    return lap + 1 >= config->laps && waypoint + 1 >= config->route.size();
  }
  const Waypoint& next_after_target() const {
    return config->route[(waypoint + 1) % config->route.size()];
  }
};

void control(RobotState* robot, double elapsed_s, double dt_s) {
  const RobotConfig& config = *robot->config;
  double v_target = 0.0;
  double w_target = 0.0;
  if (!robot->done && elapsed_s >= config.start_delay_s) {
    if (robot->arrived) {
      robot->pause_left_s -= dt_s;
      if (robot->pause_left_s <= 0.0) {
        robot->arrived = false;
        if (robot->last_waypoint()) {
          robot->done = true;
        } else if (++robot->waypoint == config.route.size()) {
          robot->waypoint = 0;
          ++robot->lap;
        }
      }
    } else {
      const Waypoint& target = robot->target();
      const double dx = target.x_m - robot->truth.x();
      const double dy = target.y_m - robot->truth.y();
      const double distance = std::hypot(dx, dy);
      double turn_at_target = 0.0;
      if (!robot->last_waypoint()) {
        const Waypoint& next = robot->next_after_target();
        turn_at_target = geometry::normalize_angle(std::atan2(next.y_m - target.y_m, next.x_m - target.x_m) -
                                                   std::atan2(dy, dx));
      }
      const bool stop_at_target = target.pause_s > 0.0 || robot->last_waypoint() ||
                                  std::abs(turn_at_target) > config.turn_in_place_rad;
      const double reach_m = stop_at_target ? 0.03 : 0.15;
      if (distance < reach_m) {
        robot->arrived = true;
        robot->pause_left_s = target.pause_s;
      } else {
        const double heading_error = geometry::normalize_angle(std::atan2(dy, dx) - robot->truth.theta());
        if (std::abs(heading_error) > config.turn_in_place_rad && robot->v_mps < 0.05) {
          // Stopped and facing away: turn in place, braking into the heading.
          w_target = std::copysign(
              std::min(config.angular_speed_radps,
                       std::sqrt(2.0 * config.angular_accel_radps2 * std::abs(heading_error))),
              heading_error);
        } else if (std::abs(heading_error) > config.turn_in_place_rad) {
          w_target = 0.0;  // brake first, then turn
        } else {
          v_target = config.linear_speed_mps * std::max(0.0, std::cos(heading_error));
          if (stop_at_target) {
            v_target = std::min(v_target, std::max(0.05, std::sqrt(2.0 * config.linear_accel_mps2 *
                                                                  std::max(0.0, distance - reach_m))));
          }
          w_target = std::clamp(3.0 * heading_error, -config.angular_speed_radps, config.angular_speed_radps);
        }
      }
    }
  }
  robot->v_mps = clamp_step(robot->v_mps, v_target, config.linear_accel_mps2 * dt_s);
  robot->w_radps = clamp_step(robot->w_radps, w_target, config.angular_accel_radps2 * dt_s);
}

Pose2 integrate(const Pose2& pose, double ds, double dtheta) {
  const double mid = pose.theta() + 0.5 * dtheta;
  return Pose2(pose.x() + ds * std::cos(mid), pose.y() + ds * std::sin(mid), pose.theta() + dtheta);
}

void move(RobotState* robot, double dt_s, const World& world, StampNs stamp) {
  const OdometryConfig& error = robot->config->odometry;
  const double ds = robot->v_mps * dt_s;
  const double dtheta = robot->w_radps * dt_s;
  Random& random = robot->motion_random;
  // Always two draws per step, so the stream does not depend on the motion.
  const double n_t = random.gaussian();
  const double n_r = random.gaussian();
  const double ds_odom = ds * (1.0 + error.scale_error) +
                         n_t * error.translation_noise_m_per_sqrt_m * std::sqrt(std::abs(ds));
  const double rot_var = error.rotation_noise_rad_per_sqrt_rad * error.rotation_noise_rad_per_sqrt_rad *
                             std::abs(dtheta) +
                         error.rotation_noise_rad_per_sqrt_m * error.rotation_noise_rad_per_sqrt_m * std::abs(ds);
  const double dtheta_odom = dtheta * (1.0 + error.angular_scale_error) +
                             error.heading_bias_rad_per_m * std::abs(ds) + n_r * std::sqrt(rot_var);
  robot->truth = integrate(robot->truth, ds, dtheta);
  robot->odom = integrate(robot->odom, ds_odom, dtheta_odom);
  robot->odom_v_mps = ds_odom / dt_s;
  robot->odom_w_radps = dtheta_odom / dt_s;
  robot->result.distance_m += std::abs(ds);
  if (world.is_wall({robot->truth.x(), robot->truth.y()})) {
    std::ostringstream message;
    message << robot->config->name << " drove into a wall at " << robot->truth << " (t = "
            << geometry::format_stamp(stamp) << " s); check its route";
    throw std::runtime_error(message.str());
  }
}

StampNs period_ns(double rate_hz) { return geometry::from_seconds(1.0 / rate_hz); }

}  // namespace

std::vector<float> simulate_scan(const World& world, const LidarConfig& lidar, const Pose2& laser_pose,
                                 Random* random) {
  std::vector<float> ranges(static_cast<std::size_t>(lidar.beams));
  const Point2 origin{laser_pose.x(), laser_pose.y()};
  const double increment = lidar.angle_increment_rad();
  for (int i = 0; i < lidar.beams; ++i) {
    const double angle = laser_pose.theta() + lidar.angle_min_rad() + i * increment;
    const double noise = random->gaussian(lidar.noise_std_m);
    const bool dropped = random->uniform() < lidar.no_return_probability;
    const double distance = world.cast_ray(origin, angle, lidar.range_max_m);
    double range = std::numeric_limits<double>::infinity();
    if (!dropped && std::isfinite(distance)) {
      range = distance + noise;
      if (lidar.quantum_m > 0.0) range = std::round(range / lidar.quantum_m) * lidar.quantum_m;
      if (range >= lidar.range_max_m) range = std::numeric_limits<double>::infinity();
      range = std::max(range, 0.0);
    }
    ranges[static_cast<std::size_t>(i)] = static_cast<float>(range);
  }
  return ranges;
}

void check_routes(const Scenario& scenario, const World& world) {
  const auto outside = [&world](double x, double y) {
    return world.is_wall({x, y}) || x < world.min_x() || x > world.max_x() || y < world.min_y() ||
           y > world.max_y();
  };
  for (const RobotConfig& robot : scenario.robots) {
    if (outside(robot.start.x(), robot.start.y())) {
      throw std::runtime_error(robot.name + " starts inside a wall or outside the world");
    }
    for (std::size_t k = 0; k < robot.route.size(); ++k) {
      const Waypoint& w = robot.route[k];
      if (outside(w.x_m, w.y_m)) {
        throw std::runtime_error(robot.name + ": waypoint " + std::to_string(k) + " (" + std::to_string(w.x_m) +
                                 ", " + std::to_string(w.y_m) + ") is in a wall or outside the world");
      }
    }
  }
}

SimulationResult simulate(const Scenario& scenario, const World& world, SimulationSink* sink) {
  check_routes(scenario, world);
  std::vector<RobotState> robots(scenario.robots.size());
  for (std::size_t i = 0; i < robots.size(); ++i) {
    RobotState& robot = robots[i];
    robot.config = &scenario.robots[i];
    robot.truth = robot.config->start;
    robot.result.name = robot.config->name;
    robot.motion_random = Random(splitmix64(scenario.seed * 1000003ULL + 2 * i));
    robot.lidar_random = Random(splitmix64(scenario.seed * 1000003ULL + 2 * i + 1));
  }

  const StampNs dt_ns = period_ns(scenario.physics_rate_hz);
  const double dt_s = geometry::to_seconds(dt_ns);
  const StampNs begin = geometry::from_seconds(scenario.start_time_s);
  const StampNs max_steps = geometry::from_seconds(scenario.duration_s) / dt_ns;
  const StampNs rendezvous_every = period_ns(1.0 / scenario.rendezvous_sample_s) / dt_ns;

  SimulationResult result;
  result.begin_ns = begin;
  struct OpenEvent {
    bool active = false;
    RendezvousEvent event;
  };
  std::vector<OpenEvent> open(robots.size() * robots.size());

  StampNs step = 0;
  for (; step <= max_steps; ++step) {
    const StampNs stamp = begin + step * dt_ns;
    const double elapsed_s = geometry::to_seconds(step * dt_ns);
    for (RobotState& robot : robots) {
      const RobotConfig& config = *robot.config;
      if (step % (period_ns(config.odometry.rate_hz) / dt_ns) == 0) {
        sink->on_ground_truth(config, stamp, robot.truth, {robot.v_mps, robot.w_radps});
        sink->on_odometry(config, stamp, robot.odom, {robot.odom_v_mps, robot.odom_w_radps});
      }
      if (step % (period_ns(config.lidar.rate_hz) / dt_ns) == 0) {
        sink->on_scan(config, stamp,
                      simulate_scan(world, config.lidar, robot.truth * config.lidar.mount, &robot.lidar_random));
        robot.result.ground_truth.push_back({stamp, robot.truth});
        robot.result.odometry.push_back({stamp, robot.odom});
        ++robot.result.scans;
      }
    }
    if (step % rendezvous_every == 0) {
      for (std::size_t a = 0; a < robots.size(); ++a) {
        for (std::size_t b = a + 1; b < robots.size(); ++b) {
          const Pose2& pa = robots[a].truth;
          const Pose2& pb = robots[b].truth;
          const double distance = std::hypot(pa.x() - pb.x(), pa.y() - pb.y());
          OpenEvent& slot = open[a * robots.size() + b];
          if (distance <= scenario.rendezvous_distance_m) {
            if (!slot.active) {
              slot.active = true;
              slot.event = RendezvousEvent();
              slot.event.robot_a = robots[a].config->name;
              slot.event.robot_b = robots[b].config->name;
              slot.event.begin_ns = stamp;
              slot.event.closest_distance_m = std::numeric_limits<double>::infinity();
            }
            slot.event.end_ns = stamp;
            if (distance < slot.event.closest_distance_m) {
              slot.event.closest_distance_m = distance;
              slot.event.closest_ns = stamp;
              slot.event.pose_a = pa;
              slot.event.pose_b = pb;
              slot.event.line_of_sight = world.line_of_sight({pa.x(), pa.y()}, {pb.x(), pb.y()});
            }
          } else if (slot.active) {
            slot.active = false;
            result.rendezvous.push_back(slot.event);
          }
        }
      }
    }
    const bool all_done = std::all_of(robots.begin(), robots.end(), [](const RobotState& r) {
      return r.done && std::abs(r.v_mps) < 1e-9 && std::abs(r.w_radps) < 1e-9;
    });
    if (all_done) break;
    for (RobotState& robot : robots) {
      control(&robot, elapsed_s, dt_s);
      move(&robot, dt_s, world, stamp);
    }
  }
  result.end_ns = begin + std::min(step, max_steps) * dt_ns;
  for (OpenEvent& slot : open) {
    if (slot.active) result.rendezvous.push_back(slot.event);
  }
  std::sort(result.rendezvous.begin(), result.rendezvous.end(),
            [](const RendezvousEvent& x, const RendezvousEvent& y) { return x.begin_ns < y.begin_ns; });
  for (RobotState& robot : robots) result.robots.push_back(std::move(robot.result));
  return result;
}

void write_rendezvous(const std::string& path, const Scenario& scenario, const SimulationResult& result) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write rendezvous file '" + path + "'");
  out.precision(6);
  out << std::fixed;
  out << "# Times (s) at which two simulated robots were within distance_m of each other.\n"
      << "# Poses are ground truth (world frame) at the closest approach: [x_m, y_m, yaw_rad].\n"
      << "distance_m: " << scenario.rendezvous_distance_m << "\n"
      << "events:\n";
  if (result.rendezvous.empty()) out << "  []\n";
  for (const RendezvousEvent& e : result.rendezvous) {
    out << "  - robots: [" << e.robot_a << ", " << e.robot_b << "]\n"
        << "    begin: " << geometry::format_stamp(e.begin_ns) << "\n"
        << "    end: " << geometry::format_stamp(e.end_ns) << "\n"
        << "    closest: " << geometry::format_stamp(e.closest_ns) << "\n"
        << "    closest_distance_m: " << e.closest_distance_m << "\n"
        << "    line_of_sight: " << (e.line_of_sight ? "true" : "false") << "\n"
        << "    pose_a: [" << e.pose_a.x() << ", " << e.pose_a.y() << ", " << e.pose_a.theta() << "]\n"
        << "    pose_b: [" << e.pose_b.x() << ", " << e.pose_b.y() << ", " << e.pose_b.theta() << "]\n";
  }
  if (!out) throw std::runtime_error("error while writing rendezvous file '" + path + "'");
}

}  // namespace flock_slam::sim
