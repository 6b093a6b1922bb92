// An agent's grid as a flock_slam/TbmMap message and back. What comes from a
// peer is checked before anything is decoded — format version, cell model,
// resolution, declared size, byte count, checksum — and while and after it
// is decoded (decode_map: every cell's masses a distribution; the bounds the
// declared ones);
// a map that fails any check throws std::runtime_error with the reason and
// is never partly applied.
#pragma once

#include <cstdint>
#include <string>

#include "flock_slam/TbmMap.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"

namespace flock_slam::ros_bridge {

struct MapMsgLimits {
  double resolution_m = 0.05;            // the receiver's cell size: a peer's must equal it
  std::uint64_t max_cells = 6000 * 6000;  // declared width × height (300 × 300 m at 5 cm)
  std::size_t max_bytes = 256u << 20;
};

flock_slam::TbmMap to_map_msg(const map::GridMap<map::TbmCell>& map, const std::string& agent_id,
                              std::uint32_t map_version, const std::string& frame_id, const ros::Time& stamp);

map::GridMap<map::TbmCell> from_map_msg(const flock_slam::TbmMap& msg, const MapMsgLimits& limits);

}  // namespace flock_slam::ros_bridge
