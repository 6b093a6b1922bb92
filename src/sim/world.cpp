#include "flock_slam/sim/world.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace flock_slam::sim {

World::World(const io::MapImage& image)
    : width_(image.width),
      height_(image.height),
      cell_size_m_(image.resolution_m),
      origin_x_m_(image.origin_x_m),
      origin_y_m_(image.origin_y_m),
      walls_(static_cast<std::size_t>(image.width) * image.height, false) {
  if (std::abs(image.origin_yaw_rad) > 1e-9) {
    throw std::runtime_error("world maps with a rotated origin are not supported");
  }
  for (int row = 0; row < height_; ++row) {
    for (int column = 0; column < width_; ++column) {
      walls_[static_cast<std::size_t>(height_ - 1 - row) * width_ + column] =
          image.state(column, row) == io::CellState::kOccupied;
    }
  }
}

bool World::is_wall(const geometry::Point2& point) const {
  const int ix = static_cast<int>(std::floor((point.x - origin_x_m_) / cell_size_m_));
  const int iy = static_cast<int>(std::floor((point.y - origin_y_m_) / cell_size_m_));
  return wall_cell(ix, iy);
}

// Amanatides & Woo grid traversal: visits every cell the ray crosses, in
// order, and returns the ray parameter at which it enters the first wall.
double World::cast_ray(const geometry::Point2& origin, double angle_rad, double max_range_m) const {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double gx = (origin.x - origin_x_m_) / cell_size_m_;
  const double gy = (origin.y - origin_y_m_) / cell_size_m_;
  int ix = static_cast<int>(std::floor(gx));
  int iy = static_cast<int>(std::floor(gy));
  if (wall_cell(ix, iy)) return 0.0;
  const double dx = std::cos(angle_rad);
  const double dy = std::sin(angle_rad);
  const int step_x = dx > 0 ? 1 : -1;
  const int step_y = dy > 0 ? 1 : -1;
  // Ray parameters are in cells; converted to metres at the end.
  const double t_delta_x = dx != 0.0 ? std::abs(1.0 / dx) : kInf;
  const double t_delta_y = dy != 0.0 ? std::abs(1.0 / dy) : kInf;
  double t_max_x = dx != 0.0 ? ((dx > 0 ? (ix + 1 - gx) : (gx - ix)) * t_delta_x) : kInf;
  double t_max_y = dy != 0.0 ? ((dy > 0 ? (iy + 1 - gy) : (gy - iy)) * t_delta_y) : kInf;
  const double max_t = max_range_m / cell_size_m_;
  while (true) {
    double t_enter;
    if (t_max_x < t_max_y) {
      t_enter = t_max_x;
      t_max_x += t_delta_x;
      ix += step_x;
    } else {
      t_enter = t_max_y;
      t_max_y += t_delta_y;
      iy += step_y;
    }
    if (t_enter > max_t) return kInf;
    if (ix < 0 || iy < 0 || ix >= width_ || iy >= height_) return kInf;
    if (walls_[static_cast<std::size_t>(iy) * width_ + ix]) return t_enter * cell_size_m_;
  }
}

bool World::line_of_sight(const geometry::Point2& a, const geometry::Point2& b) const {
  const double distance = std::hypot(b.x - a.x, b.y - a.y);
  if (distance == 0.0) return !is_wall(a);
  return !(cast_ray(a, std::atan2(b.y - a.y, b.x - a.x), distance) <= distance);
}

}  // namespace flock_slam::sim
