#include "flock_slam/io/tum.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace flock_slam::io {

std::string format_tum_line(const StampedPose& pose) {
  const double half = 0.5 * pose.pose.theta();
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), "%s %.9f %.9f 0 0 0 %.12f %.12f",
                geometry::format_stamp(pose.stamp_ns).c_str(), pose.pose.x(), pose.pose.y(),
                std::sin(half), std::cos(half));
  return buffer;
}

void write_tum(const std::string& path, const Trajectory& trajectory) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write trajectory file '" + path + "'");
  out << "# timestamp x y z qx qy qz qw\n";
  for (const StampedPose& pose : trajectory) out << format_tum_line(pose) << '\n';
  out.flush();
  if (!out) throw std::runtime_error("error while writing trajectory file '" + path + "'");
}

Trajectory read_tum(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open trajectory file '" + path + "'");
  Trajectory trajectory;
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const std::size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    std::string stamp_text;
    double values[7];
    fields >> stamp_text;
    bool ok = true;
    for (double& value : values) ok = ok && static_cast<bool>(fields >> value);
    std::string extra;
    if (!ok || (fields >> extra)) {
      throw std::runtime_error(path + ":" + std::to_string(line_number) +
                               ": expected 8 numbers 'stamp x y z qx qy qz qw', got '" + line + "'");
    }
    StampedPose pose;
    try {
      pose.stamp_ns = geometry::parse_stamp(stamp_text);
    } catch (const std::invalid_argument& error) {
      throw std::runtime_error(path + ":" + std::to_string(line_number) + ": " + error.what());
    }
    const double norm = std::sqrt(values[3] * values[3] + values[4] * values[4] +
                                  values[5] * values[5] + values[6] * values[6]);
    if (!std::isfinite(values[0]) || !std::isfinite(values[1]) || std::abs(norm - 1.0) > 1e-3) {
      throw std::runtime_error(path + ":" + std::to_string(line_number) +
                               ": non-finite position or a quaternion that is not unit length");
    }
    pose.pose = geometry::Pose2(values[0], values[1],
                                geometry::yaw_from_quaternion(values[3], values[4], values[5], values[6]));
    trajectory.push_back(pose);
  }
  return trajectory;
}

}  // namespace flock_slam::io
