#include "flock_slam/flock/map_merge.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flock_slam/common/cpu_time.h"

namespace flock_slam::flock {
namespace {

// Denoeux's cautious rule on the frame {occupied, free}: a mass function is
// the conjunction of a simple support for occupied (weight w_o = m(Ω) /
// (m(occupied) + m(Ω))) and one for free; the combination keeps the smaller
// weight of each - the stronger support - and normalises. It is idempotent:
// evidence that reaches a map twice (a pair merging again, a map that holds
// evidence merged from this one) is not counted twice, as it is by Dempster.
constexpr double kFloor = 1e-6;  // a dogmatic cell keeps a trace of doubt

map::Masses cautious(const map::Masses& a, const map::Masses& b) {
  const auto w_occupied = [](const map::Masses& m) {
    const double u = std::max(m.unknown, kFloor);
    return u / (m.occupied + u);
  };
  const auto w_free = [](const map::Masses& m) {
    const double u = std::max(m.unknown, kFloor);
    return u / (m.empty + u);
  };
  const double wo = std::min(w_occupied(a), w_occupied(b)), wf = std::min(w_free(a), w_free(b));
  const double o = (1.0 - wo) * wf, f = wo * (1.0 - wf), u = wo * wf;
  const double k = o + f + u;  // 1 - the conflict between the two supports
  return {o / k, f / k, u / k};
}

// The destination cells that can receive something from `other`: its known
// bounds carried over by the transform, as a box.
map::CellBounds carried_bounds(const TbmGrid& other, const geometry::Pose2& other_in_into, double into_cell) {
  map::CellBounds out;
  double min_x, min_y, max_x, max_y;
  if (!carried_extent(other, other_in_into, &min_x, &min_y, &max_x, &max_y)) return out;
  out.min_x = static_cast<int>(std::floor(min_x / into_cell)) - 1;
  out.min_y = static_cast<int>(std::floor(min_y / into_cell)) - 1;
  out.max_x = static_cast<int>(std::floor(max_x / into_cell)) + 1;
  out.max_y = static_cast<int>(std::floor(max_y / into_cell)) + 1;
  return out;
}

// Visits every destination cell of the carried bounds with the source cell
// its centre falls in.
template <typename Visit>
void for_each_carried(const TbmGrid& other, const geometry::Pose2& other_in_into, double into_cell, Visit&& visit) {
  const map::CellBounds d = carried_bounds(other, other_in_into, into_cell);
  if (d.empty()) return;
  const geometry::Pose2 into_to_other = other_in_into.inverse();
  const double inv = 1.0 / other.cell_size_m();
  const double c = std::cos(into_to_other.theta()), s = std::sin(into_to_other.theta());
  for (int y = d.min_y; y <= d.max_y; ++y) {
    const double cy = (y + 0.5) * into_cell;
    for (int x = d.min_x; x <= d.max_x; ++x) {
      const double cx = (x + 0.5) * into_cell;
      const double ox = into_to_other.x() + c * cx - s * cy, oy = into_to_other.y() + s * cx + c * cy;
      const int sx = static_cast<int>(std::floor(ox * inv)), sy = static_cast<int>(std::floor(oy * inv));
      const map::TbmCell& source = other.at(sx, sy);
      if (source.known()) visit(x, y, sx, sy, source);
    }
  }
}

// The same with the source cell found through each destination block's
// own relation (RelationField): the bounds are the fallback's, widened by
// the most any block moves the other map's extent from it, plus a block.
template <typename Visit>
void for_each_carried(const TbmGrid& other, const RelationField& field, double into_cell, Visit&& visit) {
  if (field.blocks.empty()) {
    for_each_carried(other, field.fallback, into_cell, visit);
    return;
  }
  map::CellBounds d = carried_bounds(other, field.fallback, into_cell);
  if (d.empty()) return;
  double widen_m = field.block_m;
  for (int by = 0; by < field.height; ++by) {
    for (int bx = 0; bx < field.width; ++bx) {
      const geometry::Point2 centre{(field.min_bx + bx + 0.5) * field.block_m, (field.min_by + by + 0.5) * field.block_m};
      const geometry::Pose2& r = field.blocks[static_cast<std::size_t>(by) * field.width + bx];
      const geometry::Point2 q = field.fallback.inverse() * centre;
      const geometry::Point2 moved = r * q;
      widen_m = std::max(widen_m, std::hypot(moved.x - centre.x, moved.y - centre.y) + field.block_m);
    }
  }
  const int widen = static_cast<int>(std::ceil(widen_m / into_cell));
  d.min_x -= widen, d.min_y -= widen, d.max_x += widen, d.max_y += widen;
  const double inv = 1.0 / other.cell_size_m();
  const geometry::Pose2* last = nullptr;
  geometry::Pose2 into_to_other;
  double c = 1.0, s = 0.0;
  for (int y = d.min_y; y <= d.max_y; ++y) {
    const double cy = (y + 0.5) * into_cell;
    for (int x = d.min_x; x <= d.max_x; ++x) {
      const double cx = (x + 0.5) * into_cell;
      const geometry::Pose2& r = field.at(cx, cy);
      if (&r != last) {
        last = &r;
        into_to_other = r.inverse();
        c = std::cos(into_to_other.theta()), s = std::sin(into_to_other.theta());
      }
      const double ox = into_to_other.x() + c * cx - s * cy, oy = into_to_other.y() + s * cx + c * cy;
      const int sx = static_cast<int>(std::floor(ox * inv)), sy = static_cast<int>(std::floor(oy * inv));
      const map::TbmCell& source = other.at(sx, sy);
      if (source.known()) visit(x, y, sx, sy, source);
    }
  }
}

}  // namespace

bool carried_extent(const TbmGrid& other, const geometry::Pose2& other_in_into, double* min_x_m, double* min_y_m,
                    double* max_x_m, double* max_y_m) {
  const map::CellBounds b = other.bounds();
  if (b.empty()) return false;
  const double c = other.cell_size_m();
  *min_x_m = *min_y_m = 1e300;
  *max_x_m = *max_y_m = -1e300;
  for (double x : {b.min_x * c, (b.max_x + 1) * c}) {
    for (double y : {b.min_y * c, (b.max_y + 1) * c}) {
      const geometry::Point2 p = other_in_into * geometry::Point2{x, y};
      *min_x_m = std::min(*min_x_m, p.x), *max_x_m = std::max(*max_x_m, p.x);
      *min_y_m = std::min(*min_y_m, p.y), *max_y_m = std::max(*max_y_m, p.y);
    }
  }
  return true;
}

std::size_t CellRegions::cells() const {
  map::CellBounds all;
  for (const map::CellBounds& b : boxes) {
    if (all.empty()) {
      all = b;
      continue;
    }
    all.min_x = std::min(all.min_x, b.min_x), all.min_y = std::min(all.min_y, b.min_y);
    all.max_x = std::max(all.max_x, b.max_x), all.max_y = std::max(all.max_y, b.max_y);
  }
  std::size_t n = 0;
  for (int y = all.min_y; y <= all.max_y; ++y) {
    for (int x = all.min_x; x <= all.max_x; ++x) n += contains(x, y);
  }
  return n;
}

void validate(const MergeConfig& config) {
  if (config.rule != "dempster" && config.rule != "half_sum" && config.rule != "cautious") {
    throw std::invalid_argument("merge: unknown rule '" + config.rule + "' (valid: dempster, half_sum, cautious)");
  }
  if (!(config.conflict_weight >= 0.0 && config.conflict_weight <= 1.0)) {
    throw std::invalid_argument("merge: conflict_weight must be in [0, 1]");
  }
  if (config.refine_every_scans < 0) throw std::invalid_argument("merge: refine_every_scans must be >= 0");
  if (!(config.refine_window_m > 0.0) || !(config.refine_window_rad > 0.0)) {
    throw std::invalid_argument("merge: refine_window_m and refine_window_rad must be > 0");
  }
  if (!(config.refine_min_score >= 0.0 && config.refine_min_score <= 1.0)) {
    throw std::invalid_argument("merge: refine_min_score must be in [0, 1]");
  }
  if (config.refine_backlog_per_scan < 0) throw std::invalid_argument("merge: refine_backlog_per_scan must be >= 0");
  if (!(config.refine_local_m >= 0.0)) throw std::invalid_argument("merge: refine_local_m must be >= 0");
  if (!(config.refine_block_m > 0.0)) throw std::invalid_argument("merge: refine_block_m must be > 0");
  if (config.refine_min_samples < 1) throw std::invalid_argument("merge: refine_min_samples must be >= 1");
  if (!(config.refine_sigma_m > 0.0) || !(config.refine_sigma_rad > 0.0)) {
    throw std::invalid_argument("merge: refine_sigma_m and refine_sigma_rad must be > 0");
  }
}

MergeStats merge_maps(TbmGrid* into, const TbmGrid& other, const geometry::Pose2& other_in_into,
                      const MergeConfig& config, const CellRegions& conflicts_in_into,
                      const CellRegions& conflicts_in_other) {
  RelationField rigid;
  rigid.fallback = other_in_into;
  return merge_maps(into, other, rigid, config, conflicts_in_into, conflicts_in_other);
}

MergeStats merge_maps(TbmGrid* into, const TbmGrid& other, const RelationField& field, const MergeConfig& config,
                      const CellRegions& conflicts_in_into, const CellRegions& conflicts_in_other) {
  validate(config);
  MergeStats stats;
  const double start = common::thread_cpu_ms();
  const bool half_sum = config.rule == "half_sum";
  const bool cautious_rule = config.rule == "cautious";
  for_each_carried(other, field, into->cell_size_m(),
                   [&](int x, int y, int sx, int sy, const map::TbmCell& source) {
                     map::Masses m = source.masses();
                     if (conflicts_in_into.contains(x, y) || conflicts_in_other.contains(sx, sy)) {
                       if (config.conflict_weight <= 0.0) {
                         ++stats.cells_excluded;
                         return;
                       }
                       // Discounting: the evidence scaled, the rest unknown.
                       m = {m.occupied * config.conflict_weight, m.empty * config.conflict_weight, 0.0};
                       m.unknown = 1.0 - m.occupied - m.empty;
                       ++stats.cells_discounted;
                     }
                     map::TbmCell& cell = into->mutable_at(x, y);
                     if (!cell.known()) {
                       cell.set(m);
                       ++stats.cells_added;
                       return;
                     }
                     ++stats.cells_combined;
                     if (half_sum) {
                       const map::Masses a = cell.masses();
                       map::Masses h{(a.occupied + m.occupied) * 0.5, (a.empty + m.empty) * 0.5, 0.0};
                       h.unknown = 1.0 - h.occupied - h.empty;
                       cell.set(h);
                     } else if (cautious_rule) {
                       cell.set(cautious(cell.masses(), m));
                     } else {
                       cell.observe(m);
                     }
                   });
  stats.cpu_ms = common::thread_cpu_ms() - start;
  return stats;
}

TbmGrid transform_map(const TbmGrid& other, const geometry::Pose2& other_in_into, double cell_size_m) {
  TbmGrid out(cell_size_m);
  for_each_carried(other, other_in_into, cell_size_m, [&](int x, int y, int, int, const map::TbmCell& source) {
    out.mutable_at(x, y) = source;
  });
  return out;
}

double agreement(const TbmGrid& a, const TbmGrid& b) {
  const map::CellBounds bounds = a.bounds();
  std::size_t both = 0, agree = 0;
  for (int y = bounds.min_y; y <= bounds.max_y; ++y) {
    for (int x = bounds.min_x; x <= bounds.max_x; ++x) {
      const map::TbmCell& ca = a.at(x, y);
      const map::TbmCell& cb = b.at(x, y);
      if (!ca.known() || !cb.known()) continue;
      ++both;
      agree += (ca.probability() > 0.5) == (cb.probability() > 0.5);
    }
  }
  return both ? static_cast<double>(agree) / both : 0.0;
}

}  // namespace flock_slam::flock
