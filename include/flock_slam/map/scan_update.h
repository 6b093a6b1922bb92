// Adds one laser scan, seen from a pose, to an occupancy grid (method.md
// §2.1, Fig. 3.4): cells a beam crosses get a "free" observation, the cell it
// ends in a "hit" observation split by where the beam ends in it (b/(a+b)),
// cells just in front of the hit a weakening occupied "blur", and beams with
// no return free space only up to a set distance. The last step of the
// per-agent loop (slam/agent.h).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <unordered_map>
#include <vector>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"

namespace flock_slam::map {

struct ScanUpdateConfig {
  double hit_probability = 0.95;
  double hit_quality = 0.04;
  double free_probability = 0.01;
  double free_quality = 0.003;
  bool beam_split = true;         // hit occupancy b/(a+b) of the cell's chord
  double min_hit_fraction = 0.5;  // b/(a+b) is not allowed below this
  double blur_m = 0.3;            // occupied blur in front of each hit
  double blur_strength = 0.6;     // the blur's peak, as a share of the hit's occupancy
  double no_return_free_m = 3.0;  // how far a beam with no return frees space
  double max_range_m = 0.0;       // > 0: longer returns are treated as no return
  // A scan frees a cell once however many of its beams cross it: the beams
  // of one scan are one look from one pose, not independent sources, and
  // counting each would make the free belief near the robot depend on the
  // lidar's beam density (a 1040-beam scan crosses a cell 1 m away ~11
  // times, a 180-beam one ~3 times). Hits and blur count per beam.
  // (false here, the thesis; the agent's default, slam::default_map_update(): true)
  bool free_once_per_scan = false;
};

namespace detail {

// The prepared form of an observation used over and over (the free
// observation of every scan with one configuration): a few kept per thread.
inline const PreparedObservation& prepared_observation(const Masses& m) {
  thread_local std::vector<PreparedObservation> cache;
  for (const PreparedObservation& p : cache) {
    if (p.masses.occupied == m.occupied && p.masses.empty == m.empty && p.masses.unknown == m.unknown) return p;
  }
  constexpr std::size_t kKept = 4;
  if (cache.size() >= kKept) cache.erase(cache.begin());
  cache.emplace_back(m);
  return cache.back();
}

// Writes cells one after the other along a beam: the tile of the last cell
// is kept, so that only a step into another tile looks one up (a beam of
// 5 cm cells crosses a 32-cell tile in 32 steps or more). With `marks`, it
// also remembers which cells this scan has freed already, a bit per cell
// in each tile the scan touches (ScanUpdateConfig::free_once_per_scan).
template <typename Cell>
class CellCursor {
 public:
  using Grid = GridMap<Cell>;
  static constexpr int kWords = Grid::kTileSize * Grid::kTileSize / 64;
  CellCursor(Grid* map, bool marks) : map_(map), marks_enabled_(marks) {}
  Cell& at(int x, int y) {
    const int tx = x >> Grid::kTileBits, ty = y >> Grid::kTileBits;
    if (!tile_ || tx != tile_x_ || ty != tile_y_) enter(x, y, tx, ty);
    constexpr int kMask = Grid::kTileSize - 1;
    index_ = ((y & kMask) << Grid::kTileBits) | (x & kMask);
    return tile_->cells[index_];
  }
  // Whether the cell at() returned last is freed for the first time by this
  // scan (always true without marks); marks it.
  bool first_free() {
    if (!marks_enabled_) return true;
    std::uint64_t& word = (*marks_)[index_ >> 6];
    const std::uint64_t bit = std::uint64_t{1} << (index_ & 63);
    const bool first = !(word & bit);
    word |= bit;
    return first;
  }

 private:
  // Once per tile a beam enters: kept out of the per-cell loop.
  [[gnu::noinline]] void enter(int x, int y, int tx, int ty) {
    tile_ = &map_->mutable_tile_of(x, y);
    tile_x_ = tx;
    tile_y_ = ty;
    if (!marks_enabled_) return;
    // try_emplace: no node allocated (and freed) when the tile is known already
    const auto [it, added] = mark_index_.try_emplace(tile_, tile_marks_.size());
    if (added) tile_marks_.emplace_back();
    marks_ = &tile_marks_[it->second];
  }

  Grid* map_;
  bool marks_enabled_;
  typename Grid::Tile* tile_ = nullptr;
  int tile_x_ = 0, tile_y_ = 0, index_ = 0;
  std::unordered_map<const typename Grid::Tile*, std::size_t> mark_index_;
  std::deque<std::array<std::uint64_t, kWords>> tile_marks_;  // a deque: growing keeps marks_ valid
  std::array<std::uint64_t, kWords>* marks_ = nullptr;
};

// Walks the cells of the segment from (x0, y0) to (x1, y1), in cell units,
// calling visit(ix, iy, t_enter, t_exit) with chord parameters in cells;
// the last call is for the cell that contains the end point.
template <typename Visit>
void walk_cells(double x0, double y0, double x1, double y1, Visit&& visit) {
  constexpr double kInf = 1e300;
  const double dx = x1 - x0, dy = y1 - y0;
  const double length = std::sqrt(dx * dx + dy * dy);
  int ix = static_cast<int>(std::floor(x0)), iy = static_cast<int>(std::floor(y0));
  const int end_x = static_cast<int>(std::floor(x1)), end_y = static_cast<int>(std::floor(y1));
  if (length < 1e-12) {
    visit(ix, iy, 0.0, 0.0, true);
    return;
  }
  const double ux = dx / length, uy = dy / length;
  const int step_x = ux > 0 ? 1 : -1, step_y = uy > 0 ? 1 : -1;
  const double delta_x = ux != 0.0 ? std::abs(1.0 / ux) : kInf;
  const double delta_y = uy != 0.0 ? std::abs(1.0 / uy) : kInf;
  double t_x = ux != 0.0 ? (ux > 0 ? (ix + 1 - x0) : (x0 - ix)) * delta_x : kInf;
  double t_y = uy != 0.0 ? (uy > 0 ? (iy + 1 - y0) : (y0 - iy)) * delta_y : kInf;
  double t_enter = 0.0;
  // A bound on the cells a segment can cross guards against rounding loops.
  int remaining = std::abs(end_x - ix) + std::abs(end_y - iy) + 2;
  while (remaining-- > 0) {
    const double t_exit = std::min(t_x, t_y);
    const bool last = (ix == end_x && iy == end_y) || t_enter > length;
    visit(ix, iy, t_enter, t_exit, last);
    if (last) return;
    t_enter = t_exit;
    if (t_x < t_y) {
      t_x += delta_x;
      ix += step_x;
    } else {
      t_y += delta_y;
      iy += step_y;
    }
  }
}

}  // namespace detail

// Adds `scan` seen with base_link at `pose` (map frame). `strength` in (0, 1]
// scales every observation's quality (e.g. lower for an uncorrected pose).
template <typename Cell>
void add_scan(GridMap<Cell>* map, const geometry::LaserScan& scan, const geometry::Pose2& pose,
              const ScanUpdateConfig& config, double strength = 1.0) {
  using geometry::BeamStatus;
  const geometry::Pose2 laser = pose * scan.mount;
  const double x0 = map->to_cells(laser.x()), y0 = map->to_cells(laser.y());
  const double blur_cells = map->to_cells(config.blur_m);
  const PreparedObservation& free_obs =
      detail::prepared_observation(Masses::from_probability(config.free_probability, config.free_quality * strength));
  const double hit_quality = config.hit_quality * strength;
  const double max_range = config.max_range_m > 0.0 ? config.max_range_m : scan.range_max_m;
  detail::CellCursor<Cell> cursor(map, config.free_once_per_scan);
  for (const geometry::Beam& beam : scan.beams) {
    if (beam.status == BeamStatus::kTooClose || beam.status == BeamStatus::kInvalid) continue;
    // Returns beyond max_range count as "no return": they free space only.
    const bool hit = beam.status == BeamStatus::kValid && beam.range_m < max_range;
    double range = beam.range_m;
    if (!hit) {
      range = std::min(config.no_return_free_m, max_range);
      if (range <= 0.0) continue;
    }
    const double angle = laser.theta() + beam.angle_rad;
    const double x1 = x0 + map->to_cells(range * std::cos(angle));
    const double y1 = y0 + map->to_cells(range * std::sin(angle));
    const double length = map->to_cells(range);
    // The hit cell's occupancy for this beam (beam split, Fig. 3.4), worked
    // out first: the blur in front of it must stay below it, or the map's
    // maximum would sit in front of the wall and pull scans towards the robot.
    double hit_p = config.hit_probability;
    if (hit && config.beam_split) {
      const double end_x = x1, end_y = y1;
      const double cell_x = std::floor(end_x), cell_y = std::floor(end_y);
      const double ux = (x1 - x0) / length, uy = (y1 - y0) / length;
      // Distance from the end point to where the beam would leave its cell.
      const double to_x = ux > 0 ? (cell_x + 1 - end_x) / ux : ux < 0 ? (cell_x - end_x) / ux : 1e300;
      const double to_y = uy > 0 ? (cell_y + 1 - end_y) / uy : uy < 0 ? (cell_y - end_y) / uy : 1e300;
      const double b = std::min(to_x, to_y);
      const double from_x = ux > 0 ? (end_x - cell_x) / ux : ux < 0 ? (end_x - cell_x - 1) / ux : 1e300;
      const double from_y = uy > 0 ? (end_y - cell_y) / uy : uy < 0 ? (end_y - cell_y - 1) / uy : 1e300;
      const double a = std::min(std::min(from_x, from_y), length);
      const double fraction = a + b > 0.0 ? std::clamp(b / (a + b), config.min_hit_fraction, 1.0) : 1.0;
      hit_p = 0.5 + (config.hit_probability - 0.5) * fraction;
    }
    // The visitor inlined into the walk, whatever GCC's budget for the unit
    // that instantiates it: called instead, once per cell, it cost a 1040-beam
    // scan 20 % more instructions (11.8 against 9.8 M with issue 18's step, now the default).
    detail::walk_cells(x0, y0, x1, y1, [&](int ix, int iy, double t_enter, double t_exit, bool last) __attribute__((always_inline)) {
      Cell& cell = cursor.at(ix, iy);
      if (last && hit) {
        cell.observe(Masses::from_probability(hit_p, hit_quality));
        return;
      }
      const double distance_to_hit = length - 0.5 * (t_enter + t_exit);
      if (hit && distance_to_hit < blur_cells) {
        const double weight = config.blur_strength * (1.0 - distance_to_hit / blur_cells);
        cell.observe(Masses::from_probability(0.5 + (hit_p - 0.5) * weight, hit_quality * weight));
      } else if (cursor.first_free()) {
        cell.observe(free_obs);
      }
    });
  }
}

}  // namespace flock_slam::map
