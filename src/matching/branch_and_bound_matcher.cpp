#include "flock_slam/matching/branch_and_bound_matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace flock_slam::matching {

bool poses_apart(const geometry::Pose2& a, const geometry::Pose2& b, double min_distance_m, double min_rotation_rad) {
  return std::hypot(a.x() - b.x(), a.y() - b.y()) >= min_distance_m ||
         std::abs(geometry::normalize_angle(a.theta() - b.theta())) >= min_rotation_rad;
}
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

static int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

MatchGrid::MatchGrid(const map::GridMap<map::TbmCell>& map, int levels, int pad_cells, int coarsen, float unknown)
    : cell_size_m_(map.cell_size_m() * coarsen) {
  if (levels < 0 || levels > 12) throw std::invalid_argument("MatchGrid: levels must be in [0, 12]");
  if (coarsen < 1 || coarsen > 16) throw std::invalid_argument("MatchGrid: coarsen must be in [1, 16]");
  const map::CellBounds b = map.bounds();
  if (b.empty()) throw std::invalid_argument("MatchGrid: the map is empty");
  const int cmin_x = floor_div(b.min_x, coarsen), cmin_y = floor_div(b.min_y, coarsen);
  const int cmax_x = floor_div(b.max_x, coarsen), cmax_y = floor_div(b.max_y, coarsen);
  min_x_ = cmin_x - pad_cells;
  min_y_ = cmin_y - pad_cells;
  width_ = cmax_x - cmin_x + 1 + 2 * pad_cells;
  height_ = cmax_y - cmin_y + 1 + 2 * pad_cells;
  const std::size_t size = static_cast<std::size_t>(width_) * height_;
  pyramid_.assign(static_cast<std::size_t>(levels) + 1, std::vector<std::uint8_t>(size, 0));
  const auto quantised = [](double p) {
    return static_cast<std::uint8_t>(std::lround(std::clamp(p, 0.0, 1.0) * 255.0));
  };
  const std::uint8_t unknown_q = quantised(unknown);
  std::vector<std::uint8_t>& base = pyramid_[0];
  for (int y = b.min_y; y <= b.max_y; ++y) {
    const std::size_t row = static_cast<std::size_t>(floor_div(y, coarsen) - min_y_) * width_;
    for (int x = b.min_x; x <= b.max_x; ++x) {
      const map::TbmCell& cell = map.at(x, y);
      std::uint8_t& v = base[row + static_cast<std::size_t>(floor_div(x, coarsen) - min_x_)];
      v = std::max(v, cell.known() ? quantised(cell.probability()) : unknown_q);
    }
  }
  for (int h = 1; h <= levels; ++h) {
    const int s = 1 << (h - 1);
    const std::vector<std::uint8_t>& below = pyramid_[static_cast<std::size_t>(h) - 1];
    std::vector<std::uint8_t>& level = pyramid_[static_cast<std::size_t>(h)];
    const auto get = [&](int x, int y) -> std::uint8_t {
      return x < width_ && y < height_ ? below[static_cast<std::size_t>(y) * width_ + x] : 0;
    };
    for (int y = 0; y < height_; ++y) {
      for (int x = 0; x < width_; ++x) {
        level[static_cast<std::size_t>(y) * width_ + x] =
            std::max(std::max(get(x, y), get(x + s, y)), std::max(get(x, y + s), get(x + s, y + s)));
      }
    }
  }
}

namespace {

// One branch-and-bound search over the prepared rotations: the best leaf
// scoring above `threshold` that `allowed` accepts.
struct Search {
  const MatchGrid& grid;
  const ScanPoints& points;
  const std::vector<Rotated>& rotations;
  int levels, w;
  double inv_weight;
  // The ring, in cells of the grid relative to the window's centre
  // translation (squared radii; an unbounded ring: `ringed` false).
  bool ringed = false;
  double ring_cx = 0.0, ring_cy = 0.0, ring_min_sq = 0.0, ring_max_sq = 0.0;
  long nodes = 0;

  // Whether some translation of the node's square [u, u + 2^level) ×
  // [v, v + 2^level) (cells, inclusive of its lowest corner) can lie in the ring.
  bool in_ring(int u, int v, int level) const {
    if (!ringed) return true;
    const double hi = (1 << level) - 1;
    const double x0 = u - ring_cx, x1 = u + hi - ring_cx, y0 = v - ring_cy, y1 = v + hi - ring_cy;
    const double nx = x0 > 0.0 ? x0 : (x1 < 0.0 ? x1 : 0.0), ny = y0 > 0.0 ? y0 : (y1 < 0.0 ? y1 : 0.0);
    const double fx = std::max(std::abs(x0), std::abs(x1)), fy = std::max(std::abs(y0), std::abs(y1));
    return nx * nx + ny * ny <= ring_max_sq && fx * fx + fy * fy >= ring_min_sq;
  }

  double bound(const Rotated& r, int u, int v, int level) {
    double sum = 0.0;
    const std::size_t n = r.x.size();
    for (std::size_t i = 0; i < n; ++i) sum += points.weights[i] * grid.at(level, r.x[i] + u, r.y[i] + v);
    ++nodes;
    return sum * inv_weight;
  }

  // `on_leaf(node)` is called for every leaf above the current threshold and
  // returns the new threshold.
  template <typename OnLeaf>
  void run(double threshold, OnLeaf&& on_leaf) {
    std::vector<Node> top;
    const int top_size = 1 << levels;
    for (int rotation = 0; rotation < static_cast<int>(rotations.size()); ++rotation) {
      for (int u = -w; u <= w; u += top_size) {
        for (int v = -w; v <= w; v += top_size) {
          if (!in_ring(u, v, levels)) continue;
          top.push_back({rotation, u, v, levels, bound(rotations[static_cast<std::size_t>(rotation)], u, v, levels)});
        }
      }
    }
    std::sort(top.begin(), top.end(), [](const Node& a, const Node& b) { return a.bound > b.bound; });
    std::vector<Node> stack;
    for (const Node& start : top) {
      if (start.bound <= threshold) break;
      stack.push_back(start);
      while (!stack.empty()) {
        const Node n = stack.back();
        stack.pop_back();
        if (n.bound <= threshold) continue;
        if (n.level == 0) {
          threshold = on_leaf(n, threshold);
          continue;
        }
        const int half = 1 << (n.level - 1);
        Node children[4];
        int count = 0;
        for (int du : {0, half}) {
          for (int dv : {0, half}) {
            const int u = n.u + du, v = n.v + dv;
            if (u > w || v > w || !in_ring(u, v, n.level - 1)) continue;
            children[count++] = {n.rotation, u, v, n.level - 1,
                                 bound(rotations[static_cast<std::size_t>(n.rotation)], u, v, n.level - 1)};
          }
        }
        // Ascending, so that the best child is popped first (at most 4: insertion sort).
        for (int i = 1; i < count; ++i) {
          for (int j = i; j > 0 && children[j].bound < children[j - 1].bound; --j) std::swap(children[j], children[j - 1]);
        }
        for (int i = 0; i < count; ++i) {
          if (children[i].bound > threshold) stack.push_back(children[i]);
        }
      }
    }
  }
};

}  // namespace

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

  const auto pose_of = [&](const Node& n) {
    return geometry::Pose2(prior.x() + n.u * cell, prior.y() + n.v * cell,
                           rotations[static_cast<std::size_t>(n.rotation)].theta);
  };
  const auto apart = [&](const geometry::Pose2& a, const geometry::Pose2& b) {
    return poses_apart(a, b, config.runner_up_min_distance_m, config.runner_up_min_rotation_rad);
  };
  Search search{grid, points, rotations, levels, w, 1.0 / points.weight_sum};
  if (config.ring_min_m > 0.0 || std::isfinite(config.ring_max_m)) {
    if (!(config.ring_min_m <= config.ring_max_m)) return result;  // an empty ring: nothing to find
    search.ringed = true;
    search.ring_cx = (config.ring_x - prior.x()) / cell;
    search.ring_cy = (config.ring_y - prior.y()) / cell;
    const double lo = std::max(0.0, config.ring_min_m) / cell, hi = config.ring_max_m / cell;
    search.ring_min_sq = lo * lo;
    search.ring_max_sq = hi * hi;
  }
  double best = -1.0;
  geometry::Pose2 best_pose = prior;
  double runner_up = -1.0;
  geometry::Pose2 runner_up_pose = prior;
  // The first search: the best, and on the way the best leaf it met apart from it.
  search.run(config.min_score > 0.0 ? config.min_score : -1.0, [&](const Node& n, double threshold) {
    const geometry::Pose2 found = pose_of(n);
    if (n.bound > best) {
      if (best >= 0.0 && apart(found, best_pose) && best > runner_up) {
        runner_up = best;
        runner_up_pose = best_pose;
      }
      if (runner_up >= 0.0 && !apart(found, runner_up_pose)) runner_up = -1.0;  // it was the same peak
      best = n.bound;
      best_pose = found;
      return best;
    }
    if (n.bound > runner_up && best >= 0.0 && apart(found, best_pose)) {
      runner_up = n.bound;
      runner_up_pose = found;
    }
    return threshold;
  });
  result.nodes = search.nodes;
  if (best < 0.0) return result;
  result.found = true;
  if (config.exact_runner_up_share > 0.0) {
    // The second search: every peak apart from the best above the share;
    // nodes that cannot reach it are cut.
    const double floor = config.exact_runner_up_share * best;
    std::vector<BranchAndBoundResult::Candidate>& peaks = result.candidates;
    const int most = std::max(1, config.runner_up_candidates);
    search.run(floor, [&](const Node& n, double threshold) {
      const geometry::Pose2 found = pose_of(n);
      if (!apart(found, best_pose)) return threshold;
      for (BranchAndBoundResult::Candidate& c : peaks) {
        if (!apart(found, c.pose)) {
          if (n.bound > c.score) c = {found, n.bound};
          return threshold;
        }
      }
      peaks.push_back({found, n.bound});
      return static_cast<int>(peaks.size()) >= most ? std::numeric_limits<double>::infinity() : threshold;
    });
    for (const BranchAndBoundResult::Candidate& c : peaks) {
      if (c.score > runner_up) runner_up = c.score, runner_up_pose = c.pose;
    }
  }
  result.pose = best_pose;
  result.score = best;
  result.runner_up_score = std::max(0.0, runner_up);
  result.runner_up = runner_up_pose;
  result.ambiguity = best > 0.0 ? result.runner_up_score / best : 1.0;
  result.nodes = search.nodes;
  return result;
}

}  // namespace flock_slam::matching
