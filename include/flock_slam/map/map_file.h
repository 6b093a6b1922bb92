// Saving and loading a whole grid ("map.tbm"): every allocated tile with the
// cells' raw state, in a versioned little-endian binary file that ends with a
// CRC-32 of everything before it. A truncated or corrupted file, or one of
// another cell model or version, is rejected with a clear error.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"

namespace flock_slam::map {

constexpr std::uint32_t kMapFileVersion = 1;

std::uint32_t crc32(const std::uint8_t* data, std::size_t size, std::uint32_t crc = 0);

template <typename Cell>
std::vector<std::uint8_t> encode_map(const GridMap<Cell>& map);

// encode_map(map).size(), without encoding (what a map costs to send).
template <typename Cell>
std::size_t encoded_size(const GridMap<Cell>& map);

// Throws std::runtime_error (the message says what is wrong).
template <typename Cell>
void decode_map(const std::vector<std::uint8_t>& bytes, GridMap<Cell>* map);

template <typename Cell>
void save_map_file(const std::string& path, const GridMap<Cell>& map);

template <typename Cell>
GridMap<Cell> load_map_file(const std::string& path);

}  // namespace flock_slam::map
