// Occupancy images in the map_server format: a YAML file (image, resolution,
// origin, negate, occupied_thresh, free_thresh) beside a PGM image. Used for
// the simulator's worlds and, later, for the maps flock_slam saves. The image's
// first row is the top of the map; origin is the pose of the lower-left pixel.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace flock_slam::io {

enum class CellState : std::uint8_t { kFree, kOccupied, kUnknown };

struct MapImage {
  int width = 0;
  int height = 0;
  double resolution_m = 0.05;
  double origin_x_m = 0.0;
  double origin_y_m = 0.0;
  double origin_yaw_rad = 0.0;
  bool negate = false;
  double occupied_thresh = 0.65;
  double free_thresh = 0.196;
  std::vector<std::uint8_t> pixels;  // row-major, row 0 = top of the map

  std::uint8_t pixel(int column, int row_from_top) const {
    return pixels[static_cast<std::size_t>(row_from_top) * width + column];
  }
  // map_server's trinary interpretation of one pixel.
  CellState state(int column, int row_from_top) const;
};

// Reads the YAML and the image it names (relative to the YAML's folder).
// Throws std::runtime_error naming the file on a missing file, a missing key,
// a non-positive resolution or an image that is not PGM (P2/P5, 8 bit).
MapImage load_map_image(const std::string& yaml_path);

// Reads a PGM (P2 or P5, maxval <= 255). Throws std::runtime_error.
void read_pgm(const std::string& path, int* width, int* height, std::vector<std::uint8_t>* pixels);

// Writes YAML + binary PGM (P5); `pgm_path` is stored relative to the YAML
// when both are in the same folder. Throws std::runtime_error.
void write_map_image(const std::string& yaml_path, const std::string& pgm_path, const MapImage& map);

}  // namespace flock_slam::io
