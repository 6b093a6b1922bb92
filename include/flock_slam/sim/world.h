// A simulated world: a map_server occupancy image turned into a grid the
// lidar model casts rays into. Occupied pixels (map_server's trinary rule)
// are walls; free and unknown pixels let rays through.
#pragma once

#include <string>
#include <vector>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/io/map_image.h"

namespace flock_slam::sim {

class World {
 public:
  // Throws std::runtime_error if the image has a rotated origin.
  explicit World(const io::MapImage& image);
  static World load(const std::string& yaml_path) { return World(io::load_map_image(yaml_path)); }

  // Distance from `origin` along `angle_rad` (world frame) to the first wall,
  // or +inf when none is met within `max_range_m` or the ray leaves the map.
  double cast_ray(const geometry::Point2& origin, double angle_rad, double max_range_m) const;

  bool is_wall(const geometry::Point2& point) const;
  // True when the straight segment from a to b crosses no wall.
  bool line_of_sight(const geometry::Point2& a, const geometry::Point2& b) const;

  double cell_size_m() const { return cell_size_m_; }
  double min_x() const { return origin_x_m_; }
  double min_y() const { return origin_y_m_; }
  double max_x() const { return origin_x_m_ + width_ * cell_size_m_; }
  double max_y() const { return origin_y_m_ + height_ * cell_size_m_; }

 private:
  bool wall_cell(int ix, int iy) const {
    return ix >= 0 && iy >= 0 && ix < width_ && iy < height_ &&
           walls_[static_cast<std::size_t>(iy) * width_ + ix];
  }

  int width_ = 0;
  int height_ = 0;
  double cell_size_m_ = 0.05;
  double origin_x_m_ = 0.0;
  double origin_y_m_ = 0.0;
  std::vector<bool> walls_;  // row 0 = bottom (y = origin_y)
};

}  // namespace flock_slam::sim
