#include "flock_slam/matching/branch_and_bound_matcher.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace flock_slam::matching {
namespace {

int floor_int(double v) { return static_cast<int>(std::floor(v)); }

struct Rotated {
  double theta = 0.0;
  std::vector<int> x, y;  // each point's cell at the window's centre translation
};

struct Node {
  int rotation;
  int u, v;  // lowest translation offset of the node, in cells
  int level;
  double bound;
};

}  // namespace

MatchGrid::MatchGrid(const map::GridMap<map::TbmCell>& map, int levels, int pad_cells)
    : cell_size_m_(map.cell_size_m()) {
  if (levels < 0 || levels > 12) throw std::invalid_argument("MatchGrid: levels must be in [0, 12]");
  const map::CellBounds b = map.bounds();
  if (b.empty()) throw std::invalid_argument("MatchGrid: the map is empty");
  min_x_ = b.min_x - pad_cells;
  min_y_ = b.min_y - pad_cells;
  width_ = b.width() + 2 * pad_cells;
  height_ = b.height() + 2 * pad_cells;
  const std::size_t size = static_cast<std::size_t>(width_) * height_;
  pyramid_.assign(static_cast<std::size_t>(levels) + 1, std::vector<float>(size, 0.0f));
  std::vector<float>& base = pyramid_[0];
  for (int y = b.min_y; y <= b.max_y; ++y) {
    for (int x = b.min_x; x <= b.max_x; ++x) {
      const map::TbmCell& cell = map.at(x, y);
      if (cell.known()) {
        base[static_cast<std::size_t>(y - min_y_) * width_ + (x - min_x_)] = static_cast<float>(cell.probability());
      }
    }
  }
  for (int h = 1; h <= levels; ++h) {
    const int s = 1 << (h - 1);
    const std::vector<float>& below = pyramid_[static_cast<std::size_t>(h) - 1];
    std::vector<float>& level = pyramid_[static_cast<std::size_t>(h)];
    const auto get = [&](int x, int y) {
      return x < width_ && y < height_ ? below[static_cast<std::size_t>(y) * width_ + x] : 0.0f;
    };
    for (int y = 0; y < height_; ++y) {
      for (int x = 0; x < width_; ++x) {
        level[static_cast<std::size_t>(y) * width_ + x] =
            std::max(std::max(get(x, y), get(x + s, y)), std::max(get(x, y + s), get(x + s, y + s)));
      }
    }
  }
}

BranchAndBoundResult branch_and_bound_match(const MatchGrid& grid, const ScanPoints& points,
                                            const geometry::Pose2& prior, const BranchAndBoundConfig& config) {
  BranchAndBoundResult result;
  result.pose = prior;
  if (points.points.empty() || points.weight_sum <= 0.0) return result;
  const int levels = std::min(config.levels, grid.levels());
  const double cell = grid.cell_size_m();
  double reach = 0.0;
  for (const geometry::Point2& p : points.points) reach = std::max(reach, std::hypot(p.x, p.y));
  // One step turns the farthest point by about one cell.
  const double step = config.angular_step_rad > 0.0 ? config.angular_step_rad
                                                     : std::max(1e-3, std::acos(1.0 - cell * cell / (2.0 * reach * reach)));
  const int half_rotations = std::max(0, static_cast<int>(std::ceil(config.window_rotation_rad / step)));
  const int w = static_cast<int>(std::ceil(config.window_translation_m / cell));
  const double inv_weight = 1.0 / points.weight_sum;

  std::vector<Rotated> rotations;
  for (int k = -half_rotations; k <= half_rotations; ++k) {
    // A full turn of window: do not count the same heading twice.
    if (config.window_rotation_rad >= M_PI && k * step >= M_PI) break;
    Rotated r;
    r.theta = prior.theta() + k * step;
    const double c = std::cos(r.theta), s = std::sin(r.theta);
    r.x.reserve(points.points.size());
    r.y.reserve(points.points.size());
    for (const geometry::Point2& p : points.points) {
      r.x.push_back(floor_int((prior.x() + c * p.x - s * p.y) / cell));
      r.y.push_back(floor_int((prior.y() + s * p.x + c * p.y) / cell));
    }
    rotations.push_back(std::move(r));
  }
  result.rotations = static_cast<int>(rotations.size());

  const auto bound = [&](const Rotated& r, int u, int v, int level) {
    double sum = 0.0;
    for (std::size_t i = 0; i < r.x.size(); ++i) sum += points.weights[i] * grid.at(level, r.x[i] + u, r.y[i] + v);
    ++result.nodes;
    return sum * inv_weight;
  };
  double best = -1.0;
  int best_rotation = 0, best_u = 0, best_v = 0;
  double runner_up = -1.0;
  geometry::Pose2 runner_up_pose = prior;
  const auto pose_of = [&](int rotation, int u, int v) {
    return geometry::Pose2(prior.x() + u * cell, prior.y() + v * cell, rotations[static_cast<std::size_t>(rotation)].theta);
  };
  const auto apart = [&](const geometry::Pose2& a, const geometry::Pose2& b) {
    return std::hypot(a.x() - b.x(), a.y() - b.y()) >= config.runner_up_min_distance_m ||
           std::abs(geometry::normalize_angle(a.theta() - b.theta())) >= config.runner_up_min_rotation_rad;
  };
  const auto leaf = [&](const Node& n) {
    if (n.bound > best) {
      const geometry::Pose2 found = pose_of(n.rotation, n.u, n.v);
      if (best >= 0.0 && apart(found, pose_of(best_rotation, best_u, best_v)) && best > runner_up) {
        runner_up = best;
        runner_up_pose = pose_of(best_rotation, best_u, best_v);
      }
      if (runner_up >= 0.0 && !apart(found, runner_up_pose)) runner_up = -1.0;  // it was the same peak
      best = n.bound;
      best_rotation = n.rotation;
      best_u = n.u;
      best_v = n.v;
    } else if (n.bound > runner_up && best >= 0.0 && apart(pose_of(n.rotation, n.u, n.v), pose_of(best_rotation, best_u, best_v))) {
      runner_up = n.bound;
      runner_up_pose = pose_of(n.rotation, n.u, n.v);
    }
  };

  // Depth first, children best bound first.
  std::vector<Node> top;
  const int top_size = 1 << levels;
  for (int rotation = 0; rotation < static_cast<int>(rotations.size()); ++rotation) {
    for (int u = -w; u <= w; u += top_size) {
      for (int v = -w; v <= w; v += top_size) {
        top.push_back({rotation, u, v, levels, bound(rotations[static_cast<std::size_t>(rotation)], u, v, levels)});
      }
    }
  }
  std::sort(top.begin(), top.end(), [](const Node& a, const Node& b) { return a.bound > b.bound; });
  std::vector<Node> stack;
  for (const Node& start : top) {
    if (start.bound <= best) break;
    stack.push_back(start);
    while (!stack.empty()) {
      const Node n = stack.back();
      stack.pop_back();
      if (n.bound <= best) continue;
      if (n.level == 0) {
        leaf(n);
        continue;
      }
      const int half = 1 << (n.level - 1);
      Node children[4];
      int count = 0;
      for (int du : {0, half}) {
        for (int dv : {0, half}) {
          const int u = n.u + du, v = n.v + dv;
          if (u > w || v > w) continue;
          children[count++] = {n.rotation, u, v, n.level - 1,
                               bound(rotations[static_cast<std::size_t>(n.rotation)], u, v, n.level - 1)};
        }
      }
      std::sort(children, children + count, [](const Node& a, const Node& b) { return a.bound < b.bound; });
      for (int i = 0; i < count; ++i) {
        if (children[i].bound > best) stack.push_back(children[i]);
      }
    }
  }
  if (best < 0.0) return result;
  result.pose = pose_of(best_rotation, best_u, best_v);
  result.score = best;
  result.runner_up_score = std::max(0.0, runner_up);
  result.runner_up = runner_up_pose;
  result.ambiguity = best > 0.0 ? result.runner_up_score / best : 1.0;
  return result;
}

}  // namespace flock_slam::matching
