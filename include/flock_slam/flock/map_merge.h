// Map merging (method.md §4, "map merging"): another agent's grid brought
// into this agent's frame by a rigid SE(2) transform (no scale: both grids
// are metric) and combined cell by cell — Dempster's rule of the TBM cells,
// or the half-sum of their masses — except where conflict detection
// (flock/conflict.h) found that the two maps disagree about where things
// are: there the other map's evidence is left out (or discounted).
#pragma once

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
  bool track_composed = true;
};

struct MergeStats {
  std::size_t cells_combined = 0;  // both maps knew the cell
  std::size_t cells_added = 0;     // only the other map knew it
  std::size_t cells_excluded = 0;  // the other map's cells left out (conflict)
  std::size_t cells_discounted = 0;
  double cpu_ms = 0.0;
};

// Throws std::invalid_argument on an unknown rule or a weight outside [0, 1].
void validate(const MergeConfig& config);

// Combines `other` into `into`. `other_in_into` is the pose of other's map
// frame in into's map frame. Conflicting regions may be given in either
// frame (cell coordinates of `into` or of `other`).
MergeStats merge_maps(TbmGrid* into, const TbmGrid& other, const geometry::Pose2& other_in_into,
                      const MergeConfig& config, const CellRegions& conflicts_in_into = {},
                      const CellRegions& conflicts_in_other = {});

// `other` resampled (nearest cell) into a grid in into's frame with the
// given cell size: what conflict detection compares with this agent's map.
TbmGrid transform_map(const TbmGrid& other, const geometry::Pose2& other_in_into, double cell_size_m);

// The share of `a`'s known cells whose occupancy agrees with `b`'s (both
// known, both above or both below 0.5), over the cells both know.
double agreement(const TbmGrid& a, const TbmGrid& b);

}  // namespace flock_slam::flock
