// Map merging (method.md §4, "map merging"): another agent's grid brought
// into this agent's frame by a rigid SE(2) transform (no scale: both grids
// are metric) and combined cell by cell — Dempster's rule of the TBM cells,
// or the half-sum of their masses — except where conflict detection
// (flock/conflict.h) found that the two maps disagree about where things
// are: there the other map's evidence is left out (or discounted).
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "flock_slam/geometry/pose2.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"

namespace flock_slam::flock {

using TbmGrid = map::GridMap<map::TbmCell>;

// Cells of one map frame, as a union of boxes (inclusive cell bounds).
struct CellRegions {
  std::vector<map::CellBounds> boxes;
  bool contains(int x, int y) const {
    for (const map::CellBounds& b : boxes) {
      if (x >= b.min_x && x <= b.max_x && y >= b.min_y && y <= b.max_y) return true;
    }
    return false;
  }
  bool empty() const { return boxes.empty(); }
  std::size_t cells() const;  // of the union
};

struct MergeConfig {
  std::string rule = "dempster";  // dempster | half_sum | cautious (idempotent: nothing counted twice)
  double conflict_weight = 0.0;   // the other map's masses in conflicting regions are discounted to this share (0: left out)
  // Each peer's map kept apart, its last version composed over this agent's
  // own map (flock/peer_layers.h); false: fused into the map for good.
  bool layers = true;
  // With layers: the agent's local matcher tracks against the composed map
  // (true), or against its own evidence only (false: the layers are in what
  // it publishes, saves and offers, and its loop closures re-render its own
  // map again, as a single agent's do).
  bool track_composed = false;
  // With layers: a layer's relation is refined from this agent's own scans
  // where the layer saw the same place (flock/peer_layers.h): every this
  // many map scans the scan (with a virtual scan of the own map around it)
  // is matched in the layer near where the relation puts it, and the
  // relation becomes the rigid fit of every such match (0: the relation
  // stays as merged).
  int refine_every_scans = 10;
  double refine_window_m = 1.0;    // the match: ± around where the relation puts the scan ...
  double refine_window_rad = 0.15;
  double refine_min_score = 0.45;  // ... accepted at this score over the points on cells the layer observed
  int refine_min_samples = 5;      // the relation moves once this many matches agree
  int refine_backlog_per_scan = 1; // this agent's scans from before the merge matched a step (0: none)
  double refine_sigma_m = 0.05;    // how a match's position and heading weigh in the fit
  double refine_sigma_rad = 0.01;
  // An ambiguous match whose rivals all lie along one line through it, at
  // its heading (a corridor), is a sample too: of its heading and of its
  // position across the line (false: unambiguous matches only). Off: on the
  // real logs it helps mit-csail and costs intel (docs/benchmarks.md, issue
  // 19's ninth step).
  bool refine_line_samples = false;
  // > 0: the relation is fitted place by place, each block of this map
  // (refine_block_m a side) weighing the samples by a Gaussian of this
  // width around it (the two maps bend apart: each robot's drift is its
  // own, so no one rigid relation fits both everywhere); 0: one rigid fit.
  double refine_local_m = 2.0;
  double refine_block_m = 1.0;
};

// A peer map's frame in this map, place by place: a relation per square
// block of this map (MergeConfig::refine_local_m), `fallback` outside them.
// A rigid relation is the field with no blocks.
struct RelationField {
  double block_m = 1.0;
  int min_bx = 0, min_by = 0, width = 0, height = 0;  // blocks, in block units of this map
  std::vector<geometry::Pose2> blocks;                 // row-major, the peer's map frame in this map
  std::vector<float> weights;                          // per block: the evidence its relation came from (0: none)
  geometry::Pose2 fallback;
  // The block holding a point of this map, or -1 outside them.
  long block_index(double x_m, double y_m) const {
    if (blocks.empty()) return -1;
    const int bx = static_cast<int>(std::floor(x_m / block_m)) - min_bx;
    const int by = static_cast<int>(std::floor(y_m / block_m)) - min_by;
    if (bx < 0 || by < 0 || bx >= width || by >= height) return -1;
    return static_cast<long>(by) * width + bx;
  }
  // The relation at a point of this map.
  const geometry::Pose2& at(double x_m, double y_m) const {
    const long k = block_index(x_m, y_m);
    return k < 0 ? fallback : blocks[static_cast<std::size_t>(k)];
  }
  // The evidence of the block at a point of this map (0 outside them).
  double weight_at(double x_m, double y_m) const {
    const long k = block_index(x_m, y_m);
    return k < 0 || weights.empty() ? 0.0 : weights[static_cast<std::size_t>(k)];
  }
  // Where a pose of the peer's map is in this map (the block found where
  // the fallback puts it).
  geometry::Pose2 carry(const geometry::Pose2& in_peer) const {
    const geometry::Pose2 rough = fallback * in_peer;
    return at(rough.x(), rough.y()) * in_peer;
  }
};

struct MergeStats {
  std::size_t cells_combined = 0;  // both maps knew the cell
  std::size_t cells_added = 0;     // only the other map knew it
  std::size_t cells_excluded = 0;  // the other map's cells left out (conflict)
  std::size_t cells_discounted = 0;
  double cpu_ms = 0.0;
};

// The box, in metres of the frame `other_in_into` carries into, that holds
// `other`'s known cells carried there (false: it knows none).
bool carried_extent(const TbmGrid& other, const geometry::Pose2& other_in_into, double* min_x_m, double* min_y_m,
                    double* max_x_m, double* max_y_m);

// Throws std::invalid_argument on an unknown rule or a weight outside [0, 1].
void validate(const MergeConfig& config);

// Combines `other` into `into`. `other_in_into` is the pose of other's map
// frame in into's map frame. Conflicting regions may be given in either
// frame (cell coordinates of `into` or of `other`).
MergeStats merge_maps(TbmGrid* into, const TbmGrid& other, const geometry::Pose2& other_in_into,
                      const MergeConfig& config, const CellRegions& conflicts_in_into = {},
                      const CellRegions& conflicts_in_other = {});
// The same with the other map placed block by block (`field`; its fallback
// where it has no block).
MergeStats merge_maps(TbmGrid* into, const TbmGrid& other, const RelationField& field, const MergeConfig& config,
                      const CellRegions& conflicts_in_into = {}, const CellRegions& conflicts_in_other = {});

// `other` resampled (nearest cell) into a grid in into's frame with the
// given cell size: what conflict detection compares with this agent's map.
TbmGrid transform_map(const TbmGrid& other, const geometry::Pose2& other_in_into, double cell_size_m);

// The share of `a`'s known cells whose occupancy agrees with `b`'s (both
// known, both above or both below 0.5), over the cells both know.
double agreement(const TbmGrid& a, const TbmGrid& b);

}  // namespace flock_slam::flock
