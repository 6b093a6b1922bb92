// What a saved map resumes from, beside <prefix>.tbm in <prefix>.resume.yaml:
// written by flock_slam_node's autosave, read by it (~resume, ~load_map) and
// by any offline tool that continues a map. ROS-free.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "flock_slam/geometry/pose2.h"

namespace flock_slam::slam {

struct ResumeState {
  std::uint32_t map_version = 0;
  std::uint32_t map_crc32 = 0;  // of the .tbm written with it (stored_crc)
  geometry::Pose2 pose;         // base_link in the map at the last scan
  std::optional<geometry::Pose2> map_to_odom;
};

// Atomically (a reader never sees half a file); full double precision.
void write_resume_state(const std::string& path, const ResumeState& state);
// Throws std::runtime_error naming the file: unreadable, a key missing, a pose not finite.
ResumeState read_resume_state(const std::string& path);

}  // namespace flock_slam::slam
