// How well a scan fits a map at a pose (method.md §2.2, eq. 3.1): the
// weighted mean occupancy probability of the cells the scan's points fall
// in, optionally bilinearly interpolated between cell centres so the score
// varies smoothly below the cell size. The matchers maximise it.
//
// This is the innermost loop of the per-scan step (docs/benchmarks.md,
// "Speed"): the interpolation runs on the cells' 16-bit fixed-point
// probabilities and is scaled once per scan, the 2x2 block is read from one
// tile, and the rotation carries the cell size.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/matching/scan_points.h"

namespace flock_slam::matching {

// floor() without a library call (this is the innermost loop).
inline int fast_floor(double v) {
  const int i = static_cast<int>(v);
  return v < i ? i - 1 : i;
}

// 1 / the fixed-point scale of Cell::raw_probability().
constexpr double kRawProbabilityScale = 1.0 / 65535.0;

// The fixed-point probabilities of the 2x2 block of cells (x, y), (x+1, y),
// (x, y+1), (x+1, y+1) into r, read from one tile when the block lies in
// one (15 times in 16); false when that tile was never written (four
// unknown cells, r left unset).
// The last tile looked up, for the next point: a scan's consecutive points
// mostly fall in one tile, so they skip the directory.
template <typename Cell>
struct TileMemo {
  int tx = 0, ty = 0;
  bool valid = false;
  const typename map::GridMap<Cell>::Tile* tile = nullptr;
};

template <typename Cell, typename Int>
inline bool read_block(const typename map::GridMap<Cell>::Reader& grid, int x, int y, Int r[4],
                       TileMemo<Cell>* memo = nullptr) {
  using Grid = map::GridMap<Cell>;
  constexpr int kMask = Grid::kTileSize - 1;
  if ((x & kMask) != kMask && (y & kMask) != kMask) {
    const typename Grid::Tile* tile;
    if (memo) {
      const int tx = x >> Grid::kTileBits, ty = y >> Grid::kTileBits;
      if (!memo->valid || tx != memo->tx || ty != memo->ty) {
        memo->tile = grid.tile_of(x, y);
        memo->tx = tx;
        memo->ty = ty;
        memo->valid = true;
      }
      tile = memo->tile;
    } else {
      tile = grid.tile_of(x, y);
    }
    if (!tile) return false;
    const Cell* base = &tile->cells[((y & kMask) << Grid::kTileBits) | (x & kMask)];
    r[0] = base[0].raw_probability();
    r[1] = base[1].raw_probability();
    r[2] = base[Grid::kTileSize].raw_probability();
    r[3] = base[Grid::kTileSize + 1].raw_probability();
    return true;
  }
  r[0] = grid.at(x, y).raw_probability();
  r[1] = grid.at(x + 1, y).raw_probability();
  r[2] = grid.at(x, y + 1).raw_probability();
  r[3] = grid.at(x + 1, y + 1).raw_probability();
  return true;
}

// The score at `pose` (score() below), or -infinity once it is certain not
// to exceed `floor` (the bilinear score only; the nearest-cell one is always
// computed whole): it stops as soon as the points left cannot lift the
// score above `floor` -- each adds at most its weight times a probability
// of 1. A sampled candidate that cannot beat the best so far is known to
// fail after part of its points; one that can is scored to the end by the
// same operations in the same order as with no floor, so a search takes the
// same steps to the last bit.
template <typename Cell>
double score_if_above(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& pose,
                      bool bilinear, double floor) {
  if (points.weight_sum <= 0.0) return 0.0;
  const double inv = map.to_cells(1.0);
  const double c = std::cos(pose.theta()) * inv, s = std::sin(pose.theta()) * inv;
  const std::size_t n = points.points.size();
  const geometry::Point2* p = points.points.data();
  const float* w = points.weights.data();
  double sum = 0.0;
  const typename map::GridMap<Cell>::Reader grid = map.reader();
  if (bilinear) {
    // Positions in 1/65536 of a cell, offset to be positive so that
    // truncation is floor: the cell index is the high bits, the
    // interpolation weight the low 16 (below a micrometre at 5 cm cells,
    // about what a double keeps at that offset), and the 2x2 block is
    // interpolated in 64-bit integers (at most 2^48).
    constexpr int kFractionBits = 16;
    constexpr std::int64_t kOffsetCells = std::int64_t{1} << 22;  // 200 km of 5 cm cells
    constexpr double kSub = 1 << kFractionBits;  // 2^16
    constexpr double kScale = kRawProbabilityScale / (kSub * kSub);
    const double cq = c * kSub, sq = s * kSub;
    const double txq = (pose.x() * inv - 0.5 + kOffsetCells) * kSub, tyq = (pose.y() * inv - 0.5 + kOffsetCells) * kSub;
    // The bound, in the units of `sum`: the sum the points must reach to
    // score above `floor` less a margin in score (1e-9, far above the
    // rounding of the sums), and a point's largest term per unit of weight.
    // The weight still to come is counted from `weight_sum`, a double sum of
    // the weights before they were stored as floats: `slack` (1e-6 of it)
    // covers their rounding (below 1.2e-7 of it) several times over.
    constexpr double kMargin = 1e-9;
    const double need = std::isfinite(floor) ? (floor - kMargin) * points.weight_sum / kScale : -HUGE_VAL;
    const double most = 65535.0 * (kSub * kSub);
    const double slack = 1e-6 * points.weight_sum;
    double done = 0.0;  // the weight of the points summed so far
    TileMemo<Cell> memo;
    constexpr std::size_t kCheckEvery = 8;
    for (std::size_t i = 0; i < n;) {
      const std::size_t end = std::min(n, i + kCheckEvery);
      for (; i < end; ++i) {
        const std::int64_t qx = static_cast<std::int64_t>(txq + (cq * p[i].x - sq * p[i].y));
        const std::int64_t qy = static_cast<std::int64_t>(tyq + (sq * p[i].x + cq * p[i].y));
        const int ix = static_cast<int>((qx >> kFractionBits) - kOffsetCells);
        const int iy = static_cast<int>((qy >> kFractionBits) - kOffsetCells);
        const std::int64_t fx = qx & ((1 << kFractionBits) - 1), fy = qy & ((1 << kFractionBits) - 1);
        const double wi = w[i];
        done += wi;
        std::int64_t r[4];
        if (!read_block<Cell>(grid, ix, iy, r, &memo)) {
          sum += wi * (grid.default_cell().raw_probability() * (kSub * kSub));
          continue;
        }
        const std::int64_t bottom = (r[0] << kFractionBits) + (r[1] - r[0]) * fx;
        const std::int64_t top = (r[2] << kFractionBits) + (r[3] - r[2]) * fx;
        sum += wi * static_cast<double>((bottom << kFractionBits) + (top - bottom) * fy);
      }
      if (sum + (points.weight_sum - done + slack) * most < need) return -HUGE_VAL;
    }
    return sum * kScale / points.weight_sum;
  } else {
    const double tx = pose.x() * inv, ty = pose.y() * inv;
    for (std::size_t i = 0; i < n; ++i) {
      const double cx = tx + (c * p[i].x - s * p[i].y), cy = ty + (s * p[i].x + c * p[i].y);
      sum += w[i] * grid.at(fast_floor(cx), fast_floor(cy)).raw_probability();
    }
  }
  return sum * kRawProbabilityScale / points.weight_sum;
}

template <typename Cell>
double score(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& pose, bool bilinear) {
  return score_if_above(map, points, pose, bilinear, -HUGE_VAL);
}

// The bilinear score at a pose with its gradient and the Gauss-Newton
// matrix of the points' Jacobians (sum of w J J^T / sum of w, J the change
// of a point's interpolated probability with x, y (per m) and theta (per
// rad)): what a Newton-type step on the score needs (MonteCarloConfig::
// refine_iterations). One pass over the points, like score().
struct ScoreGradient {
  double score = 0.0;
  double gradient[3] = {0.0, 0.0, 0.0};
  double gauss_newton[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  // xx, xy, xt, yy, yt, tt
};

template <typename Cell>
ScoreGradient score_gradient(const map::GridMap<Cell>& map, const ScanPoints& points, const geometry::Pose2& pose) {
  using Grid = map::GridMap<Cell>;
  ScoreGradient out;
  if (points.weight_sum <= 0.0) return out;
  const double inv = map.to_cells(1.0);
  const double c = std::cos(pose.theta()) * inv, s = std::sin(pose.theta()) * inv;
  const double tx = pose.x() * inv - 0.5, ty = pose.y() * inv - 0.5;
  double sum = 0.0, gx_sum = 0.0, gy_sum = 0.0, gt_sum = 0.0;
  double h[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  const typename Grid::Reader grid = map.reader();
  for (std::size_t i = 0; i < points.points.size(); ++i) {
    const geometry::Point2& p = points.points[i];
    const double rx = c * p.x - s * p.y, ry = s * p.x + c * p.y;  // the point from the pose, in cells
    const double gx = tx + rx, gy = ty + ry;
    const int ix = fast_floor(gx), iy = fast_floor(gy);
    const double fx = gx - ix, fy = gy - iy;
    int block[4];
    if (!read_block<Cell>(grid, ix, iy, block)) {
      sum += points.weights[i] * grid.default_cell().raw_probability();
      continue;  // flat: no slope
    }
    const int r0 = block[0], r1 = block[1], r2 = block[2], r3 = block[3];
    const double w = points.weights[i];
    const double bottom = r0 + (r1 - r0) * fx, top = r2 + (r3 - r2) * fx;
    sum += w * (bottom + (top - bottom) * fy);
    // Slopes per cell, then per metre and per radian (d(gx)/d(theta) = -ry, d(gy)/d(theta) = rx).
    const double mx = (r1 - r0) + ((r3 - r2) - (r1 - r0)) * fy;
    const double my = top - bottom;
    const double jx = mx * inv, jy = my * inv, jt = my * rx - mx * ry;
    gx_sum += w * jx;
    gy_sum += w * jy;
    gt_sum += w * jt;
    h[0] += w * jx * jx;
    h[1] += w * jx * jy;
    h[2] += w * jx * jt;
    h[3] += w * jy * jy;
    h[4] += w * jy * jt;
    h[5] += w * jt * jt;
  }
  const double k = kRawProbabilityScale / points.weight_sum;
  out.score = sum * k;
  out.gradient[0] = gx_sum * k;
  out.gradient[1] = gy_sum * k;
  out.gradient[2] = gt_sum * k;
  for (int j = 0; j < 6; ++j) out.gauss_newton[j] = h[j] * kRawProbabilityScale * k;
  return out;
}

}  // namespace flock_slam::matching
