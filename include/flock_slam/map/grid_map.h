// An occupancy grid without bounds: square tiles of cells allocated lazily
// wherever something is written, so the map grows in every direction from
// wherever the robot starts and untouched space costs one null pointer per
// tile. Cell (0, 0) covers [0, cell) x [0, cell) of the map frame. Written by
// the scan update (map/scan_update.h), read by the scorer (matching/).
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "flock_slam/geometry/pose2.h"

namespace flock_slam::map {

struct CellIndex {
  int x = 0;
  int y = 0;
};

struct CellBounds {  // inclusive; empty when min > max
  int min_x = 0, min_y = 0, max_x = -1, max_y = -1;
  bool empty() const { return min_x > max_x || min_y > max_y; }
  int width() const { return empty() ? 0 : max_x - min_x + 1; }
  int height() const { return empty() ? 0 : max_y - min_y + 1; }
};

template <typename Cell>
class GridMap {
 public:
  static constexpr int kTileBits = 5;
  static constexpr int kTileSize = 1 << kTileBits;  // 32 x 32 cells a tile

  struct Tile {
    Cell cells[kTileSize * kTileSize];
  };

  explicit GridMap(double cell_size_m) : cell_size_m_(cell_size_m), inverse_cell_(1.0 / cell_size_m) {}

  double cell_size_m() const { return cell_size_m_; }

  CellIndex index(const geometry::Point2& p) const {
    return {static_cast<int>(std::floor(p.x * inverse_cell_)), static_cast<int>(std::floor(p.y * inverse_cell_))};
  }
  // Continuous cell coordinates: the point's position in cell units.
  double to_cells(double metres) const { return metres * inverse_cell_; }

  // A read-only view of the tile directory held in locals: the scorer's
  // inner loop reads through it (no member reloads, no calls).
  class Reader {
   public:
    explicit Reader(const GridMap& map)
        : tiles_(map.tiles_.data()), default_(&map.default_cell_), x0_(map.tile_x0_), y0_(map.tile_y0_),
          w_(map.tiles_w_), h_(map.tiles_h_) {}
    const Tile* tile_of(int x, int y) const {
      const int tx = (x >> kTileBits) - x0_, ty = (y >> kTileBits) - y0_;
      if (static_cast<unsigned>(tx) >= static_cast<unsigned>(w_) || static_cast<unsigned>(ty) >= static_cast<unsigned>(h_)) {
        return nullptr;
      }
      return tiles_[static_cast<std::size_t>(ty) * w_ + tx].get();
    }
    const Cell& at(int x, int y) const {
      const Tile* tile = tile_of(x, y);
      return tile ? tile->cells[((y & (kTileSize - 1)) << kTileBits) | (x & (kTileSize - 1))] : *default_;
    }
    const Cell& default_cell() const { return *default_; }

   private:
    const std::unique_ptr<Tile>* tiles_;
    const Cell* default_;
    int x0_, y0_, w_, h_;
  };
  Reader reader() const { return Reader(*this); }

  // The cell, or a default (unknown) cell where nothing was ever written.
  const Cell& at(int x, int y) const { return reader().at(x, y); }

  // The cell for writing; allocates its tile (and grows the directory).
  Cell& mutable_at(int x, int y) {
    int tx = (x >> kTileBits) - tile_x0_;
    int ty = (y >> kTileBits) - tile_y0_;
    if (tx < 0 || ty < 0 || tx >= tiles_w_ || ty >= tiles_h_) {
      grow_to(x >> kTileBits, y >> kTileBits);
      tx = (x >> kTileBits) - tile_x0_;
      ty = (y >> kTileBits) - tile_y0_;
    }
    std::unique_ptr<Tile>& tile = tiles_[static_cast<std::size_t>(ty) * tiles_w_ + tx];
    if (!tile) {
      tile = std::make_unique<Tile>();
      ++allocated_tiles_;
    }
    return tile->cells[((y & (kTileSize - 1)) << kTileBits) | (x & (kTileSize - 1))];
  }

  // The tile holding cell (x, y) for writing; allocates it (and grows the directory).
  Tile& mutable_tile_of(int x, int y) {
    mutable_at(x, y);
    return *tiles_[static_cast<std::size_t>((y >> kTileBits) - tile_y0_) * tiles_w_ + ((x >> kTileBits) - tile_x0_)];
  }

  std::size_t allocated_tiles() const { return allocated_tiles_; }
  std::size_t bytes() const {
    return allocated_tiles_ * sizeof(Tile) + tiles_.size() * sizeof(std::unique_ptr<Tile>);
  }

  // Cell bounds of the allocated tiles.
  CellBounds bounds() const {
    CellBounds b;
    bool any = false;
    for_each_tile([&](int tile_x, int tile_y, const Tile&) {
      const int x0 = tile_x * kTileSize, y0 = tile_y * kTileSize;  // (a shift of a negative is undefined)
      if (!any) {
        b = {x0, y0, x0 + kTileSize - 1, y0 + kTileSize - 1};
        any = true;
      } else {
        b.min_x = std::min(b.min_x, x0);
        b.min_y = std::min(b.min_y, y0);
        b.max_x = std::max(b.max_x, x0 + kTileSize - 1);
        b.max_y = std::max(b.max_y, y0 + kTileSize - 1);
      }
    });
    return b;
  }

  // Visits every allocated tile with its tile coordinates, row by row.
  template <typename F>
  void for_each_tile(F&& visit) const {
    for (int ty = 0; ty < tiles_h_; ++ty) {
      for (int tx = 0; tx < tiles_w_; ++tx) {
        const Tile* tile = tiles_[static_cast<std::size_t>(ty) * tiles_w_ + tx].get();
        if (tile) visit(tx + tile_x0_, ty + tile_y0_, *tile);
      }
    }
  }

  // For loading a saved map: the tile at tile coordinates, allocated.
  Tile& mutable_tile(int tile_x, int tile_y) {
    mutable_at(tile_x * kTileSize, tile_y * kTileSize);
    return *tiles_[static_cast<std::size_t>(tile_y - tile_y0_) * tiles_w_ + (tile_x - tile_x0_)];
  }

  void clear() {
    tiles_.clear();
    tiles_w_ = tiles_h_ = 0;
    tile_x0_ = tile_y0_ = 0;
    allocated_tiles_ = 0;
  }

 private:
  // Enlarges the tile directory to hold tile (tx, ty), doubling in the
  // direction of growth so that a robot driving away costs O(log) moves.
  void grow_to(int tx, int ty) {
    if (tiles_w_ == 0) {
      tile_x0_ = tx - 2;
      tile_y0_ = ty - 2;
      tiles_w_ = tiles_h_ = 5;
      tiles_.resize(25);
      return;
    }
    int x0 = tile_x0_, y0 = tile_y0_, x1 = tile_x0_ + tiles_w_, y1 = tile_y0_ + tiles_h_;
    if (tx < x0) x0 = std::min(tx, x0 - tiles_w_);
    if (tx >= x1) x1 = std::max(tx + 1, x1 + tiles_w_);
    if (ty < y0) y0 = std::min(ty, y0 - tiles_h_);
    if (ty >= y1) y1 = std::max(ty + 1, y1 + tiles_h_);
    std::vector<std::unique_ptr<Tile>> grown(static_cast<std::size_t>(x1 - x0) * (y1 - y0));
    for (int y = 0; y < tiles_h_; ++y) {
      for (int x = 0; x < tiles_w_; ++x) {
        grown[static_cast<std::size_t>(y + tile_y0_ - y0) * (x1 - x0) + (x + tile_x0_ - x0)] =
            std::move(tiles_[static_cast<std::size_t>(y) * tiles_w_ + x]);
      }
    }
    tiles_.swap(grown);
    tile_x0_ = x0;
    tile_y0_ = y0;
    tiles_w_ = x1 - x0;
    tiles_h_ = y1 - y0;
  }

  double cell_size_m_;
  double inverse_cell_;
  Cell default_cell_{};
  std::vector<std::unique_ptr<Tile>> tiles_;
  int tile_x0_ = 0, tile_y0_ = 0, tiles_w_ = 0, tiles_h_ = 0;
  std::size_t allocated_tiles_ = 0;
};

}  // namespace flock_slam::map
