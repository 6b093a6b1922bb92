#include "flock_slam/slam/loop_closure.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <queue>
#include <thread>
#include <cstdio>
#include <limits>
#include <unordered_set>
#include <utility>

#include "flock_slam/common/cpu_time.h"

namespace flock_slam::slam {
namespace {

using geometry::Pose2;

// Beams closer together than this share an evenly spaced layout.
constexpr double kEvenSpacingTolerance = 1e-6;

// Nearest-cell score of the query at a pose in a submap's search grid.
double grid_score(const matching::MatchGrid& grid, const matching::ScanPoints& query, const Pose2& pose) {
  if (query.weight_sum <= 0.0) return 0.0;
  const double inv = 1.0 / grid.cell_size_m();
  double sum = 0.0;
  for (std::size_t i = 0; i < query.size(); ++i) {
    const geometry::Point2 p = pose * query.points[i];
    sum += query.weights[i] * grid.at(0, static_cast<int>(std::floor(p.x * inv)), static_cast<int>(std::floor(p.y * inv)));
  }
  return sum / query.weight_sum;
}

// The branch and bound's rotation step for a query: one cell at its farthest point.
double angular_step(const matching::ScanPoints& query, double cell_m) {
  double reach = cell_m;
  for (const geometry::Point2& p : query.points) reach = std::max(reach, std::hypot(p.x, p.y));
  return std::max(1e-3, std::acos(1.0 - cell_m * cell_m / (2.0 * reach * reach)));
}

}  // namespace

MatchSpread match_spread(const matching::MatchGrid& grid, const matching::ScanPoints& query, const Pose2& best,
                         int half_cells, double share, double angular_step_rad) {
  MatchSpread out;
  const double best_score = grid_score(grid, query, best);
  const double c = grid.cell_size_m();
  const double floor_var = c * c / 12.0;  // a cell's own
  double n = 0.0, sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0, syy = 0.0;
  bool edge_x = false, edge_y = false;
  for (int v = -half_cells; v <= half_cells; ++v) {
    for (int u = -half_cells; u <= half_cells; ++u) {
      const double x = u * c, y = v * c;
      if (grid_score(grid, query, Pose2(best.x() + x, best.y() + y, best.theta())) < share * best_score) continue;
      n += 1.0;
      sx += x, sy += y, sxx += x * x, sxy += x * y, syy += y * y;
      edge_x = edge_x || std::abs(u) == half_cells;
      edge_y = edge_y || std::abs(v) == half_cells;
    }
  }
  const double mx = sx / n, my = sy / n;
  out.covariance_xy[0] = sxx / n - mx * mx + floor_var;
  out.covariance_xy[1] = sxy / n - mx * my;
  out.covariance_xy[2] = syy / n - my * my + floor_var;
  // As good as the best to the end of the sweep: the geometry does not fix
  // that direction within it; say so with a spread well beyond the sweep.
  const double beyond = std::pow(2.0 * half_cells * c, 2);
  if (edge_x) out.covariance_xy[0] += beyond;
  if (edge_y) out.covariance_xy[2] += beyond;
  double nr = 0.0, sr = 0.0, srr = 0.0;
  for (int k = -half_cells; k <= half_cells; ++k) {
    const double t = k * angular_step_rad;
    if (grid_score(grid, query, Pose2(best.x(), best.y(), best.theta() + t)) < share * best_score) continue;
    nr += 1.0, sr += t, srr += t * t;
  }
  out.variance_theta = srr / nr - (sr / nr) * (sr / nr) + angular_step_rad * angular_step_rad / 12.0;
  return out;
}

double mahalanobis_sq(const double covariance_xy[3], double variance_theta, const Pose2& offset) {
  const double a = covariance_xy[0], b = covariance_xy[1], d = covariance_xy[2];
  const double det = a * d - b * b;
  const double x = offset.x(), y = offset.y();
  return (d * x * x - 2 * b * x * y + a * y * y) / det + offset.theta() * offset.theta() / variance_theta;
}

CompactScan CompactScan::from(const geometry::LaserScan& scan) {
  CompactScan c;
  c.stamp_ns = scan.stamp_ns;
  c.mount = scan.mount;
  c.range_min_m = static_cast<float>(scan.range_min_m);
  c.range_max_m = static_cast<float>(scan.range_max_m);
  const std::size_t n = scan.beams.size();
  if (n > 0) c.angle_min_rad = static_cast<float>(scan.beams[0].angle_rad);
  if (n > 1) c.angle_increment_rad = static_cast<float>((scan.beams[n - 1].angle_rad - scan.beams[0].angle_rad) / (n - 1));
  bool even = true;
  for (std::size_t i = 0; i < n && even; ++i) {
    even = std::abs(scan.beams[i].angle_rad - (c.angle_min_rad + static_cast<double>(c.angle_increment_rad) * i)) <
           kEvenSpacingTolerance + 1e-6 * std::abs(scan.beams[i].angle_rad);
  }
  if (!even) {
    c.angles.reserve(n);
    for (const geometry::Beam& b : scan.beams) c.angles.push_back(static_cast<float>(b.angle_rad));
  }
  c.ranges.reserve(n);
  for (const geometry::Beam& b : scan.beams) {
    if (b.status == geometry::BeamStatus::kNoReturn) {
      c.ranges.push_back(kNoReturn);
    } else if (b.status != geometry::BeamStatus::kValid) {
      c.ranges.push_back(kUnusable);
    } else {
      const long units = std::lround(b.range_m / kRangeUnitM);
      c.ranges.push_back(static_cast<std::uint16_t>(std::clamp<long>(units, 1, kNoReturn - 1)));
    }
  }
  return c;
}

geometry::LaserScan CompactScan::expand() const {
  geometry::LaserScan scan;
  scan.stamp_ns = stamp_ns;
  scan.mount = mount;
  scan.range_min_m = range_min_m;
  scan.range_max_m = range_max_m;
  scan.beams.resize(ranges.size());
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    geometry::Beam& b = scan.beams[i];
    b.angle_rad = angles.empty() ? angle_min_rad + static_cast<double>(angle_increment_rad) * i : angles[i];
    if (ranges[i] == kNoReturn) {
      b.status = geometry::BeamStatus::kNoReturn;
      b.range_m = range_max_m;
    } else if (ranges[i] == kUnusable) {
      b.status = geometry::BeamStatus::kInvalid;
    } else {
      b.status = geometry::BeamStatus::kValid;
      b.range_m = ranges[i] * kRangeUnitM;
    }
  }
  return scan;
}

LoopClosure::LoopClosure(const LoopClosureConfig& config, double cell_size_m, const map::ScanUpdateConfig& update,
                         const matching::ScanPointsConfig& points)
    : config_(config), cell_size_m_(cell_size_m), update_(update), points_config_(points) {
  // The query keeps one point a square of query_spacing_m, each with its own
  // weight: its own thinning, coarser than the local matcher's merge of close
  // points. A merged point carries the summed weight of its run, so the
  // query would weigh a place by how densely the lidar sampled it (the walls
  // next to the robot), and that made a wrong loop match on intel look
  // unambiguous (scan 12080, seeds 1 and 4: ambiguity 0.000 where the
  // unmerged query found 0.901 and refused it). So the loop search sees
  // the scan's points as they are, whatever the local matcher scores.
  points_config_.merge_within_m = 0.0;
}

void LoopClosure::start_submap(const Pose2& pose) {
  Submap s;
  s.node = graph_.add_node(pose);
  s.travel_end_m = travel_m_;
  if (!submaps_.empty()) {
    Submap& previous = submaps_.back();
    finish_extent(&previous);
    PoseGraphEdge edge;
    edge.from = previous.node;
    edge.to = s.node;
    edge.relative = graph_.pose(previous.node).between(pose);
    // The local SLAM drifts with the distance it drives.
    const double driven = std::max(edge.relative.translation_norm(), travel_m_ - previous.travel_start_m);
    edge.sigma_xy_m = config_.sequential_sigma_m + config_.sequential_sigma_per_m * driven;
    edge.sigma_theta_rad = config_.sequential_sigma_rad + config_.sequential_sigma_rad_per_m * driven;
    edge.kind = EdgeKind::kSequential;
    graph_.add_edge(edge);
  }
  s.travel_start_m = travel_m_;
  submaps_.push_back(std::move(s));
}

void LoopClosure::finish_extent(Submap* submap) const {
  if (submap->scans.empty()) return;
  double sx = 0.0, sy = 0.0;
  for (const StoredScan& s : submap->scans) sx += s.local.x(), sy += s.local.y();
  submap->centre = {sx / submap->scans.size(), sy / submap->scans.size()};
  double radius = 0.0;
  for (const StoredScan& s : submap->scans) {
    radius = std::max(radius, std::hypot(s.local.x() - submap->centre.x, s.local.y() - submap->centre.y));
  }
  submap->radius_m = radius;
}

void LoopClosure::add_pose(geometry::StampNs stamp, const Pose2& pose) {
  if (have_last_pose_) travel_m_ += last_pose_.between(pose).translation_norm();
  last_pose_ = pose;
  have_last_pose_ = true;
  if (submaps_.empty()) start_submap(pose);
  const int active = static_cast<int>(submaps_.size()) - 1;
  poses_.push_back({stamp, active, graph_.pose(submaps_.back().node).between(pose)});
}

void LoopClosure::add_map_scan(const geometry::LaserScan& scan, const Pose2& pose, const matching::ScanPoints* points) {
  if (submaps_.empty() || static_cast<int>(submaps_.back().scans.size()) >= config_.submap_scans) start_submap(pose);
  Submap& s = submaps_.back();
  const int active = static_cast<int>(submaps_.size()) - 1;
  const Pose2 local = graph_.pose(s.node).between(pose);
  s.scans.push_back({local, CompactScan::from(scan)});
  s.travel_end_m = travel_m_;
  recent_.push_back({active, local, points ? *points : matching::make_scan_points(scan, points_config_)});
  while (static_cast<int>(recent_.size()) > std::max(1, config_.query_scans)) recent_.pop_front();
  ++map_scans_;
}

matching::ScanPoints LoopClosure::make_query(const Pose2& pose) const {
  matching::ScanPoints query;
  std::unordered_set<std::uint64_t> taken;
  const double inv = 1.0 / config_.query_spacing_m;
  const Pose2 to_current = pose.inverse();
  // Newest first: the current scan's own points are the ones kept in a square.
  for (auto it = recent_.rbegin(); it != recent_.rend(); ++it) {
    const Pose2 t = to_current * global(it->submap, it->local);
    for (std::size_t i = 0; i < it->points.size(); ++i) {
      const geometry::Point2 p = t * it->points.points[i];
      if (config_.query_max_range_m > 0.0 && std::hypot(p.x, p.y) > config_.query_max_range_m) continue;
      const auto kx = static_cast<std::int64_t>(std::floor(p.x * inv)), ky = static_cast<std::int64_t>(std::floor(p.y * inv));
      const std::uint64_t key = (static_cast<std::uint64_t>(kx) << 32) ^ static_cast<std::uint32_t>(ky);
      if (!taken.insert(key).second) continue;
      query.points.push_back(p);
      query.weights.push_back(it->points.weights[i]);
      query.weight_sum += it->points.weights[i];
    }
  }
  return query;
}

const LoopClosure::SubmapGrid& LoopClosure::grid_of(int submap, const std::vector<StoredScan>& scans) {
  for (auto it = grids_.begin(); it != grids_.end(); ++it) {
    if (it->submap == submap) {
      grids_.splice(grids_.begin(), grids_, it);
      return grids_.front();
    }
  }
  // Room for the new one first: at most cached_submap_grids are ever alive.
  while (!grids_.empty() && static_cast<int>(grids_.size()) >= std::max(1, config_.cached_submap_grids)) {
    grids_.pop_back();
  }
  SubmapGrid g;
  g.submap = submap;
  map::GridMap<map::TbmCell> grid(cell_size_m_);
  map::ScanUpdateConfig update = update_;
  // No blur in front of the hits: it moves a wall's peak towards the robot
  // that saw it, which a match seen from elsewhere reads as a shift.
  update.blur_m = 0.0;
  if (config_.submap_range_m > 0.0 && (update.max_range_m <= 0.0 || update.max_range_m > config_.submap_range_m)) {
    update.max_range_m = config_.submap_range_m;
  }
  for (const StoredScan& s : scans) map::add_scan(&grid, s.scan.expand(), s.local, update);
  constexpr int kLevels = 5;
  g.match = std::make_unique<matching::MatchGrid>(grid, kLevels, 1 << kLevels);
  grids_.push_front(std::move(g));
  std::size_t bytes = 0;
  for (const SubmapGrid& cached : grids_) bytes += cached.match->bytes();
  grid_bytes_ = bytes;
  return grids_.front();
}

// The worker thread: one search at a time, handed over and taken back by
// the scan path; it runs at a lower scheduling priority than the scan path.
class LoopClosure::Worker {
 public:
  explicit Worker(LoopClosure* owner) : owner_(owner), thread_([this] { run(); }) {}
  ~Worker() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  void submit(const SearchJob* job) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = job;
      done_ = false;
    }
    wake_.notify_all();
  }
  // The outcome of the job submitted last; blocks until it is there.
  SearchOutcome wait(double* waited_ms) {
    std::unique_lock<std::mutex> lock(mutex_);
    const auto start = std::chrono::steady_clock::now();
    wake_.wait(lock, [this] { return done_; });
    *waited_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));  // where a search on the scan path would have thrown
    return outcome_;
  }

 private:
  void run() {
    // Below the scan path: on a loaded machine the search waits, not the scan.
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      wake_.wait(lock, [this] { return stop_ || job_ != nullptr; });
      if (stop_) return;
      const SearchJob* job = job_;
      job_ = nullptr;
      lock.unlock();
      SearchOutcome outcome;
      std::exception_ptr error;
      try {
        outcome = owner_->run_search(*job);
      } catch (...) {
        error = std::current_exception();
      }
      lock.lock();
      outcome_ = outcome;
      error_ = error;
      done_ = true;
      wake_.notify_all();
    }
  }

  LoopClosure* owner_;
  std::mutex mutex_;
  std::condition_variable wake_;
  const SearchJob* job_ = nullptr;
  SearchOutcome outcome_;
  std::exception_ptr error_;
  bool done_ = true;
  bool stop_ = false;
  std::thread thread_;  // last: started once the rest is ready
};

LoopClosure::~LoopClosure() { worker_.reset(); }

LoopSearchReport LoopClosure::maybe_close(const Pose2& pose) {
  LoopSearchReport report;
  if (!config_.enabled) return report;
  const double start = common::thread_cpu_ms();
  // The outcome of the search in flight, once it is due.
  if (in_flight_ && map_scans_ >= in_flight_->apply_at) {
    double waited = 0.0;
    const SearchOutcome outcome = worker_->wait(&waited);
    report.wait_ms = waited;
    wait_ms_ += waited;
    const SearchJob job = std::move(*in_flight_);
    in_flight_.reset();
    report.worker_cpu_ms = outcome.cpu_ms;
    search_cpu_ms_ += outcome.cpu_ms;
    apply(job, outcome, &report);
  }
  // A new search, when one is due and none is in flight; from where the
  // robot is now if that outcome just moved the graph (the caller's pose is
  // still in the frame before it).
  if (!in_flight_ && submaps_.size() >= 2 && map_scans_ % std::max(1, config_.search_every_scans) == 0) {
    report.searched = true;
    std::optional<SearchJob> job = plan_search(report.optimised ? corrected(pose) : pose);
    report.candidates = job ? static_cast<int>(job->candidates.size()) : 0;
    if (job && config_.background) {
      in_flight_ = std::move(job);
      if (!worker_) worker_ = std::make_unique<Worker>(this);
      worker_->submit(&*in_flight_);
    } else if (job) {
      const SearchOutcome outcome = run_search(*job);
      search_cpu_ms_ += outcome.cpu_ms;
      apply(*job, outcome, &report);
    }
  }
  report.cpu_ms = common::thread_cpu_ms() - start;
  return report;
}

std::optional<LoopClosure::SearchJob> LoopClosure::plan_search(const Pose2& pose) {
  ++searches_;
  // Older submaps near a place, nearest first.
  const auto near_to = [this](const Pose2& at) {
    std::vector<std::pair<double, int>> near;
    for (int i = 0; i + 1 < static_cast<int>(submaps_.size()); ++i) {
      const Submap& s = submaps_[static_cast<std::size_t>(i)];
      if (s.scans.empty() || travel_m_ - s.travel_end_m < config_.min_travel_m) continue;
      // One loop edge a pair of submaps: more matches of the same two maps
      // are not independent evidence (they share the maps' errors).
      if (linked_.count({i, static_cast<int>(submaps_.size()) - 1})) continue;
      const geometry::Point2 c = graph_.pose(s.node) * s.centre;
      const double d = std::hypot(at.x() - c.x, at.y() - c.y);
      if (d <= s.radius_m + config_.near_m) near.emplace_back(d, i);
    }
    std::sort(near.begin(), near.end());
    return near;
  };
  // A match waiting for its confirmation says where the robot is: the
  // submap nearest that place is searched first, in the base window
  // around it (a test of that one hypothesis: the robot may be metres from
  // where the local SLAM has it, so the submaps near the local estimate
  // need not hold the place at all); then the usual ones.
  struct Pick {
    int submap;
    Pose2 around;  // the pose searched around
    bool hypothesis;
  };
  std::vector<Pick> chosen;
  if (pending_ && config_.confirmations > 1) {
    const Pose2 hypothesis = pending_->correction * pose;
    const auto near = near_to(hypothesis);
    if (!near.empty()) chosen.push_back({near.front().second, hypothesis, true});
  }
  for (const auto& [distance, i] : near_to(pose)) {
    if (static_cast<int>(chosen.size()) >= config_.max_candidates) break;
    if (!chosen.empty() && chosen.front().submap == i) continue;
    chosen.push_back({i, pose, false});
  }
  if (chosen.empty()) return std::nullopt;
  const std::vector<double> since = driven_since();
  SearchJob job;
  job.search = searches_;
  job.pose = pose;
  job.active = static_cast<int>(submaps_.size()) - 1;
  job.local = graph_.pose(submaps_.back().node).between(pose);
  job.query = make_query(pose);
  job.map_scan = map_scans_;
  job.apply_at = map_scans_ + std::max(1, config_.apply_after_scans);
  for (const Pick& pick : chosen) {
    const Submap& s = submaps_[static_cast<std::size_t>(pick.submap)];
    SearchJob::Candidate c;
    c.submap = pick.submap;
    c.scans = &s.scans;
    c.prior = graph_.pose(s.node).between(pick.around);
    c.around_hypothesis = pick.hypothesis;
    c.estimate = graph_.pose(s.node).between(pose);
    // The drift the local SLAM may have gathered between that submap and
    // the robot: along the shortest chain of evidence joining them (none
    // around a hypothesis: it is tested, not searched for).
    const double since_m = pick.hypothesis ? 0.0 : since[static_cast<std::size_t>(pick.submap)];
    matching::BranchAndBoundConfig& b = c.search;
    b.window_translation_m = std::min(config_.window_max_m, config_.window_m + config_.window_per_m * since_m);
    b.window_rotation_rad = std::min(config_.window_max_rad, config_.window_rad + config_.window_rad_per_m * since_m);
    b.runner_up_min_distance_m = config_.runner_up_distance_m;
    b.runner_up_min_rotation_rad = config_.runner_up_rotation_rad;
    b.exact_runner_up_share = config_.max_ambiguity;
    b.runner_up_candidates = 4;
    b.min_score = config_.min_score;
    job.candidates.push_back(c);
  }
  return job;
}

std::vector<double> LoopClosure::driven_since() const {
  // Dijkstra over the submaps: a sequential edge counts the metres driven
  // between its two submaps, a loop edge (anchor or correction) none: it
  // ties them. A loop edge to a submap does not shorten the chain to one
  // visited between it and now (the drift gathered since that one is still
  // all there); a loop edge from near it does.
  const std::size_t n = submaps_.size();
  std::vector<int> submap_of(static_cast<std::size_t>(graph_.nodes()), -1);
  for (std::size_t k = 0; k < n; ++k) submap_of[static_cast<std::size_t>(submaps_[k].node)] = static_cast<int>(k);
  std::vector<std::vector<int>> ties(n);
  for (const PoseGraphEdge& e : graph_.edges()) {
    if (e.kind != EdgeKind::kLoop || !e.active) continue;
    const int a = submap_of[static_cast<std::size_t>(e.from)], b = submap_of[static_cast<std::size_t>(e.to)];
    if (a < 0 || b < 0) continue;
    ties[static_cast<std::size_t>(a)].push_back(b);
    ties[static_cast<std::size_t>(b)].push_back(a);
  }
  std::vector<double> chain(n, std::numeric_limits<double>::infinity());
  using Entry = std::pair<double, std::size_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  chain[n - 1] = travel_m_ - submaps_[n - 1].travel_start_m;
  open.emplace(chain[n - 1], n - 1);
  const auto relax = [&](std::size_t k, double d) {
    if (d < chain[k]) chain[k] = d, open.emplace(d, k);
  };
  while (!open.empty()) {
    const auto [d, k] = open.top();
    open.pop();
    if (d > chain[k]) continue;
    if (k > 0) relax(k - 1, d + submaps_[k].travel_start_m - submaps_[k - 1].travel_start_m);
    if (k + 1 < n) relax(k + 1, d + submaps_[k + 1].travel_start_m - submaps_[k].travel_start_m);
    for (int t : ties[k]) relax(static_cast<std::size_t>(t), d);
  }
  // To the submap's last scan rather than its first: without loop edges,
  // the metres driven since the robot left it.
  for (std::size_t k = 0; k < n; ++k) {
    chain[k] = std::max(0.0, chain[k] - (submaps_[k].travel_end_m - submaps_[k].travel_start_m));
  }
  return chain;
}

LoopClosure::SearchOutcome LoopClosure::run_search(const SearchJob& job) {
  SearchOutcome out;
  const double start = common::thread_cpu_ms();
  for (std::size_t k = 0; k < job.candidates.size(); ++k) {
    const SearchJob::Candidate& c = job.candidates[k];
    const SubmapGrid& g = grid_of(c.submap, *c.scans);
    matching::BranchAndBoundConfig b = c.search;
    b.levels = g.match->levels();
    const matching::BranchAndBoundResult r = matching::branch_and_bound_match(*g.match, job.query, c.prior, b);
    char miss[160];
    if (!r.found || r.score < config_.min_score) {
      std::snprintf(miss, sizeof(miss), "%ssubmap %d: nothing scores %.2f (window %.2f m / %.2f rad)",
                    out.misses.empty() ? "" : "; ", c.submap, config_.min_score, b.window_translation_m,
                    b.window_rotation_rad);
      out.misses += miss;
      continue;
    }
    const bool ambiguous = static_cast<int>(r.candidates.size()) >= b.runner_up_candidates ||
                           r.ambiguity > config_.max_ambiguity;
    if (ambiguous) {
      std::snprintf(miss, sizeof(miss), "%ssubmap %d: ambiguous (score %.3f, %zu peaks, ambiguity %.3f)",
                    out.misses.empty() ? "" : "; ", c.submap, r.score, r.candidates.size(), r.ambiguity);
      out.misses += miss;
      continue;
    }
    // How well the match is fixed, direction by direction: the spread of
    // the poses about as good as it (along a corridor, wide), with the
    // match's own noise as a floor.
    const double step = angular_step(job.query, g.match->cell_size_m());
    const MatchSpread spread =
        match_spread(*g.match, job.query, r.pose, config_.spread_cells, config_.spread_share, step);
    const double floor_xy = config_.loop_sigma_m * config_.loop_sigma_m;
    out.covariance_xy[0] = spread.covariance_xy[0] + floor_xy;
    out.covariance_xy[1] = spread.covariance_xy[1];
    out.covariance_xy[2] = spread.covariance_xy[2] + floor_xy;
    out.variance_theta = spread.variance_theta + config_.loop_sigma_rad * config_.loop_sigma_rad;
    out.matched = true;
    out.candidate = static_cast<int>(k);
    out.result = r;
    break;  // one match a search: the next search comes a few scans later
  }
  out.cpu_ms = common::thread_cpu_ms() - start;
  return out;
}

void LoopClosure::apply(const SearchJob& job, const SearchOutcome& outcome, LoopSearchReport* report) {
  int new_edge = -1;
  if (!outcome.matched && !outcome.misses.empty()) report->description = "loop search: no match (" + outcome.misses + ")";
  if (outcome.matched) {
    const SearchJob::Candidate& c = job.candidates[static_cast<std::size_t>(outcome.candidate)];
    const int i = c.submap;
    const Submap& s = submaps_[static_cast<std::size_t>(i)];
    const matching::BranchAndBoundResult& r = outcome.result;
    const Pose2 matched = r.pose;
    const Pose2& prior = c.estimate;  // the offset is from the local SLAM's estimate, wherever the search was
    const double* cov = outcome.covariance_xy;
    const double var_theta = outcome.variance_theta;
    PoseGraphEdge edge;
    edge.from = s.node;
    edge.to = submaps_[static_cast<std::size_t>(job.active)].node;
    edge.relative = matched * job.local.inverse();
    edge.sigma_xy_m = config_.loop_sigma_m;
    edge.sigma_theta_rad = std::sqrt(var_theta);
    for (int k = 0; k < 3; ++k) edge.covariance_xy[k] = cov[k];
    edge.kind = EdgeKind::kLoop;
    const Pose2 off = prior.between(matched);
    // The offset in sigmas of the match: the spread is in the submap's
    // frame, so is the offset here (not in the robot's).
    const Pose2 off_in_submap(matched.x() - prior.x(), matched.y() - prior.y(), matched.theta() - prior.theta());
    const double offset_chi2 = mahalanobis_sq(cov, var_theta, off_in_submap);
    char text[320];
    std::snprintf(text, sizeof(text),
                  "loop match in submap %d of %d%s (score %.3f, ambiguity %.3f, %.2f m / %.3f rad from the local "
                  "estimate = chi2 %.1f with sigmas %.2f x %.2f m / %.3f rad, window %.2f m / %.2f rad)",
                  i, job.active + 1, c.around_hypothesis ? ", around the match to be confirmed" : "", r.score,
                  r.ambiguity, off.translation_norm(), off.theta(), offset_chi2,
                  std::sqrt(cov[0]), std::sqrt(cov[2]), std::sqrt(var_theta), c.search.window_translation_m,
                  c.search.window_rotation_rad);
    linked_.insert({i, job.active});
    if (offset_chi2 < config_.agree_chi2) {
      // The local SLAM closed this loop itself: an anchor for later
      // optimisations, nothing moves now; and it contradicts a pending
      // correction.
      graph_.add_edge(edge);
      ++loop_closures_;
      ++anchors_;
      pending_.reset();
      report->accepted = 1;
      report->description = std::string(text) + ": agrees, kept as an anchor";
    } else {
      // A correction: where this match puts the robot, as a move of the
      // current pose in the map frame. One match alone is not trusted with
      // it: a second one, from a later search, must put the robot at the
      // same place (after the motion in between) before the graph moves.
      const Pose2 corrected = graph_.pose(s.node) * matched;
      if (pending_ && config_.confirmations > 1) {
        const Pose2 predicted = pending_->correction * job.pose;
        const Pose2 d = predicted.between(corrected);
        if (d.translation_norm() < config_.confirm_m && std::abs(d.theta()) < config_.confirm_rad) {
          ++pending_->count;
          pending_->edges.push_back(edge);
        } else {
          pending_.reset();
        }
      }
      if (!pending_) pending_ = Pending{corrected * job.pose.inverse(), 1, {edge}, job.search};
      report->description =
          std::string(text) + (pending_->count >= config_.confirmations ? ": confirmed" : ": to be confirmed");
      if (pending_->count >= config_.confirmations) {
        for (const PoseGraphEdge& e : pending_->edges) new_edge = graph_.add_edge(e);
        pending_.reset();
      }
    }
  }
  if (pending_ && job.search - pending_->search > config_.confirm_within_searches) pending_.reset();
  if (new_edge < 0) return;
  report->optimised = true;

  std::vector<Pose2> before(static_cast<std::size_t>(graph_.nodes()));
  for (int k = 0; k < graph_.nodes(); ++k) before[static_cast<std::size_t>(k)] = graph_.pose(k);
  // Least squares: a robust loss would also weaken the one right edge that
  // closes a long loop (its error is many sigmas before the optimisation).
  // Wrong edges are caught afterwards: a loop edge the optimised graph still
  // disagrees with by more than max_loop_chi2 is left out, the worst first,
  // and the graph optimised again from where it was.
  PoseGraphOptions options;
  options.robust_scale = 0.0;
  constexpr int kMaxDrops = 3;
  for (int round = 0;; ++round) {
    graph_.optimize(options);
    int worst = -1;
    double worst_chi2 = config_.max_loop_chi2;
    for (int e = 0; e < static_cast<int>(graph_.edges().size()); ++e) {
      const PoseGraphEdge& edge = graph_.edges()[static_cast<std::size_t>(e)];
      if (edge.kind != EdgeKind::kLoop || !edge.active) continue;
      const double chi2 = graph_.chi2(e);
      if (chi2 > worst_chi2) worst = e, worst_chi2 = chi2;
    }
    if (worst < 0 || round == kMaxDrops) break;
    graph_.set_active(worst, false);
    ++rejected_;
    ++report->rejected_edges;
    for (int k = 0; k < graph_.nodes(); ++k) graph_.set_pose(k, before[static_cast<std::size_t>(k)]);
  }
  if (graph_.edges()[static_cast<std::size_t>(new_edge)].active) {
    ++loop_closures_;
    ++corrections_;
    report->accepted = 1;
  } else {
    report->description += ", dropped: the optimised graph disagrees";
  }
  // The robot is in the newest submap (which may be newer than the search's
  // when its outcome came some scans later).
  const int newest = submaps_.back().node;
  report->late = job.apply_at > job.map_scan && map_scans_ > job.map_scan;
  report->searched_map_scan = job.map_scan;
  report->searched_pose = graph_.pose(submaps_[static_cast<std::size_t>(job.active)].node) * job.local;
  last_correction_ = graph_.pose(newest) * before[static_cast<std::size_t>(newest)].inverse();
  for (const Submap& s : submaps_) {
    const Pose2& b = before[static_cast<std::size_t>(s.node)];
    const Pose2& a = graph_.pose(s.node);
    const double reach = std::hypot(s.centre.x, s.centre.y) + s.radius_m;
    const double shift = std::hypot(a.x() - b.x(), a.y() - b.y()) +
                         std::abs(geometry::normalize_angle(a.theta() - b.theta())) * reach;
    report->max_shift_m = std::max(report->max_shift_m, shift);
  }
}

std::vector<TimedPose> LoopClosure::trajectory() const {
  std::vector<TimedPose> out;
  out.reserve(poses_.size());
  for (const PoseRecord& r : poses_) out.push_back({r.stamp_ns, global(r.submap, r.local)});
  return out;
}

std::size_t LoopClosure::bytes() const {
  std::size_t total = poses_.capacity() * sizeof(PoseRecord) + submaps_.size() * sizeof(Submap) + grid_bytes_;
  for (const Submap& s : submaps_) {
    for (const StoredScan& stored : s.scans) total += stored.scan.bytes() + sizeof(Pose2);
  }
  for (const RecentScan& r : recent_) total += r.points.size() * (sizeof(geometry::Point2) + sizeof(float));
  return total;
}

}  // namespace flock_slam::slam
