// The relative-pose matcher of the flock (method.md §4): where, in a whole
// map, does a scan fit, searched exhaustively over a wide window (default
// ±5 m, ±π) around a prior. Branch and bound over translations, one rotation
// at a time: a node covers a square of 2^h × 2^h translations, and its bound
// — the weighted mean of the best cell each point can reach from the square —
// comes from a max-pooled copy of the occupancy grid, so that a node whose
// bound is below the best score found cannot hold anything better and is
// cut. The result is the best discretised pose in the window (exact for the
// grid and steps, no sampling), a runner-up clearly apart from it, and their
// ratio as the ambiguity.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/matching/scan_points.h"

namespace flock_slam::matching {

// Whether two poses are distinct peaks: at least min_distance_m apart or
// turned at least min_rotation_rad (what "a runner-up apart from the best" means).
bool poses_apart(const geometry::Pose2& a, const geometry::Pose2& b, double min_distance_m, double min_rotation_rad);

struct BranchAndBoundConfig {
  double window_translation_m = 5.0;    // ± around the prior, in x and y
  double window_rotation_rad = 3.141592653589793;  // ± around the prior
  int levels = 6;                       // the coarsest node covers 2^levels cells a side
  double angular_step_rad = 0.0;        // 0: from the scan's reach, one cell at its farthest point
  double runner_up_min_distance_m = 0.5;    // a runner-up is at least this far from the best ...
  double runner_up_min_rotation_rad = 0.2;  // ... or turned at least this much
  // > 0: a second search collects the peaks apart from the best (and from
  // each other, each the best leaf of its peak) scoring at least this share
  // of it, up to runner_up_candidates (reaching the count stops it), for the
  // caller to compare at a finer resolution; the runner-up is then exact
  // whenever it reaches the share. 0: the runner-up is only the best such
  // pose the first search happened to reach, a lower bound.
  double exact_runner_up_share = 0.0;
  int runner_up_candidates = 8;
  // Only poses scoring above this are searched for: nothing better means no
  // result (score 0), found fast, since the bounds cut almost everything.
  double min_score = 0.0;
  // Only translations whose distance from (ring_x, ring_y) (map frame) lies
  // in [ring_min_m, ring_max_m]: a node whose square of translations lies
  // wholly inside the inner circle or outside the outer one is cut before
  // its bound is computed
  // (a measured range between two robots, flock's relative pose). The
  // default ring holds every translation.
  double ring_x = 0.0, ring_y = 0.0;
  double ring_min_m = 0.0;
  double ring_max_m = std::numeric_limits<double>::infinity();
};

struct BranchAndBoundResult {
  geometry::Pose2 pose;
  double score = 0.0;            // weighted mean occupancy at `pose`, nearest cell
  double runner_up_score = 0.0;  // the best pose found apart from `pose` (a lower bound of the true one)
  geometry::Pose2 runner_up;
  double ambiguity = 0.0;        // runner_up_score / score
  bool found = false;            // a pose above min_score
  struct Candidate {
    geometry::Pose2 pose;
    double score = 0.0;
  };
  std::vector<Candidate> candidates;  // exact_runner_up_share > 0: the peaks apart above the share
  long nodes = 0;                // bound evaluations
  int rotations = 0;
};

// The map's occupancy over a window, and its max-pooled pyramid: level h
// holds, at (x, y), the largest probability in the 2^h × 2^h block whose
// lowest corner is (x, y). Built once per map and reused for every scan.
// A cell is one byte, the probability in 255ths (rounded): a quarter of
// floats, and every level is still the exact maximum of the level below, so
// the bounds stay bounds of the (quantised) scores.
class MatchGrid {
 public:
  // Covers the map's known cells, padded by `pad_cells` (of this grid) on
  // every side. With `coarsen` > 1 a cell of this grid is the max-pooled
  // block of coarsen × coarsen map cells: a cheaper search whose scores
  // bound the full-resolution ones from above. Cells never observed (inside
  // the map's tiles) score `unknown`: 0 makes only walls count; a little
  // above lets a query reach past what this map has seen.
  MatchGrid(const map::GridMap<map::TbmCell>& map, int levels, int pad_cells, int coarsen = 1, float unknown = 0.0f);
  double cell_size_m() const { return cell_size_m_; }
  std::size_t bytes() const { return pyramid_.size() * static_cast<std::size_t>(width_) * height_; }
  int levels() const { return static_cast<int>(pyramid_.size()) - 1; }
  // Level h at cell (x, y) of the map's frame; 0 outside.
  float at(int level, int x, int y) const {
    x -= min_x_;
    y -= min_y_;
    if (x < 0 || y < 0 || x >= width_ || y >= height_) return 0.0f;
    return kUnit * pyramid_[static_cast<std::size_t>(level)][static_cast<std::size_t>(y) * width_ + x];
  }

 private:
  static constexpr float kUnit = 1.0f / 255.0f;
  double cell_size_m_;
  int min_x_ = 0, min_y_ = 0, width_ = 0, height_ = 0;
  std::vector<std::vector<std::uint8_t>> pyramid_;
};

BranchAndBoundResult branch_and_bound_match(const MatchGrid& grid, const ScanPoints& points,
                                            const geometry::Pose2& prior, const BranchAndBoundConfig& config);

}  // namespace flock_slam::matching
