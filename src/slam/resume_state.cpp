#include "flock_slam/slam/resume_state.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "flock_slam/map/map_file.h"

namespace flock_slam::slam {
namespace {

void emit_pose(YAML::Emitter* out, const char* key, const geometry::Pose2& p) {
  *out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq << p.x() << p.y() << p.theta()
       << YAML::EndSeq;
}

}  // namespace

void write_resume_state(const std::string& path, const ResumeState& state) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);  // bit for bit back
  out << YAML::Comment("flock_slam: what the map beside this file resumes from") << YAML::Newline;
  out << YAML::BeginMap;
  out << YAML::Key << "map_version" << YAML::Value << state.map_version;
  out << YAML::Key << "map_crc32" << YAML::Value << state.map_crc32;
  emit_pose(&out, "pose", state.pose);
  if (state.map_to_odom) emit_pose(&out, "map_to_odom", *state.map_to_odom);
  out << YAML::EndMap;
  std::string text = out.c_str();
  text += "\n";
  map::write_file_atomic(path, std::vector<std::uint8_t>(text.begin(), text.end()));
}

ResumeState read_resume_state(const std::string& path) {
  ResumeState state;
  try {
    const YAML::Node root = YAML::LoadFile(path);
    const auto pose = [&](const char* key) {
      const YAML::Node v = root[key];
      if (!v.IsSequence() || v.size() != 3) throw std::runtime_error(std::string(key) + " is not [x, y, theta]");
      const geometry::Pose2 p(v[0].as<double>(), v[1].as<double>(), v[2].as<double>());
      if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.theta())) {
        throw std::runtime_error(std::string(key) + " is not finite");
      }
      return p;
    };
    state.map_version = root["map_version"].as<std::uint32_t>();
    state.map_crc32 = root["map_crc32"].as<std::uint32_t>();
    state.pose = pose("pose");
    if (root["map_to_odom"]) state.map_to_odom = pose("map_to_odom");
  } catch (const std::exception& error) {
    throw std::runtime_error("'" + path + "': " + error.what());
  }
  return state;
}

}  // namespace flock_slam::slam
