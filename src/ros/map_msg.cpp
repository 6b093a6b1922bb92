#include "flock_slam/ros/map_msg.h"

#include <cmath>
#include <stdexcept>

#include "flock_slam/map/map_file.h"

namespace flock_slam::ros_bridge {
namespace {

[[noreturn]] void reject(const flock_slam::TbmMap& msg, const std::string& why) {
  throw std::runtime_error("map from '" + msg.agent_id + "' (version " + std::to_string(msg.map_version) +
                           ") rejected: " + why);
}

}  // namespace

flock_slam::TbmMap to_map_msg(const map::GridMap<map::TbmCell>& map, const std::string& agent_id,
                              std::uint32_t map_version, const std::string& frame_id, const ros::Time& stamp) {
  flock_slam::TbmMap msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = frame_id;
  msg.agent_id = agent_id;
  msg.map_version = map_version;
  msg.format_version = map::kMapFileVersion;
  msg.cell_model = map::TbmCell::kName;
  msg.resolution_m = map.cell_size_m();
  const map::CellBounds b = map.bounds();
  msg.min_x_cell = b.empty() ? 0 : b.min_x;
  msg.min_y_cell = b.empty() ? 0 : b.min_y;
  msg.width_cells = b.empty() ? 0 : static_cast<std::uint32_t>(b.width());
  msg.height_cells = b.empty() ? 0 : static_cast<std::uint32_t>(b.height());
  msg.data = map::encode_map(map);
  msg.checksum = map::crc32(msg.data.data(), msg.data.size() - 4);
  return msg;
}

map::GridMap<map::TbmCell> from_map_msg(const flock_slam::TbmMap& msg, const MapMsgLimits& limits) {
  if (msg.format_version != map::kMapFileVersion) {
    reject(msg, "format version " + std::to_string(msg.format_version) + ", this build reads " +
                    std::to_string(map::kMapFileVersion));
  }
  if (msg.cell_model != map::TbmCell::kName) reject(msg, "cell model '" + msg.cell_model + "', expected 'tbm'");
  if (!std::isfinite(msg.resolution_m) || std::abs(msg.resolution_m - limits.resolution_m) > 1e-9) {
    reject(msg, "resolution " + std::to_string(msg.resolution_m) + " m, this agent's is " +
                    std::to_string(limits.resolution_m) + " m");
  }
  const std::uint64_t cells = static_cast<std::uint64_t>(msg.width_cells) * msg.height_cells;
  if (cells > limits.max_cells) {
    reject(msg, "declared size " + std::to_string(msg.width_cells) + " x " + std::to_string(msg.height_cells) +
                    " cells is over the limit of " + std::to_string(limits.max_cells));
  }
  if (msg.data.size() > limits.max_bytes) reject(msg, std::to_string(msg.data.size()) + " bytes is over the limit");
  if (msg.data.size() < 8) reject(msg, "truncated (" + std::to_string(msg.data.size()) + " bytes)");
  // The header's checksum must be the one the data ends with; decode_map
  // then checks that against the data (one pass) and every cell's masses.
  const std::size_t body = msg.data.size() - 4;
  std::uint32_t stored = 0;
  for (int i = 0; i < 4; ++i) stored |= static_cast<std::uint32_t>(msg.data[body + i]) << (8 * i);
  if (stored != msg.checksum) reject(msg, "checksum mismatch (header and data disagree)");
  map::GridMap<map::TbmCell> grid(limits.resolution_m);
  try {
    map::decode_map(msg.data, &grid);
  } catch (const std::runtime_error& error) {
    reject(msg, error.what());
  }
  const map::CellBounds b = grid.bounds();
  const bool bounds_match = b.empty() ? msg.width_cells == 0 && msg.height_cells == 0
                                      : b.min_x == msg.min_x_cell && b.min_y == msg.min_y_cell &&
                                            static_cast<std::uint32_t>(b.width()) == msg.width_cells &&
                                            static_cast<std::uint32_t>(b.height()) == msg.height_cells;
  if (!bounds_match) reject(msg, "its cells do not fill the declared bounds");
  return grid;
}

}  // namespace flock_slam::ros_bridge
