#include "flock_slam/flock/relative_pose.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <stdexcept>
#include <unordered_set>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/common/random.h"
#include "flock_slam/matching/monte_carlo_matcher.h"

namespace flock_slam::flock {
namespace {


std::string format(const char* pattern, double a, double b, double c = 0.0) {
  char text[200];
  std::snprintf(text, sizeof(text), pattern, a, b, c);
  return text;
}

}  // namespace

const char* to_string(MatchVerdict verdict) {
  switch (verdict) {
    case MatchVerdict::kAccepted: return "accepted";
    case MatchVerdict::kTooFewPoints: return "too few points";
    case MatchVerdict::kWeak: return "weak";
    case MatchVerdict::kAmbiguous: return "ambiguous";
  }
  return "unknown";
}

bool relations_within(const geometry::Pose2& a, const geometry::Pose2& b, const geometry::Pose2& peer_pose,
                      double metres, double radians) {
  const geometry::Pose2 d = (a * peer_pose).between(b * peer_pose);
  return d.translation_norm() <= metres && std::abs(d.theta()) <= radians;
}

void validate(const RelativePoseConfig& c) {
  const auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("relative pose: " + what);
  };
  require(c.window_translation_m > 0.0 && c.window_translation_m <= 50.0, "window_translation_m must be in (0, 50]");
  require(c.window_rotation_rad >= 0.0 && c.window_rotation_rad <= M_PI + 1e-9, "window_rotation_rad must be in [0, pi]");
  require(c.coarsen >= 1 && c.coarsen <= 8, "coarsen must be in [1, 8]");
  require(c.levels >= 0 && c.levels <= 10, "levels must be in [0, 10]");
  require(c.search_point_spacing_m >= 0.0 && c.refine_point_spacing_m >= 0.0, "point spacings must be >= 0");
  require(c.search_max_range_m >= 0.0, "search_max_range_m must be >= 0");
  require(c.refine_window_m >= 0.0 && c.refine_window_rad >= 0.0, "refine windows must be >= 0");
  require(c.min_score >= 0.0 && c.min_score <= 1.0, "min_score must be in [0, 1]");
  require(c.max_ambiguity > 0.0 && c.max_ambiguity <= 1.0, "max_ambiguity must be in (0, 1]");
  require(c.ambiguity_min_t >= 0.0 && c.ambiguity_min_t <= 100.0, "ambiguity_min_t must be in [0, 100]");
  require(c.ambiguity_block_m > 0.0 && c.ambiguity_block_m <= 10.0, "ambiguity_block_m must be in (0, 10]");
  require(c.coarse_share > 0.0 && c.coarse_share <= 1.0, "coarse_share must be in (0, 1]");
  require(c.max_candidates >= 1 && c.max_candidates <= 100, "max_candidates must be in [1, 100]");
  require(c.min_points >= 1, "min_points must be >= 1");
  require(c.min_observed_share >= 0.0 && c.min_observed_share <= 1.0, "min_observed_share must be in [0, 1]");
  require(c.recent_scans >= 0 && c.recent_scans <= 1000, "recent_scans must be in [0, 1000]");
  require(c.hypothesis_tolerance_m >= 0.0 && c.hypothesis_tolerance_m <= 5.0, "hypothesis_tolerance_m must be in [0, 5]");
  require(c.hypothesis_tolerance_rad >= 0.0 && c.hypothesis_tolerance_rad <= M_PI,
          "hypothesis_tolerance_rad must be in [0, pi]");
  require(c.range_tolerance_m >= 0.0 && c.range_tolerance_m <= 10.0, "range_tolerance_m must be in [0, 10]");
  require(c.range_speed_mps >= 0.0 && c.range_speed_mps <= 10.0, "range_speed_mps must be in [0, 10]");
  require(c.range_max_age_s >= 0.0 && c.range_max_age_s <= 60.0, "range_max_age_s must be in [0, 60]");
  require(c.polish_evaluations >= 0 && c.polish_evaluations <= 100000, "polish_evaluations must be in [0, 100000]");
  require(c.polish_sigma_rad > 0.0 && c.polish_sigma_rad <= 1.0, "polish_sigma_rad must be in (0, 1]");
  require(c.polish_levels >= 1 && c.polish_levels <= 10, "polish_levels must be in [1, 10]");
  require(c.polish_max_turn_rad >= 0.0 && c.polish_max_turn_rad <= 1.0, "polish_max_turn_rad must be in [0, 1]");
  require(c.unknown_score >= 0.0 && c.unknown_score < 0.5, "unknown_score must be in [0, 0.5)");
  require(c.map_query_radius_m >= 0.0 && c.map_query_radius_m <= 30.0, "map_query_radius_m must be in [0, 30]");
  require(c.map_query_rays >= 8 && c.map_query_rays <= 10000, "map_query_rays must be in [8, 10000]");
  require(c.map_query_occupied > 0.5 && c.map_query_occupied <= 1.0, "map_query_occupied must be in (0.5, 1]");
}

RelativePoseEstimator::RelativePoseEstimator(const map::GridMap<map::TbmCell>& map, const RelativePoseConfig& config)
    : config_(config), map_(&map) {
  validate(config);
  if (map.bounds().empty()) throw std::invalid_argument("relative pose: the map is empty");
  const double start = common::thread_cpu_ms();
  const float unknown = static_cast<float>(config.unknown_score);
  coarse_ = std::make_unique<matching::MatchGrid>(map, config.levels, 1 << config.levels, config.coarsen, unknown);
  fine_ = std::make_unique<matching::MatchGrid>(map, 2, 4, 1, unknown);
  build_ms_ = common::thread_cpu_ms() - start;
}

RelativePoseEstimator::~RelativePoseEstimator() = default;

std::size_t RelativePoseEstimator::grid_bytes() const { return coarse_->bytes() + fine_->bytes(); }

namespace {

// Thinned to spacing_m: along the list (a scan, in angle order: drop a
// point closer than that to the last kept one), or with `voxel` at most one
// point per square of that size (cells in raster order).
void append_thinned(const std::vector<geometry::Point2>& in, double spacing_m, double max_range_m, bool voxel,
                    matching::ScanPoints* out) {
  std::unordered_set<std::uint64_t> taken;
  const double spacing_sq = spacing_m * spacing_m;
  bool have_last = false;
  geometry::Point2 last;
  for (const geometry::Point2& p : in) {
    if (max_range_m > 0.0 && std::hypot(p.x, p.y) > max_range_m) continue;
    if (spacing_m > 0.0 && voxel) {
      const auto kx = static_cast<std::uint32_t>(static_cast<std::int32_t>(std::floor(p.x / spacing_m)));
      const auto ky = static_cast<std::uint32_t>(static_cast<std::int32_t>(std::floor(p.y / spacing_m)));
      if (!taken.insert((static_cast<std::uint64_t>(kx) << 32) | ky).second) continue;
    } else if (spacing_m > 0.0 && have_last) {
      const double dx = p.x - last.x, dy = p.y - last.y;
      if (dx * dx + dy * dy < spacing_sq) continue;
    }
    last = p;
    have_last = true;
    out->points.push_back(p);
    out->weights.push_back(1.0f);
    out->weight_sum += 1.0;
  }
}

// Every cell of `map` within radius_m of `pose` at least `occupied` likely,
// in the pose's frame, seen or not from there.
std::vector<geometry::Point2> map_walls(const map::GridMap<map::TbmCell>& map, const geometry::Pose2& pose,
                                        double radius_m, double occupied) {
  std::vector<geometry::Point2> points;
  const double c = map.cell_size_m();
  const map::CellIndex centre = map.index({pose.x(), pose.y()});
  const int r = static_cast<int>(std::ceil(radius_m / c));
  const geometry::Pose2 inverse = pose.inverse();
  for (int y = centre.y - r; y <= centre.y + r; ++y) {
    for (int x = centre.x - r; x <= centre.x + r; ++x) {
      if (map.at(x, y).probability() < occupied) continue;
      const geometry::Point2 p = inverse * geometry::Point2{(x + 0.5) * c, (y + 0.5) * c};
      if (p.x * p.x + p.y * p.y <= radius_m * radius_m) points.push_back(p);
    }
  }
  return points;
}

}  // namespace

std::vector<geometry::Point2> virtual_scan(const map::GridMap<map::TbmCell>& map, const geometry::Pose2& pose,
                                           double radius_m, int rays, double occupied) {
  std::vector<geometry::Point2> points;
  const double step = map.cell_size_m() * 0.5;
  const int steps = static_cast<int>(radius_m / step);
  for (int k = 0; k < rays; ++k) {
    const double a = -M_PI + 2.0 * M_PI * k / rays;
    const double c = std::cos(a), s = std::sin(a);
    for (int i = 1; i <= steps; ++i) {
      const double r = i * step;
      const map::CellIndex cell = map.index(pose * geometry::Point2{r * c, r * s});
      if (map.at(cell.x, cell.y).probability() >= occupied) {
        points.push_back({r * c, r * s});
        break;
      }
    }
  }
  return points;
}

namespace {
std::vector<geometry::Point2> every_return(const geometry::LaserScan& scan) {
  matching::ScanPointsConfig all;
  all.weighted = false;
  all.merge_within_m = 0.0;  // every return: the grid search's own thinning decides
  return matching::make_scan_points(scan, all).points;
}
}  // namespace

void RecentScans::add(const geometry::LaserScan& scan, const geometry::Pose2& pose, bool frame_moved) {
  if (frame_moved) scans_.clear();
  if (config_.recent_scans <= 0) return;
  if (!scans_.empty()) {
    const geometry::Pose2 step = scans_.back().pose.between(pose);
    if (step.translation_norm() < config_.recent_spacing_m && std::abs(step.theta()) < config_.recent_turn_rad) return;
  }
  scans_.push_back({pose, every_return(scan)});
  if (static_cast<int>(scans_.size()) > config_.recent_scans) scans_.erase(scans_.begin());
}

std::vector<geometry::Point2> RecentScans::view(const geometry::Pose2& now) const {
  std::vector<geometry::Point2> out;
  const geometry::Pose2 to_now = now.inverse();
  for (auto it = scans_.rbegin(); it != scans_.rend(); ++it) {
    const geometry::Pose2 t = to_now * it->pose;
    if (t.translation_norm() < 1e-9 && std::abs(t.theta()) < 1e-9) continue;  // the scan at `now`: the query has it
    for (const geometry::Point2& p : it->points) out.push_back(t * p);
  }
  return out;
}

QueryPoints make_query(const geometry::LaserScan* scan, const map::GridMap<map::TbmCell>* own_map,
                       const geometry::Pose2& own_pose, const RelativePoseConfig& config,
                       const std::vector<geometry::Point2>* recent) {
  std::vector<geometry::Point2> points, walls;
  if (scan) points = every_return(*scan);
  // Several scans overlap: thinned by squares like the map's walls (the view is newest scan first).
  if (recent) walls = *recent;
  if (own_map && config.map_query_radius_m > 0.0) {
    if (config.map_query_visible_only) {
      const std::vector<geometry::Point2> more =
          virtual_scan(*own_map, own_pose, config.map_query_radius_m, config.map_query_rays, config.map_query_occupied);
      points.insert(points.end(), more.begin(), more.end());
    } else {
      const std::vector<geometry::Point2> more =
          map_walls(*own_map, own_pose, config.map_query_radius_m, config.map_query_occupied);
      walls.insert(walls.end(), more.begin(), more.end());
    }
  }
  QueryPoints query;
  append_thinned(points, config.search_point_spacing_m, config.search_max_range_m, false, &query.search);
  append_thinned(walls, config.search_point_spacing_m, config.search_max_range_m, true, &query.search);
  append_thinned(points, config.refine_point_spacing_m, 0.0, false, &query.refine);
  append_thinned(walls, config.refine_point_spacing_m, 0.0, true, &query.refine);
  return query;
}

namespace {
void set_ring(const RangeRing* ring, matching::BranchAndBoundConfig* c) {
  if (!ring) return;
  c->ring_x = ring->x;
  c->ring_y = ring->y;
  c->ring_min_m = ring->min_m;
  c->ring_max_m = ring->max_m;
}
}  // namespace

matching::BranchAndBoundResult RelativePoseEstimator::refine(const matching::ScanPoints& points,
                                                             const geometry::Pose2& around,
                                                             const RangeRing* ring) const {
  matching::BranchAndBoundConfig local;
  set_ring(ring, &local);
  local.window_translation_m = config_.refine_window_m;
  local.window_rotation_rad = config_.refine_window_rad;
  local.levels = 2;
  return matching::branch_and_bound_match(*fine_, points, around, local);
}

RelativePoseEstimator::Fit RelativePoseEstimator::fit_at(const matching::ScanPoints& points,
                                                         const geometry::Pose2& pose) const {
  Fit fit;
  if (points.weight_sum <= 0.0) return fit;
  const double inv = 1.0 / fine_->cell_size_m();
  double sum = 0.0, observed_weight = 0.0, observed_sum = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const geometry::Point2 p = pose * points.points[i];
    const int cx = static_cast<int>(std::floor(p.x * inv)), cy = static_cast<int>(std::floor(p.y * inv));
    const double v = points.weights[i] * fine_->at(0, cx, cy);
    sum += v;
    if (map_->at(cx, cy).known()) observed_weight += points.weights[i], observed_sum += v;
  }
  fit.score = sum / points.weight_sum;
  fit.observed_share = observed_weight / points.weight_sum;
  fit.observed_score = observed_weight > 0.0 ? observed_sum / observed_weight : 0.0;
  return fit;
}

RelativePoseEstimator::PairedBase RelativePoseEstimator::paired_base(const matching::ScanPoints& points,
                                                                    const geometry::Pose2& best) const {
  // Blocks of the query (its own frame), numbered in the order of their keys.
  const double inv = 1.0 / fine_->cell_size_m(), block = 1.0 / config_.ambiguity_block_m;
  PairedBase base;
  base.best.resize(points.size());
  base.block.resize(points.size());
  std::map<std::pair<long, long>, std::size_t> keys;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const geometry::Point2& q = points.points[i];
    const geometry::Point2 a = best * q;
    base.best[i] = fine_->at(0, static_cast<int>(std::floor(a.x * inv)), static_cast<int>(std::floor(a.y * inv)));
    keys.emplace(std::make_pair(static_cast<long>(std::floor(q.x * block)), static_cast<long>(std::floor(q.y * block))), 0);
  }
  for (auto& [key, index] : keys) index = base.blocks++;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const geometry::Point2& q = points.points[i];
    base.block[i] = keys.at({static_cast<long>(std::floor(q.x * block)), static_cast<long>(std::floor(q.y * block))});
  }
  return base;
}

double RelativePoseEstimator::lead_t(const matching::ScanPoints& points, const PairedBase& base,
                                     const geometry::Pose2& other) const {
  // Each block: the weighted mean of its points' occupancy at the best pose
  // minus at `other`.
  const double inv = 1.0 / fine_->cell_size_m();
  std::vector<std::pair<double, double>> blocks(base.blocks, {0.0, 0.0});  // sum of w * difference, sum of w
  for (std::size_t i = 0; i < points.size(); ++i) {
    const geometry::Point2 b = other * points.points[i];
    const double sb = fine_->at(0, static_cast<int>(std::floor(b.x * inv)), static_cast<int>(std::floor(b.y * inv)));
    auto& acc = blocks[base.block[i]];
    acc.first += points.weights[i] * (base.best[i] - sb);
    acc.second += points.weights[i];
  }
  double n = 0.0, sum = 0.0, sum2 = 0.0;
  for (const auto& acc : blocks) {
    if (acc.second <= 0.0) continue;
    const double d = acc.first / acc.second;
    n += 1.0, sum += d, sum2 += d * d;
  }
  if (n < 2.0) return 0.0;
  const double mean = sum / n, variance = std::max(0.0, (sum2 - sum * mean) / (n - 1.0));
  if (variance <= 0.0) return mean > 0.0 ? std::numeric_limits<double>::infinity() : 0.0;
  return mean / std::sqrt(variance / n);
}

double RelativePoseEstimator::score_at(const QueryPoints& query, const geometry::Pose2& pose) const {
  return fit_at(query.refine, pose).score;
}

RelativePoseResult RelativePoseEstimator::estimate(const geometry::LaserScan& scan, const geometry::Pose2& prior) const {
  return estimate(make_query(&scan, nullptr, geometry::Pose2(), config_), prior);
}

RelativePoseResult RelativePoseEstimator::estimate(const QueryPoints& query, const geometry::Pose2& prior,
                                                  const RangeRing* ring) const {
  const matching::ScanPoints& search_points = query.search;
  const matching::ScanPoints& refine_points = query.refine;
  RelativePoseResult result;
  result.pose = prior;
  result.points = static_cast<int>(search_points.size());
  result.ringed = ring != nullptr;
  const double start = common::thread_cpu_ms();
  if (static_cast<int>(search_points.size()) < config_.min_points || refine_points.size() == 0) {
    result.verdict = MatchVerdict::kTooFewPoints;
    result.reason = "only " + std::to_string(search_points.size()) + " usable points (need " +
                    std::to_string(config_.min_points) + ")";
    return result;
  }
  matching::BranchAndBoundConfig global;
  global.window_translation_m = config_.window_translation_m;
  global.window_rotation_rad = config_.window_rotation_rad;
  global.levels = config_.levels;
  global.runner_up_min_distance_m = config_.runner_up_min_distance_m;
  global.runner_up_min_rotation_rad = config_.runner_up_min_rotation_rad;
  global.exact_runner_up_share = config_.coarse_share;
  global.runner_up_candidates = config_.max_candidates;
  // The coarse grid's scores are max-pooled, about an upper bound of the
  // fine ones: nothing above min_score there, nothing to refine.
  global.min_score = config_.min_score;
  set_ring(ring, &global);
  const matching::BranchAndBoundResult coarse = matching::branch_and_bound_match(*coarse_, search_points, prior, global);
  result.nodes = coarse.nodes;
  if (!coarse.found) {
    result.cpu_ms = common::thread_cpu_ms() - start;
    result.verdict = MatchVerdict::kWeak;
    result.weak = WeakReason::kNothingInWindow;
    result.reason = format("weak match: no pose in the window scores min_score %.3f (%.0f nodes)", config_.min_score,
                           static_cast<double>(coarse.nodes));
    if (ring) result.reason += format(" at the measured range (%.2f-%.2f m)", ring->min_m, ring->max_m);
    return result;
  }
  result.coarse_score = coarse.score;
  // The best and every runner-up candidate at full resolution: the fine
  // scores decide (coarse cells blur a corridor's length).
  matching::BranchAndBoundResult best = refine(refine_points, coarse.pose, ring);
  result.nodes += best.nodes;
  result.candidates = static_cast<int>(coarse.candidates.size());
  double runner_up = 0.0;
  geometry::Pose2 runner_up_pose = coarse.pose;
  std::vector<matching::BranchAndBoundResult> refined;
  for (const auto& candidate : coarse.candidates) {
    matching::BranchAndBoundResult r = refine(refine_points, candidate.pose, ring);
    result.nodes += r.nodes;
    if (r.score > best.score) std::swap(r, best);
    const bool apart = matching::poses_apart(r.pose, best.pose, config_.runner_up_min_distance_m,
                                             config_.runner_up_min_rotation_rad);
    if (apart && r.score > runner_up) runner_up = r.score, runner_up_pose = r.pose;
    refined.push_back(std::move(r));
  }
  const bool paired = config_.ambiguity_min_t > 0.0;
  result.distinct_t = paired ? std::numeric_limits<double>::infinity() : 0.0;
  double least_lead_share = 0.0;  // the share of the contender the best leads least
  const PairedBase base = paired ? paired_base(refine_points, best.pose) : PairedBase();
  for (const matching::BranchAndBoundResult& r : refined) {
    if (matching::poses_apart(r.pose, best.pose, config_.runner_up_min_distance_m, config_.runner_up_min_rotation_rad)) {
      RelativePoseResult::Contender k;
      k.pose = r.pose;
      k.share = best.score > 0.0 ? r.score / best.score : 1.0;
      if (paired) {
        k.t = lead_t(refine_points, base, r.pose);
        k.competes = k.t < config_.ambiguity_min_t;
        if (k.t < result.distinct_t) result.distinct_t = k.t, least_lead_share = k.share;
      } else {
        k.competes = k.share > config_.max_ambiguity;
      }
      result.contenders.push_back(k);
    }
  }
  result.contenders_complete = static_cast<int>(coarse.candidates.size()) < config_.max_candidates;
  if (paired && !result.contenders_complete) result.distinct_t = 0.0;
  const bool competing = !result.contenders_complete ||
                         std::any_of(result.contenders.begin(), result.contenders.end(),
                                     [](const RelativePoseResult::Contender& k) { return k.competes; });
  result.pose = best.pose;
  result.score = best.score;
  if (config_.polish_evaluations > 0) {
    // Below the grid's steps: a local Monte-Carlo search on interpolated
    // occupancy, no prior cost, a fixed seed (the result is reproducible).
    matching::MonteCarloConfig polish;
    polish.budget_evaluations = config_.polish_evaluations;
    polish.sigma_translation_m = map_->cell_size_m();
    polish.sigma_rotation_rad = config_.polish_sigma_rad;
    polish.levels = config_.polish_levels;
    polish.prior_translation_weight = 0.0;
    polish.prior_rotation_weight = 0.0;
    polish.refine_iterations = 0;  // sampled to its budget, as measured in docs/benchmarks.md
    common::Random random(config_.polish_seed);
    const matching::MatchResult m = matching::monte_carlo_match(*map_, refine_points, best.pose, polish, &random);
    const geometry::Pose2 step = best.pose.between(m.pose);
    const double from_centre = ring ? std::hypot(m.pose.x() - ring->x, m.pose.y() - ring->y) : 0.0;
    const bool in_ring = !ring || (from_centre >= ring->min_m && from_centre <= ring->max_m);
    if (step.translation_norm() <= map_->cell_size_m() && std::abs(step.theta()) <= config_.polish_max_turn_rad &&
        in_ring) {
      result.pose = m.pose;
    }
  }
  result.runner_up_score = runner_up;
  result.runner_up = runner_up_pose;
  result.ambiguity = best.score > 0.0 ? runner_up / best.score : 1.0;
  if (!result.contenders_complete) result.ambiguity = std::max(result.ambiguity, 1.0);
  if (config_.score_observed_only) {
    // Which points this map can judge at all: the ones on cells it observed
    // (at the pose `score` is of: the polish moves less than a cell).
    const Fit fit = fit_at(refine_points, best.pose);
    result.observed_share = fit.observed_share;
    result.observed_score = fit.observed_score;
  }
  result.cpu_ms = common::thread_cpu_ms() - start;
  if (config_.score_observed_only && result.observed_share < config_.min_observed_share) {
    result.verdict = MatchVerdict::kWeak;
    result.weak = WeakReason::kUnobserved;
    result.reason = format("weak match: %.2f of the points on cells this map observed, below min_observed_share %.2f",
                           result.observed_share, config_.min_observed_share);
  } else if (config_.score_observed_only && result.observed_score < config_.min_score) {
    result.verdict = MatchVerdict::kWeak;
    result.weak = WeakReason::kLowScore;
    result.reason = format("weak match: score %.3f on observed cells below min_score %.3f", result.observed_score,
                           config_.min_score);
  } else if (!config_.score_observed_only && result.score < config_.min_score) {
    result.verdict = MatchVerdict::kWeak;
    result.weak = WeakReason::kLowScore;
    result.reason = format("weak match: score %.3f below min_score %.3f", result.score, config_.min_score);
  } else if (paired && competing) {
    result.verdict = MatchVerdict::kAmbiguous;
    result.reason = result.contenders_complete
                        ? format("ambiguous: a pose apart is told from the best by %.2f standard errors "
                                 "(ambiguity_min_t %.2f; it scores %.3f of the best)",
                                 result.distinct_t, config_.ambiguity_min_t, least_lead_share)
                        : format("ambiguous: more than %.0f poses apart score near the best (max_candidates %.0f)",
                                 config_.max_candidates - 1, config_.max_candidates);
  } else if (!paired && result.ambiguity > config_.max_ambiguity) {
    result.verdict = MatchVerdict::kAmbiguous;
    result.reason = format("ambiguous: a pose apart scores %.3f of the best or more (max_ambiguity %.3f)",
                           result.ambiguity, config_.max_ambiguity);
  } else {
    result.accepted = true;
    result.verdict = MatchVerdict::kAccepted;
    result.reason = "accepted";
  }
  return result;
}

}  // namespace flock_slam::flock
