#include "flock_slam/flock/conflict.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <stdexcept>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "flock_slam/common/cpu_time.h"
#include "wall_image.h"

namespace flock_slam::flock {
namespace {


map::CellBounds join(const map::CellBounds& a, const map::CellBounds& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  return {std::min(a.min_x, b.min_x), std::min(a.min_y, b.min_y), std::max(a.max_x, b.max_x),
          std::max(a.max_y, b.max_y)};
}

struct Match {
  double ax, ay, bx, by;  // metres, in the common frame
  double dx, dy;
  bool used = false;
};

bool wall_near(const TbmGrid& map, int x, int y, double occupied, int reach = 1) {
  for (int dy = -reach; dy <= reach; ++dy) {
    for (int dx = -reach; dx <= reach; ++dx) {
      if (map.at(x + dx, y + dy).probability() > occupied) return true;
    }
  }
  return false;
}

// The cluster's keypoints only sample the region: the maps themselves tell
// its extent. Around the cluster (grown by grow_m), b's walls that sit on
// a's walls once moved back by the cluster's offset, and not where they are,
// belong to the displaced region; it becomes their box (2-98 % of them, to
// drop strays) and that box moved back, where a holds the same content.
// Those walls count only in blocks (block_m) where they outnumber b's walls
// that sit on a's where they are: elsewhere they are chance coincidences of
// repeated structure amid content in place, and a box grown to reach them
// covered twice the displaced region.
// False if the walls do not bear it out: inside the cluster's own box,
// fewer of b's walls sit on a's walls moved back than where they are. A
// wall of b counts as displaced only where a has observed the cell (and
// holds no wall near it): a cell a never saw can neither confirm nor
// contradict b, and repeated structure seen by one map only (doors along a
// corridor the other never entered) would otherwise look moved.
bool grow_region(const TbmGrid& a, const TbmGrid& b, const ConflictConfig& config, ConflictRegion* region) {
  const double cell = a.cell_size_m();
  const int grow = static_cast<int>(std::ceil(config.grow_m / cell));
  const int ox = static_cast<int>(std::lround(region->offset_x_m / cell));
  const int oy = static_cast<int>(std::lround(region->offset_y_m / cell));
  // A wall "in place" for the test: within the tolerance a match needs to
  // agree with the relative pose. A merge's relation is a few centimetres
  // off; with one cell, walls along the slide of a chance offset counted as
  // displaced, and sim_two's first true merge (no ranges) flagged 10.6 % of
  // the maps. The extent below keeps one cell: it is fitted once the region
  // is borne out, and within the tolerance walls at a shallow angle to the
  // offset would count as in place and cut the region short (bench IoU
  // 0.60 -> 0.56 with both at the tolerance, measured with clusters of two).
  const int in_place_reach = std::max(1, static_cast<int>(std::ceil(config.consistent_tolerance_m / cell - 1e-9)));
  std::vector<int> xs, ys;
  const map::CellBounds w = region->cells;
  int displaced = 0, in_place = 0;
  for (int y = w.min_y; y <= w.max_y; ++y) {
    for (int x = w.min_x; x <= w.max_x; ++x) {
      if (b.at(x, y).probability() <= config.occupied) continue;
      const bool moved = wall_near(a, x - ox, y - oy, config.occupied), here = wall_near(a, x, y, config.occupied, in_place_reach);
      displaced += moved && !here && a.at(x, y).known();
      in_place += here && !moved;
    }
  }
  if (displaced <= in_place) return false;
  const map::CellBounds area{w.min_x - grow, w.min_y - grow, w.max_x + grow, w.max_y + grow};
  const int block = config.block_m > 0.0 ? std::max(1, static_cast<int>(std::lround(config.block_m / cell)))
                                         : std::max(area.width(), area.height());
  const int blocks_x = (area.width() + block - 1) / block, blocks_y = (area.height() + block - 1) / block;
  std::vector<int> block_displaced(static_cast<std::size_t>(blocks_x) * blocks_y, 0),
      block_in_place(block_displaced.size(), 0);
  const auto block_of = [&](int x, int y) {
    return static_cast<std::size_t>((y - area.min_y) / block) * blocks_x + (x - area.min_x) / block;
  };
  for (int y = area.min_y; y <= area.max_y; ++y) {
    for (int x = area.min_x; x <= area.max_x; ++x) {
      if (b.at(x, y).probability() <= config.occupied) continue;
      const bool moved = wall_near(a, x - ox, y - oy, config.occupied), here = wall_near(a, x, y, config.occupied);
      if (moved && !here) {
        xs.push_back(x);
        ys.push_back(y);
      }
      if (config.block_m > 0.0) {
        block_displaced[block_of(x, y)] += moved && !here && a.at(x, y).known();
        block_in_place[block_of(x, y)] += here && !moved;
      }
    }
  }
  if (config.block_m > 0.0) {
    std::size_t kept = 0;
    for (std::size_t i = 0; i < xs.size(); ++i) {
      const std::size_t k = block_of(xs[i], ys[i]);
      if (block_displaced[k] > block_in_place[k]) xs[kept] = xs[i], ys[kept++] = ys[i];
    }
    xs.resize(kept), ys.resize(kept);
  }
  if (xs.size() < 20) return true;
  std::sort(xs.begin(), xs.end());
  std::sort(ys.begin(), ys.end());
  const std::size_t lo = xs.size() * 2 / 100, hi = xs.size() - 1 - xs.size() * 2 / 100;
  const int m = static_cast<int>(std::ceil(0.2 / cell));
  map::CellBounds moved{xs[lo] - m, ys[lo] - m, xs[hi] + m, ys[hi] + m};
  region->cells = {std::min(moved.min_x, moved.min_x - ox), std::min(moved.min_y, moved.min_y - oy),
                   std::max(moved.max_x, moved.max_x - ox), std::max(moved.max_y, moved.max_y - oy)};
  return true;
}


// Where ORB finds no cluster: blocks whose walls in b contradict a are
// searched for the offset that explains them (see ConflictConfig). Cells
// are tested on bitmaps over `bounds`, dilated once: a's walls within one
// cell (the reach grow_region's "moved" uses), within the tolerance (its
// "in place"), and b's walls within one cell.
void seed_regions(const TbmGrid& a, const TbmGrid& b, const map::CellBounds& bounds, const ConflictConfig& config,
                  ConflictReport* report) {
  const double cell = a.cell_size_m();
  const int width = bounds.width(), height = bounds.height();
  cv::Mat a_wall(height, width, CV_8UC1, cv::Scalar(0)), b_wall = a_wall.clone(), a_known = a_wall.clone();
  for (int y = bounds.min_y; y <= bounds.max_y; ++y) {
    unsigned char* ra = a_wall.ptr<unsigned char>(y - bounds.min_y);
    unsigned char* rb = b_wall.ptr<unsigned char>(y - bounds.min_y);
    unsigned char* rk = a_known.ptr<unsigned char>(y - bounds.min_y);
    for (int x = bounds.min_x; x <= bounds.max_x; ++x) {
      const map::TbmCell& ca = a.at(x, y);
      ra[x - bounds.min_x] = ca.probability() > config.occupied;
      rk[x - bounds.min_x] = ca.known();
      rb[x - bounds.min_x] = b.at(x, y).probability() > config.occupied;
    }
  }
  const int tolerance = std::max(1, static_cast<int>(std::ceil(config.consistent_tolerance_m / cell - 1e-9)));
  cv::Mat a_near, a_in_place, b_near;
  cv::dilate(a_wall, a_near, cv::Mat::ones(3, 3, CV_8UC1));
  cv::dilate(a_wall, a_in_place, cv::Mat::ones(2 * tolerance + 1, 2 * tolerance + 1, CV_8UC1));
  cv::dilate(b_wall, b_near, cv::Mat::ones(3, 3, CV_8UC1));
  // "Moved there": a wall of a within a cell, and no wall of b (the content
  // a holds there is what b misses). A door closed in b slides along its own
  // wall onto a's, but b holds that wall too: not a move.
  const cv::Mat target = a_near.mul(1 - b_near);  // 0 / 1
  // b's walls that contradict a: a observed the cell and has no wall within the tolerance (0 / 1).
  const cv::Mat contradicting = b_wall.mul(a_known).mul(1 - a_in_place);
  const int block = std::max(1, static_cast<int>(std::lround((config.block_m > 0.0 ? config.block_m : 2.0) / cell)));
  const int blocks_x = (width + block - 1) / block, blocks_y = (height + block - 1) / block;
  std::vector<std::pair<int, int>> seeds;  // (contradicting walls, block index)
  for (int by = 0; by < blocks_y; ++by) {
    for (int bx = 0; bx < blocks_x; ++bx) {
      const cv::Rect cells(bx * block, by * block, std::min(block, width - bx * block), std::min(block, height - by * block));
      const int count = cv::countNonZero(contradicting(cells));
      if (count >= config.seed_min_walls) seeds.emplace_back(count, by * blocks_x + bx);
    }
  }
  std::sort(seeds.begin(), seeds.end(), std::greater<>());
  const int reach = static_cast<int>(std::floor(config.max_offset_m / cell + 1e-9));
  const double min_sq = std::pow(config.min_offset_m / cell, 2), max_sq = std::pow(config.max_offset_m / cell, 2);
  for (const auto& [count, index] : seeds) {
    const int bx = index % blocks_x, by = index / blocks_x;
    const int cx = bounds.min_x + bx * block + block / 2, cy = bounds.min_y + by * block + block / 2;
    if (report->cells().contains(cx, cy)) continue;
    ++report->seeds;
    // The block and half a block around it.
    const int u0 = std::max(0, bx * block - block / 2), u1 = std::min(width - 1, (bx + 1) * block + block / 2 - 1);
    const int v0 = std::max(0, by * block - block / 2), v1 = std::min(height - 1, (by + 1) * block + block / 2 - 1);
    // The count of contradicting walls each offset puts on the target, as
    // one correlation: the window's walls (template) over the target around
    // it, zero outside the bounds. The counts are integers (at most the
    // window's cells); the correlation's floating point (a DFT) is far within
    // the rounding to them.
    const int ww = u1 - u0 + 1, wh = v1 - v0 + 1;
    cv::Mat walls;
    contradicting(cv::Rect(u0, v0, ww, wh)).convertTo(walls, CV_32FC1);
    const int total = cv::countNonZero(walls);
    if (total == 0) continue;
    const cv::Rect inside = cv::Rect(u0 - reach, v0 - reach, ww + 2 * reach, wh + 2 * reach) & cv::Rect(0, 0, width, height);
    cv::Mat around(wh + 2 * reach, ww + 2 * reach, CV_32FC1, cv::Scalar(0.0f)), counts;
    target(inside).convertTo(around(cv::Rect(inside.x - (u0 - reach), inside.y - (v0 - reach), inside.width, inside.height)),
                             CV_32FC1);
    cv::matchTemplate(around, walls, counts, cv::TM_CCORR);
    // An offset (ox, oy) puts the wall at window cell (u, v) on target cell (u - ox, v - oy).
    int best = -1;
    std::vector<std::pair<int, int>> tied;  // the offsets that explain `best`, in the search's order
    for (int oy = -reach; oy <= reach; ++oy) {
      for (int ox = -reach; ox <= reach; ++ox) {
        const double sq = static_cast<double>(ox) * ox + static_cast<double>(oy) * oy;
        if (sq < min_sq || sq > max_sq) continue;
        const int explained = static_cast<int>(std::lround(counts.at<float>(reach - oy, reach - ox)));
        if (explained > best) best = explained, tied.clear();
        if (explained == best) tied.emplace_back(ox, oy);
      }
    }
    if (tied.empty() || best < config.seed_explained * total) continue;
    // Within a cell every offset next to the true one lands too: ties are
    // broken by the walls each puts exactly on a's where b holds none (no
    // reach), not by the order of the search. Counted only for the few
    // offsets tied, of a seed that is taken.
    int best_ox = tied.front().first, best_oy = tied.front().second;
    if (tied.size() > 1) {
      std::vector<cv::Point> wall_cells;
      cv::findNonZero(contradicting(cv::Rect(u0, v0, ww, wh)), wall_cells);
      int best_exact = -1;
      for (const auto& [ox, oy] : tied) {
        int on_walls = 0;
        for (const cv::Point& w : wall_cells) {
          const int u = u0 + w.x - ox, v = v0 + w.y - oy;
          on_walls += u >= 0 && v >= 0 && u < width && v < height && a_wall.at<unsigned char>(v, u) &&
                      !b_near.at<unsigned char>(v, u);
        }
        if (on_walls > best_exact) best_exact = on_walls, best_ox = ox, best_oy = oy;
      }
    }
    ConflictRegion region;
    region.cells = {bounds.min_x + u0, bounds.min_y + v0, bounds.min_x + u1, bounds.min_y + v1};
    region.offset_x_m = best_ox * cell;
    region.offset_y_m = best_oy * cell;
    region.matches = 0;
    region.from_walls = true;
    if (config.grow_m > 0.0 && !grow_region(a, b, config, &region)) continue;
    report->regions.push_back(region);
    ++report->seeded_regions;
  }
}

}  // namespace

CellRegions ConflictReport::cells() const {
  CellRegions out;
  for (const ConflictRegion& r : regions) out.boxes.push_back(r.cells);
  return out;
}

void validate(const ConflictConfig& c) {
  const auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("conflict detection: ") + what);
  };
  require(c.orb_features >= 10, "orb_features must be >= 10");
  require(c.occupied > 0.5 && c.occupied < 1.0, "occupied must be in (0.5, 1)");
  require(c.consistent_tolerance_m > 0.0, "consistent_tolerance_m must be > 0");
  require(c.min_offset_m >= c.consistent_tolerance_m, "min_offset_m must be >= consistent_tolerance_m");
  require(c.max_offset_m > c.min_offset_m, "max_offset_m must be > min_offset_m");
  require(c.cluster_tolerance_m > 0.0 && c.cluster_radius_m > 0.0, "cluster sizes must be > 0");
  require(c.min_cluster_matches >= 2, "min_cluster_matches must be >= 2");
  require(c.region_margin_m >= 0.0, "region_margin_m must be >= 0");
  require(c.grow_m >= 0.0 && c.block_m >= 0.0, "grow_m and block_m must be >= 0");
  require(c.max_hamming > 0 && c.max_hamming <= 256, "max_hamming must be in (0, 256]");
  require(c.seed_min_walls >= 0, "seed_min_walls must be >= 0 (0: off)");
  require(c.seed_explained > 0.0 && c.seed_explained <= 1.0, "seed_explained must be in (0, 1]");
}

ConflictReport detect_conflicts(const TbmGrid& a, const TbmGrid& b, const ConflictConfig& config) {
  validate(config);
  if (std::abs(a.cell_size_m() - b.cell_size_m()) > 1e-9) {
    throw std::invalid_argument("conflict detection: the maps' cell sizes differ");
  }
  ConflictReport report;
  const double start = common::thread_cpu_ms();
  const map::CellBounds bounds = join(a.bounds(), b.bounds());
  if (bounds.empty()) return report;
  const double cell = a.cell_size_m();
  const cv::Mat image_a = draw_walls(a, bounds, config.occupied), image_b = draw_walls(b, bounds, config.occupied);
  cv::Ptr<cv::ORB> orb = cv::ORB::create(config.orb_features);
  std::vector<cv::KeyPoint> keys_a, keys_b;
  cv::Mat desc_a, desc_b;
  orb->detectAndCompute(image_a, cv::noArray(), keys_a, desc_a);
  orb->detectAndCompute(image_b, cv::noArray(), keys_b, desc_b);
  report.keypoints_a = static_cast<int>(keys_a.size());
  report.keypoints_b = static_cast<int>(keys_b.size());
  std::vector<Match> displaced;
  if (!desc_a.empty() && !desc_b.empty()) {
    // Matches are looked for only within max_offset_m (the maps are in one
    // frame: anything further is a different place), best Hamming distance
    // both ways (mutual), on a bucket grid of that size.
    const auto metres = [&](const cv::Point2f& p, double* x, double* y) {
      *x = (bounds.min_x + p.x + 0.5) * cell;
      *y = (bounds.max_y - p.y + 0.5) * cell;
    };
    const double reach_px = config.max_offset_m / cell;
    const auto bucket = [&](const cv::Point2f& p) {
      return std::make_pair(static_cast<int>(p.x / reach_px), static_cast<int>(p.y / reach_px));
    };
    std::map<std::pair<int, int>, std::vector<int>> buckets_b;
    for (std::size_t j = 0; j < keys_b.size(); ++j) buckets_b[bucket(keys_b[j].pt)].push_back(static_cast<int>(j));
    const auto hamming = [&](int i, int j) { return cv::norm(desc_a.row(i), desc_b.row(j), cv::NORM_HAMMING); };
    std::vector<int> best_for_a(keys_a.size(), -1);
    std::vector<double> best_a_dist(keys_a.size(), 1e9), second_a_dist(keys_a.size(), 1e9);
    std::vector<int> best_for_b(keys_b.size(), -1);
    std::vector<double> best_b_dist(keys_b.size(), 1e9);
    const double reach_sq = reach_px * reach_px;
    for (std::size_t i = 0; i < keys_a.size(); ++i) {
      const auto [bx, by] = bucket(keys_a[i].pt);
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = buckets_b.find({bx + dx, by + dy});
          if (it == buckets_b.end()) continue;
          for (int j : it->second) {
            const cv::Point2f d = keys_b[static_cast<std::size_t>(j)].pt - keys_a[i].pt;
            if (d.x * d.x + d.y * d.y > reach_sq) continue;
            const double h = hamming(static_cast<int>(i), j);
            if (h < best_a_dist[i]) {
              second_a_dist[i] = best_a_dist[i];
              best_a_dist[i] = h, best_for_a[i] = j;
            } else if (h < second_a_dist[i]) {
              second_a_dist[i] = h;
            }
            if (h < best_b_dist[static_cast<std::size_t>(j)]) {
              best_b_dist[static_cast<std::size_t>(j)] = h;
              best_for_b[static_cast<std::size_t>(j)] = static_cast<int>(i);
            }
          }
        }
      }
    }
    for (std::size_t i = 0; i < keys_a.size(); ++i) {
      const int j = best_for_a[i];
      if (j < 0 || best_for_b[static_cast<std::size_t>(j)] != static_cast<int>(i)) continue;
      if (best_a_dist[i] > config.max_hamming) continue;
      // Distinct (Lowe's ratio; off by default: a match is only a hypothesis, the
      // walls around its cluster decide in grow_region).
      if (best_a_dist[i] > config.ratio * second_a_dist[i]) continue;
      ++report.matches;
      Match d;
      metres(keys_a[i].pt, &d.ax, &d.ay);
      metres(keys_b[static_cast<std::size_t>(j)].pt, &d.bx, &d.by);
      d.dx = d.bx - d.ax;
      d.dy = d.by - d.ay;
      const double offset = std::hypot(d.dx, d.dy);
      if (offset < config.consistent_tolerance_m) {
        ++report.consistent;
      } else if (offset >= config.min_offset_m && offset <= config.max_offset_m) {
        displaced.push_back(d);
      }
    }
  }
  // Clusters: the displaced matches that share an offset and lie together.
  for (std::size_t i = 0; i < displaced.size(); ++i) {
    if (displaced[i].used) continue;
    std::vector<std::size_t> members;
    for (std::size_t j = i; j < displaced.size(); ++j) {
      if (displaced[j].used) continue;
      if (std::hypot(displaced[j].dx - displaced[i].dx, displaced[j].dy - displaced[i].dy) > config.cluster_tolerance_m)
        continue;
      if (std::hypot(displaced[j].ax - displaced[i].ax, displaced[j].ay - displaced[i].ay) > config.cluster_radius_m)
        continue;
      members.push_back(j);
    }
    if (static_cast<int>(members.size()) < config.min_cluster_matches) continue;
    double min_x = 1e300, min_y = 1e300, max_x = -1e300, max_y = -1e300, sx = 0, sy = 0;
    for (std::size_t j : members) {
      Match& m = displaced[j];
      m.used = true;
      min_x = std::min({min_x, m.ax, m.bx}), max_x = std::max({max_x, m.ax, m.bx});
      min_y = std::min({min_y, m.ay, m.by}), max_y = std::max({max_y, m.ay, m.by});
      sx += m.dx, sy += m.dy;
    }
    ConflictRegion region;
    const double margin = config.region_margin_m;
    region.cells = {static_cast<int>(std::floor((min_x - margin) / cell)), static_cast<int>(std::floor((min_y - margin) / cell)),
                    static_cast<int>(std::floor((max_x + margin) / cell)), static_cast<int>(std::floor((max_y + margin) / cell))};
    region.offset_x_m = sx / members.size();
    region.offset_y_m = sy / members.size();
    region.matches = static_cast<int>(members.size());
    if (config.grow_m > 0.0 && !grow_region(a, b, config, &region)) continue;
    report.regions.push_back(region);
  }
  if (config.seed_min_walls > 0) seed_regions(a, b, bounds, config, &report);
  if (!report.regions.empty()) {
    CellRegions regions, clusters;
    for (const ConflictRegion& r : report.regions) {
      regions.boxes.push_back(r.cells);
      if (!r.from_walls) clusters.boxes.push_back(r.cells);
    }
    std::size_t known = 0, flagged = 0, by_clusters = 0;
    for (int y = bounds.min_y; y <= bounds.max_y; ++y) {
      for (int x = bounds.min_x; x <= bounds.max_x; ++x) {
        if (!a.at(x, y).known() && !b.at(x, y).known()) continue;
        ++known;
        flagged += regions.contains(x, y);
        by_clusters += clusters.contains(x, y);
      }
    }
    report.flagged_share = known ? static_cast<double>(flagged) / known : 0.0;
    report.cluster_flagged_share = known ? static_cast<double>(by_clusters) / known : 0.0;
  }
  report.cpu_ms = common::thread_cpu_ms() - start;
  return report;
}

}  // namespace flock_slam::flock
