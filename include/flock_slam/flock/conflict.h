// Conflict detection before a merge (method.md §4): the two grids, in the
// same frame, are drawn as images of their walls; ORB keypoints and
// descriptors are matched between them. Where the maps agree a matched
// keypoint sits at the same place in both (the relative pose is right);
// matches whose displacement vectors share another common offset, and lie
// together, mark a region that one of the maps holds in the wrong place
// (a wrong match the agent never fixed). Those regions are reported so the
// merge leaves them out.
#pragma once

#include "flock_slam/flock/map_merge.h"

namespace flock_slam::flock {

struct ConflictConfig {
  int orb_features = 2000;
  double occupied = 0.65;             // a cell drawn as wall
  double consistent_tolerance_m = 0.15;  // a match displaced less agrees with the relative pose
  double min_offset_m = 0.3;          // a conflicting cluster is displaced at least this much ...
  double max_offset_m = 3.0;          // ... and at most this (further: chance matches)
  double cluster_tolerance_m = 0.15;  // displacements within this are "the same offset"
  double cluster_radius_m = 6.0;      // and their keypoints within this of the first
  int min_cluster_matches = 4;       // fewer: chance clusters in repeated rooms, which the walls then bear out
  double region_margin_m = 0.6;       // the region: the cluster's keypoints (both ends), grown by this
  double grow_m = 3.0;                // then fitted to the displaced walls found this far around (0: off) ...
  double block_m = 2.0;               // ... counted in blocks of this size where they outnumber b's walls in place
                                      // (0: every displaced wall counts; the region test is unchanged by it)
  int max_hamming = 64;               // descriptor distance of an accepted match
  double ratio = 1.0;                 // ... at most this share of the next best one within reach (1: any)
  // Regions ORB finds no cluster for: a block of block_m (2 m when block_m
  // is 0) where at least seed_min_walls of b's walls contradict a (a observed
  // the cell, no wall of a within consistent_tolerance_m) is searched for one
  // offset within [min_offset_m, max_offset_m] that puts at least
  // seed_explained of the contradicting walls around it on a's walls, where b
  // holds none. That offset then goes to the same walls test and fitting as a
  // cluster's. 0: off (ORB clusters only).
  int seed_min_walls = 20;
  double seed_explained = 0.8;
};

struct ConflictRegion {
  map::CellBounds cells;     // in the frame of map `a`
  double offset_x_m = 0.0;   // b's content there sits this far from a's
  double offset_y_m = 0.0;
  int matches = 0;
  bool from_walls = false;   // found by its contradicting walls (seed_min_walls), not an ORB cluster
};

struct ConflictReport {
  std::vector<ConflictRegion> regions;
  CellRegions cells() const;
  int keypoints_a = 0, keypoints_b = 0;
  int matches = 0;      // after cross-check and the Hamming limit
  int consistent = 0;   // displaced less than consistent_tolerance_m
  int seeds = 0;        // blocks of contradicting walls searched for an offset (seed_min_walls)
  int seeded_regions = 0;  // regions found that way
  double flagged_share = 0.0;  // of the cells known in either map, inside a region
  // ... inside a region of an ORB cluster. A place verification refuses on
  // this share: a relation off by an offset displaces repeated structure that
  // ORB's clusters find, while the regions found by contradicting walls are
  // local, where either of two long parts bends even at a true relation.
  double cluster_flagged_share = 0.0;
  double cpu_ms = 0.0;
};

void validate(const ConflictConfig& config);

// `a` and `b` in the same frame and cell size (transform_map first).
ConflictReport detect_conflicts(const TbmGrid& a, const TbmGrid& b, const ConflictConfig& config);

}  // namespace flock_slam::flock
