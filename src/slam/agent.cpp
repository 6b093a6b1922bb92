#include "flock_slam/slam/agent.h"

#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/common/random.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/matching/monte_carlo_matcher.h"
#include "flock_slam/matching/scan_points.h"

namespace flock_slam::slam {
namespace {

using geometry::Pose2;


// The correlation filter in the loop: travel per scan from successive priors.
class CorrelationFilterHook : public ScanFilterHook {
 public:
  explicit CorrelationFilterHook(const filter::FilterConfig& config) : filter_(config) {}
  bool accept(const geometry::LaserScan& scan, const Pose2& prior, std::string* reason) override {
    const Pose2 step = last_prior_.between(prior);
    const filter::Decision d =
        have_last_ ? filter_.decide(scan, step.translation_norm(), step.theta()) : filter_.decide(scan);
    last_prior_ = prior;
    have_last_ = true;
    char text[160];
    std::snprintf(text, sizeof(text), "%s (min P_pair %.4f, P_common %.4f, corridor %.2f, k %d)", d.rule.c_str(),
                  d.min_pair, d.common, d.corridor, d.window);
    *reason = text;
    return d.keep;
  }

 private:
  filter::CorrelationFilter filter_;
  Pose2 last_prior_;
  bool have_last_ = false;
};

template <typename Cell>
class GridAgent : public Agent {
 public:
  explicit GridAgent(const SlamConfig& config) : config_(config), map_(config.cell_size_m), random_(config.seed) {
    make_global_layer();
  }

  StepResult process(const geometry::LaserScan& scan, const std::optional<Pose2>& odom_pose) override {
    StepResult result;
    result.pose = pose_;
    if (initialized_ && scan.stamp_ns <= last_stamp_ns_) {
      result.reason = "time went backwards (or repeated) by " +
                      std::to_string(geometry::to_seconds(last_stamp_ns_ - scan.stamp_ns)) + " s: scan ignored";
      return result;
    }
    const std::optional<Pose2> odom = config_.use_odometry ? odom_pose : std::nullopt;
    // Odometry's pose for the last scan when it disputed that scan's match:
    // good for this scan only, and only if this one is matched too.
    const std::optional<Pose2> disputed = std::exchange(odometry_alternative_, std::nullopt);
    Pose2 prior = pose_;
    Pose2 odom_step;
    if (resuming_) {
      // The first scan after a resume: from where odometry says the robot is
      // in the saved map, matched (never added blindly).
      resuming_ = false;
      initialized_ = true;
      if (odom && resume_map_to_odom_) prior = *resume_map_to_odom_ * *odom;
      pose_ = last_update_pose_ = odom_anchor_pose_ = prior;
      last_odom_ = odom;
      last_stamp_ns_ = 0;
    }
    if (initialized_ && odom && last_odom_) {
      const Pose2 step = last_odom_->between(*odom);
      if (jumped(step)) {
        result.reason = "odometry jumped " + std::to_string(step.translation_norm()) + " m / " +
                        std::to_string(step.theta()) + " rad between scans: step ignored";
      } else if (!is_identity(step)) {
        // From the pose at the last scan where odometry moved: when odometry
        // froze for a few messages (a stalled driver; mit-csail has such
        // gaps) the matcher has tracked the motion meanwhile, and the jump
        // that follows must not be added on top of it.
        prior = odom_anchor_pose_ * step;
        odom_step = step;
      }
    }
    // The filter comes first: a dropped scan costs nothing more.
    if (initialized_ && filter_) {
      std::string reason;
      const double filter_start = common::thread_cpu_ms();
      const bool keep = filter_->accept(scan, prior, &reason);
      result.filter_us = (common::thread_cpu_ms() - filter_start) * 1e3;
      if (!keep) {
        advance(scan.stamp_ns, prior, odom);
        if (loop_) loop_->add_pose(scan.stamp_ns, pose_);
        result.status = StepStatus::kFiltered;
        result.reason = reason;
        result.pose = pose_;
        return result;
      }
    }
    const double start = common::thread_cpu_ms();
    const matching::ScanPoints points = matching::make_scan_points(scan, config_.scan_points);
    result.points = static_cast<int>(points.size());
    if (static_cast<int>(points.size()) < config_.min_valid_points) {
      result.reason = "only " + std::to_string(points.size()) + " valid returns (need " +
                      std::to_string(config_.min_valid_points) + "): scan ignored";
      // The robot still moved: follow odometry.
      advance(scan.stamp_ns, prior, odom);
      result.pose = pose_;
      return result;
    }
    if (!initialized_) {
      initialized_ = true;
      pose_ = Pose2();
      last_update_pose_ = pose_;
      add_to_maps(scan, pose_);
      advance(scan.stamp_ns, pose_, odom);
      if (loop_) {
        loop_->add_pose(scan.stamp_ns, pose_);
        loop_->add_map_scan(scan, pose_, unmerged(points));
      }
      result.status = StepStatus::kInitialized;
      result.pose = pose_;
      result.map_updated = true;
      result.update_ms = common::thread_cpu_ms() - start;
      return result;
    }
    const matching::MonteCarloConfig weights = prior_weights(odom, odom_step);
    matching::MatchResult match = matching::monte_carlo_match(tracking_map(), points, prior, weights, &random_);
    // Another search's result replaces the match when its objective is
    // higher; the evaluations of every search count.
    const auto keep_better = [&match](const matching::MatchResult& again) {
      const int evaluations = match.evaluations + again.evaluations;
      const bool better = again.objective > match.objective;
      if (better) match = again;
      match.evaluations = evaluations;
      return better;
    };
    // A match far from the prior is where a stochastic search can sit in the
    // wrong one of two basins (an odometry jump after a stall: mit-csail
    // scan 803, intel scan 11552): search again from the prior with fresh
    // samples and keep the best objective. Rare, so cheap.
    const Pose2 off = prior.between(match.pose);
    if (config_.matcher.far_restarts > 0 &&
        (off.translation_norm() > config_.matcher.far_translation_m || std::abs(off.theta()) > config_.matcher.far_rotation_rad)) {
      for (int k = 0; k < config_.matcher.far_restarts; ++k) {
        keep_better(matching::monte_carlo_match(tracking_map(), points, prior, weights, &random_));
      }
      ++stats_.restarted_matches;
    }
    // Frozen odometry (a stalled driver) says nothing about the motion: only
    // a step that odometry measured is checked against the match.
    const bool measured_step = odom && config_.odometry_gate.enabled && !is_identity(odom_step);
    if (measured_step) {
      // Where else the robot may be when odometry is in dispute. (1) The last
      // match disagreed with odometry beyond what either allows: that scan
      // may have been stamped at the wrong time (intel has such scans), and
      // continuing from it would start this search far from the truth; so
      // also from where odometry put it. (2) Odometry's step disagrees with
      // the motion the robot kept until now (fr079's odometry reports
      // forward motion while the robot backs up): also from that motion.
      // Each on its own random stream, drawn from the seed and the stamp:
      // the main stream, and so every match where no dispute happened, stays
      // as it would be without the check. The better objective wins.
      std::optional<Pose2> hypotheses[2];
      if (disputed) hypotheses[0] = *disputed * odom_step;
      if (config_.odometry_gate.constant_velocity && last_motion_dt_ns_ > 0 && scan.stamp_ns > last_stamp_ns_) {
        const double ratio = std::min(3.0, static_cast<double>(scan.stamp_ns - last_stamp_ns_) / last_motion_dt_ns_);
        const Pose2 kept = pose_ * Pose2(last_motion_.x() * ratio, last_motion_.y() * ratio, last_motion_.theta() * ratio);
        if (disputes(prior, kept, odom_step)) hypotheses[1] = kept;
      }
      for (int h = 0; h < 2; ++h) {
        if (!hypotheses[h]) continue;
        common::Random own(config_.seed ^ (static_cast<std::uint64_t>(scan.stamp_ns) * 0x9E3779B97F4A7C15ULL + h));
        // The kept motion starts a search, but pays for leaving odometry like
        // the main one: it wins only where the scan clearly prefers it (an
        // out-of-order scan's motion must not be extrapolated). Odometry's
        // pose for a disputed scan is odometry's own hypothesis: its prior.
        ++stats_.alternative_searches;
        if (!keep_better(h == 0 ? matching::monte_carlo_match(tracking_map(), points, *hypotheses[h], weights, &own)
                                : matching::monte_carlo_match(tracking_map(), points, prior, weights, &own, &*hypotheses[h]))) {
          continue;
        }
        if (h == 0) prior = *hypotheses[h];
        ++stats_.alternatives_taken;
        result.note = h == 0 ? "the previous match was disputed by odometry: continued from odometry's pose for it"
                             : "odometry's step disputed the motion kept until now: continued that motion";
      }
    }
    if (measured_step && disputes(prior, match.pose, odom_step)) odometry_alternative_ = prior;
    const double matched = common::thread_cpu_ms();
    result.match_ms = matched - start;
    result.status = StepStatus::kMatched;
    result.score = match.score;
    result.prior_score = match.prior_score;
    result.evaluations = match.evaluations;
    advance(scan.stamp_ns, match.pose, odom);
    if (loop_) loop_->add_pose(scan.stamp_ns, pose_);
    const Pose2 moved = last_update_pose_.between(pose_);
    if (moved.translation_norm() >= config_.min_update_travel_m ||
        std::abs(moved.theta()) >= config_.min_update_rotation_rad) {
      add_to_maps(scan, pose_);
      last_update_pose_ = pose_;
      result.map_updated = true;
      if (loop_) loop_->add_map_scan(scan, pose_, unmerged(points));
    }
    const double updated = common::thread_cpu_ms();
    result.update_ms = updated - matched;
    if (loop_ && result.map_updated) close_loops(&result, odom);
    result.loop_ms = common::thread_cpu_ms() - updated;
    result.pose = pose_;
    return result;
  }

  std::vector<TimedPose> optimized_trajectory() const override {
    return loop_ ? loop_->trajectory() : std::vector<TimedPose>();
  }

  void for_each_map_scan(const MapScanVisit& visit) const override {
    if (loop_) loop_->for_each_map_scan(visit);
  }

  GlobalStats global_stats() const override {
    GlobalStats g = stats_;
    if (!loop_) return g;
    g.enabled = true;
    g.submaps = loop_->submaps();
    g.searches = loop_->searches();
    g.loop_closures = loop_->corrections();
    g.loop_anchors = loop_->anchors();
    g.rejected_loop_closures = loop_->rejected_loop_closures();
    g.bytes = loop_->bytes();
    return g;
  }

  Pose2 pose() const override { return pose_; }
  Pose2 map_to_odom() const override { return last_odom_ ? pose_ * last_odom_->inverse() : Pose2(); }
  bool initialized() const override { return initialized_; }

  void reset() override {
    map_.clear();
    pose_ = last_update_pose_ = odom_anchor_pose_ = Pose2();
    odometry_alternative_.reset();
    last_motion_ = Pose2();
    last_motion_dt_ns_ = 0.0;
    last_odom_.reset();
    initialized_ = false;
    reach_m_ = 0.0;
    resuming_ = false;
    last_stamp_ns_ = 0;
    random_ = common::Random(config_.seed);
    if (filter_) filter_->reset();
    make_global_layer();
    stats_ = GlobalStats();
    foreign_map_ = false;
    own_.reset();  // the owner sets its layers again (a reset agent starts a new map frame)
    track_own_ = false;
    composed_stale_ = false;
    compose_ = nullptr;
  }

  io::MapImage occupancy_image() const override {
    io::MapImage image;
    const map::GridMap<Cell>& shown_map = shown();
    const map::CellBounds b = shown_map.bounds();
    image.resolution_m = shown_map.cell_size_m();
    image.occupied_thresh = config_.occupied_threshold;
    image.free_thresh = config_.free_threshold;
    if (b.empty()) return image;
    image.width = b.width();
    image.height = b.height();
    image.origin_x_m = b.min_x * shown_map.cell_size_m();
    image.origin_y_m = b.min_y * shown_map.cell_size_m();
    image.pixels.assign(static_cast<std::size_t>(image.width) * image.height, 205);
    for (int y = b.min_y; y <= b.max_y; ++y) {
      const int row = b.max_y - y;
      for (int x = b.min_x; x <= b.max_x; ++x) {
        const Cell& cell = shown_map.at(x, y);
        if (!cell.known()) continue;
        const double p = cell.probability();
        std::uint8_t value = 205;
        if (p > config_.occupied_threshold) value = 0;
        if (p < config_.free_threshold) value = 254;
        image.pixels[static_cast<std::size_t>(row) * image.width + (x - b.min_x)] = value;
      }
    }
    return image;
  }

  void occupancy_grid(std::vector<std::int8_t>* data, int* width, int* height, double* origin_x_m,
                      double* origin_y_m) const override {
    const map::GridMap<Cell>& shown_map = shown();
    const map::CellBounds b = shown_map.bounds();
    *width = b.width();
    *height = b.height();
    *origin_x_m = b.min_x * shown_map.cell_size_m();
    *origin_y_m = b.min_y * shown_map.cell_size_m();
    data->assign(static_cast<std::size_t>(*width) * *height, -1);
    for (int y = b.min_y; y <= b.max_y; ++y) {
      for (int x = b.min_x; x <= b.max_x; ++x) {
        const Cell& cell = shown_map.at(x, y);
        if (cell.known()) {
          (*data)[static_cast<std::size_t>(y - b.min_y) * *width + (x - b.min_x)] =
              static_cast<std::int8_t>(std::lround(cell.probability() * 100.0));
        }
      }
    }
  }

  void save_map(const std::string& tbm_path) const override { map::save_map_file(tbm_path, shown()); }
  std::vector<std::uint8_t> encoded_map() const override { return map::encode_map(shown()); }

  void resume(const std::vector<std::uint8_t>& tbm, const Pose2& pose, const std::optional<Pose2>& map_to_odom) override {
    map::GridMap<Cell> loaded(config_.cell_size_m);
    map::decode_map(tbm, &loaded);
    if (std::abs(loaded.cell_size_m() - config_.cell_size_m) > 1e-9) {
      throw std::runtime_error("the saved map has cells of " + std::to_string(loaded.cell_size_m()) +
                               " m, this configuration " + std::to_string(config_.cell_size_m) + " m");
    }
    reset();
    map_ = std::move(loaded);
    // The saved map's scans are not here: loop closures correct poses only.
    foreign_map_ = true;
    reach_m_ = std::numeric_limits<double>::infinity();  // not young
    pose_ = pose;
    resume_map_to_odom_ = map_to_odom;
    resuming_ = true;
  }
  std::size_t map_bytes() const override { return shown().bytes(); }
  const SlamConfig& config() const override { return config_; }
  map::GridMap<map::TbmCell>* tbm_map() override {
    if constexpr (std::is_same_v<Cell, map::TbmCell>) {
      foreign_map_ = true;  // a merge may write into it
      shown();
      return &map_;
    }
    return nullptr;
  }
  const map::GridMap<map::TbmCell>* tbm_map() const override {
    if constexpr (std::is_same_v<Cell, map::TbmCell>) return &shown();
    return nullptr;
  }
  const map::GridMap<map::TbmCell>* own_tbm_map() const override {
    if constexpr (std::is_same_v<Cell, map::TbmCell>) return own_ ? &*own_ : &map_;
    return nullptr;
  }
  void set_compose(Compose compose, bool track_own) override {
    if constexpr (std::is_same_v<Cell, map::TbmCell>) {
      if (!own_) own_.emplace(copy_of(map_));
      compose_ = std::move(compose);
      track_own_ = track_own;
      recompose();
    } else {
      throw std::logic_error("the peers' layers need cell_model: tbm");
    }
  }
  bool composing() const override { return own_.has_value() && static_cast<bool>(compose_); }
  // Tracking its own map, the agent composes only when the composed map is
  // read (published, saved, asked for): its scans go into its own map
  // alone, and a layer that moves costs nothing until then.
  void recompose() override {
    if constexpr (std::is_same_v<Cell, map::TbmCell>) {
      if (!own_) return;
      if (track_own_) {
        composed_stale_ = true;
        return;
      }
      compose_now();
    }
  }

 private:
  // What the local matcher tracks against: the composed map, or with
  // track_own this agent's own evidence.
  const map::GridMap<Cell>& tracking_map() const { return own_ && track_own_ ? *own_ : map_; }

  // The map as shown: composed first when its own map or a layer changed
  // since (track_own). Under the owner's lock, as every other access.
  const map::GridMap<Cell>& shown() const {
    if (composed_stale_) const_cast<GridAgent*>(this)->compose_now();
    return map_;
  }
  void compose_now() {
    if constexpr (std::is_same_v<Cell, map::TbmCell>) {
      if (own_) {
        map_ = copy_of(*own_);
        if (compose_) compose_(&map_);
      }
      composed_stale_ = false;  // (after: a compose that throws leaves it to be made again)
    }
  }

  static map::GridMap<Cell> copy_of(const map::GridMap<Cell>& from) {
    map::GridMap<Cell> out(from.cell_size_m());
    from.for_each_tile([&](int tx, int ty, const typename map::GridMap<Cell>::Tile& tile) { out.mutable_tile(tx, ty) = tile; });
    return out;
  }

  // A map scan into this agent's own evidence, and into the composed map
  // when there is one apart from it.
  void add_to_maps(const geometry::LaserScan& scan, const Pose2& pose) {
    reach_m_ = std::max(reach_m_, pose.translation_norm());
    if (own_ && track_own_) {  // the composed map follows when it is read
      map::add_scan(&*own_, scan, pose, config_.map_update);
      composed_stale_ = true;
      return;
    }
    map::add_scan(&map_, scan, pose, config_.map_update);
    if (own_) map::add_scan(&*own_, scan, pose, config_.map_update);
  }

  void make_global_layer() {
    loop_.reset();
    map_scan_odom_.clear();
    if (config_.loop_closure.enabled) {
      loop_ = std::make_unique<LoopClosure>(config_.loop_closure, config_.cell_size_m, config_.map_update,
                                            config_.scan_points);
    }
  }

  // The global layer's turn after a scan entered the map: on a loop
  // closure every pose the agent holds follows the optimised graph, and the
  // grid is rendered again from the stored scans when they moved visibly.
  void close_loops(StepResult* result, const std::optional<Pose2>& odom) {
    // The odometry at each recent map scan, for an outcome that comes late.
    map_scan_odom_.emplace_back(loop_->map_scans(), odom);
    while (static_cast<int>(map_scan_odom_.size()) > config_.loop_closure.apply_after_scans + 2) {
      map_scan_odom_.pop_front();
    }
    const LoopSearchReport report = loop_->maybe_close(pose_);
    stats_.loop_cpu_ms += report.cpu_ms + report.worker_cpu_ms;
    stats_.loop_scan_path_cpu_ms += report.cpu_ms;
    stats_.loop_wait_ms += report.wait_ms;
    result->loop_match = report.description;
    if (!report.optimised) return;
    result->loop_closed = true;
    result->reason = report.description;
    // Where the robot is now: the optimised graph moved its submap. An
    // outcome acted on some map scans after its search is carried from the
    // search's optimised pose by odometry instead: over those scans the
    // local matcher may already have snapped partly onto the old map, and
    // the correction would then be counted twice.
    // Only when the new edge stayed in the graph, and only over odometry the
    // agent would itself accept as a step (no jump; not frozen, which would
    // put the robot back at the search's scan).
    Pose2 move = loop_->corrected(pose_) * pose_.inverse();
    if (report.late && report.accepted && odom) {
      for (const auto& [index, at] : map_scan_odom_) {
        if (index != report.searched_map_scan || !at) continue;
        const Pose2 step = at->between(*odom);
        if (!jumped(step) && !is_identity(step)) {
          move = (report.searched_pose * step) * pose_.inverse();
        }
      }
    }
    pose_ = move * pose_;
    last_update_pose_ = move * last_update_pose_;
    odom_anchor_pose_ = move * odom_anchor_pose_;
    if (odometry_alternative_) odometry_alternative_ = move * *odometry_alternative_;
    // With the peers' layers over it the map is not re-rendered either: a
    // layer is one rigid map at one relation, and the own map re-rendered
    // under it bends away from it (intel, experiment 1 by places: agent a
    // 1.17 x its single-agent error with re-renders, 1.01 x without).
    if (report.max_shift_m <= config_.loop_closure.rerender_m || foreign_map_ || (own_ && !track_own_)) return;
    const double start = common::thread_cpu_ms();
    map::GridMap<Cell>& own = own_ ? *own_ : map_;
    own.clear();
    loop_->for_each_map_scan([&own, this](const geometry::LaserScan& scan, const Pose2& pose) {
      map::add_scan(&own, scan, pose, config_.map_update);
    });
    if (own_) recompose();
    stats_.rerender_cpu_ms += common::thread_cpu_ms() - start;
    ++stats_.rerenders;
    result->map_rerendered = true;
    result->reason += "; map re-rendered";
  }

  // Odometry loosens the prior with the size of its step; with no odometry
  // the motion is unknown and the prior (the last pose) gets the least weight.
  // While the map is young (YoungMapConfig) odometry weighs at least so much.
  matching::MonteCarloConfig prior_weights(const std::optional<Pose2>& odom, const Pose2& odom_step) const {
    if (odom) {
      matching::MonteCarloConfig m = config_.matcher;
      if (reach_m_ < config_.young_map.travel_m) {
        m.prior_translation_weight = std::max(m.prior_translation_weight, config_.young_map.prior_translation_weight);
      }
      return matching::scaled_for_step(m, odom_step.translation_norm(), odom_step.theta());
    }
    matching::MonteCarloConfig m = config_.matcher;
    m.prior_translation_weight *= m.prior_min_share;
    m.prior_rotation_weight *= m.prior_min_share;
    return m;
  }

  // The matcher's points, when they are the loop query's too (no close
  // points merged: LoopClosure takes every return); else it makes its own.
  const matching::ScanPoints* unmerged(const matching::ScanPoints& points) const {
    return config_.scan_points.merge_within_m > 0.0 ? nullptr : &points;
  }

  // The odometry gate (OdometryGateConfig): does a match land further from
  // odometry's prior than this step's odometry error and the match's own allow?
  bool disputes(const Pose2& prior, const Pose2& match, const Pose2& odom_step) const {
    const OdometryGateConfig& g = config_.odometry_gate;
    const double travel = odom_step.translation_norm(), turn = std::abs(odom_step.theta());
    const double odom_t = g.translation_per_m * travel + g.translation_per_rad * turn;
    const double odom_r = g.rotation_per_rad * turn + g.rotation_per_m * travel;
    const Pose2 off = prior.between(match);
    return off.translation_norm() > g.sigmas * std::sqrt(odom_t * odom_t + g.scan_sigma_m * g.scan_sigma_m) ||
           std::abs(off.theta()) > g.sigmas * std::sqrt(odom_r * odom_r + g.scan_sigma_rad * g.scan_sigma_rad);
  }

  // An odometry step too large to be motion between two scans (max_odom_jump_*).
  bool jumped(const Pose2& step) const {
    return step.translation_norm() > config_.max_odom_jump_m || std::abs(step.theta()) > config_.max_odom_jump_rad;
  }

  static bool is_identity(const Pose2& step) {
    return step.translation_norm() < 1e-9 && std::abs(step.theta()) < 1e-9;
  }

  void advance(geometry::StampNs stamp, const Pose2& pose, const std::optional<Pose2>& odom) {
    if (initialized_ && last_stamp_ns_ > 0 && stamp > last_stamp_ns_) {
      last_motion_ = pose_.between(pose);
      last_motion_dt_ns_ = static_cast<double>(stamp - last_stamp_ns_);
    }
    pose_ = pose;
    last_stamp_ns_ = stamp;
    if (!odom) return;
    if (!last_odom_ || !is_identity(last_odom_->between(*odom))) {
      odom_anchor_pose_ = pose;
      last_odom_ = odom;
    }
  }

  SlamConfig config_;
  map::GridMap<Cell> map_;
  common::Random random_;
  Pose2 pose_;
  Pose2 last_update_pose_;
  std::optional<Pose2> last_odom_;  // the odometry when it last moved
  std::deque<std::pair<int, std::optional<Pose2>>> map_scan_odom_;  // (map scan count, odometry) of the last few
  Pose2 odom_anchor_pose_;          // our pose at that scan
  std::optional<Pose2> odometry_alternative_;  // odometry's pose for the last scan, when it disputed the match
  Pose2 last_motion_;               // the robot's motion between the last two scans ...
  double last_motion_dt_ns_ = 0.0;  // ... over this time (0: none yet)
  geometry::StampNs last_stamp_ns_ = 0;
  bool initialized_ = false;
  double reach_m_ = 0.0;  // the furthest a map scan was from the map's first pose (a resumed map: grown, YoungMapConfig)
  bool resuming_ = false;  // a saved map was loaded: the next scan starts from it
  std::optional<Pose2> resume_map_to_odom_;
  std::unique_ptr<LoopClosure> loop_;  // the global layer; null when loop_closure.enabled is false
  GlobalStats stats_;
  bool foreign_map_ = false;  // the grid holds what the stored scans do not (a resumed or merged map)
  std::optional<map::GridMap<Cell>> own_;  // with a compose: this agent's own evidence (map_ is composed from it)
  bool track_own_ = false;                  // with a compose: the local matcher tracks against own_, not map_
  bool composed_stale_ = false;             // with track_own: map_ is to be composed again before it is read
  Compose compose_;
};

}  // namespace

const char* to_string(StepStatus status) {
  switch (status) {
    case StepStatus::kInitialized: return "initialized";
    case StepStatus::kMatched: return "matched";
    case StepStatus::kFiltered: return "filtered";
    case StepStatus::kSkipped: return "skipped";
  }
  return "?";
}

std::unique_ptr<Agent> make_agent(const SlamConfig& config) {
  std::unique_ptr<Agent> agent;
  if (config.cell_model == map::TbmCell::kName) {
    agent = std::make_unique<GridAgent<map::TbmCell>>(config);
  } else if (config.cell_model == map::BayesCell::kName) {
    agent = std::make_unique<GridAgent<map::BayesCell>>(config);
  } else {
    throw std::invalid_argument("unknown cell_model '" + config.cell_model + "' (valid: tbm, bayes)");
  }
  if (config.filter == "correlation") {
    agent->set_filter(std::make_unique<CorrelationFilterHook>(config.correlation_filter));
  } else if (config.filter != "none") {
    throw std::invalid_argument("unknown filter '" + config.filter + "' (valid: none, correlation)");
  }
  return agent;
}

}  // namespace flock_slam::slam
