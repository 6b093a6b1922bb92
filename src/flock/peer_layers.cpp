#include "flock_slam/flock/peer_layers.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <unordered_map>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/geometry/solve3.h"
#include "flock_slam/flock/rendezvous.h"

namespace flock_slam::flock {

namespace {

using geometry::normalize_angle;
using geometry::Pose2;

// The weighted fit: the heading minimises
//   sum w |R(theta) q' - p'|^2 / sigma_m^2 + sum w (d - theta)^2 / sigma_rad^2
// (q', p' the positions about their weighted means, d each sample's heading
// difference), by Newton steps from the headings' mean direction; then the
// translation puts the layer poses' mean on the own poses' mean.
Pose2 closed_form_fit(const std::vector<RelationSample>& s, const std::vector<double>& w, double sigma_m,
                      double sigma_rad) {
  double wsum = 0.0, qx = 0.0, qy = 0.0, px = 0.0, py = 0.0, dc = 0.0, ds = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    wsum += w[i];
    qx += w[i] * s[i].in_layer.x();
    qy += w[i] * s[i].in_layer.y();
    px += w[i] * s[i].in_this.x();
    py += w[i] * s[i].in_this.y();
    const double d = s[i].in_this.theta() - s[i].in_layer.theta();
    dc += w[i] * std::cos(d);
    ds += w[i] * std::sin(d);
  }
  qx /= wsum, qy /= wsum, px /= wsum, py /= wsum;
  double a = 0.0, b = 0.0;  // R(theta) q' . p' = a cos(theta) + b sin(theta)
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double ux = s[i].in_layer.x() - qx, uy = s[i].in_layer.y() - qy;
    const double vx = s[i].in_this.x() - px, vy = s[i].in_this.y() - py;
    a += w[i] * (ux * vx + uy * vy);
    b += w[i] * (ux * vy - uy * vx);
  }
  const double km = 1.0 / (sigma_m * sigma_m), kr = 1.0 / (sigma_rad * sigma_rad);
  double theta = std::atan2(ds, dc);
  for (int iteration = 0; iteration < 20; ++iteration) {
    double heading = 0.0;  // sum w (d - theta), wrapped
    for (std::size_t i = 0; i < s.size(); ++i) {
      heading += w[i] * normalize_angle(s[i].in_this.theta() - s[i].in_layer.theta() - theta);
    }
    const double slope = km * (a * std::sin(theta) - b * std::cos(theta)) - kr * heading;
    const double curvature = km * (a * std::cos(theta) + b * std::sin(theta)) + kr * wsum;
    if (!(curvature > 0.0)) break;
    const double step = slope / curvature;
    theta = normalize_angle(theta - step);
    if (std::abs(step) < 1e-12) break;
  }
  const double c = std::cos(theta), sn = std::sin(theta);
  return Pose2(px - (c * qx - sn * qy), py - (sn * qx + c * qy), theta);
}

// The same objective with samples on a line, whose position residual is its
// component across the line (the line turns with the relation): Gauss-Newton
// steps on (x, y, theta) from `start`. Along a direction no sample fixes
// (every sample on parallel lines) the step is zero: the start's stands.
Pose2 line_fit(const std::vector<RelationSample>& s, const std::vector<double>& w, double sigma_m, double sigma_rad,
               const Pose2& start) {
  double tx = start.x(), ty = start.y(), theta = start.theta();
  const double km = 1.0 / (sigma_m * sigma_m), kr = 1.0 / (sigma_rad * sigma_rad);
  for (int iteration = 0; iteration < 20; ++iteration) {
    double H[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, g[3] = {0.0, 0.0, 0.0};  // H: upper triangle, row by row
    const auto add = [&](const double J[3], double r, double k) {
      for (int a = 0, n = 0; a < 3; ++a) {
        g[a] -= k * J[a] * r;  // minus the gradient: the step solves H d = g
        for (int b = a; b < 3; ++b) H[n++] += k * J[a] * J[b];
      }
    };
    const double c = std::cos(theta), sn = std::sin(theta);
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (!(w[i] > 0.0)) continue;
      const double qx = s[i].in_layer.x(), qy = s[i].in_layer.y();
      const double rx = c * qx - sn * qy + tx - s[i].in_this.x(), ry = sn * qx + c * qy + ty - s[i].in_this.y();
      const double jx = -sn * qx - c * qy, jy = c * qx - sn * qy;  // d(rx, ry) / dtheta
      if (s[i].on_line()) {
        const double phi = theta + s[i].line_rad;
        const double nx = -std::sin(phi), ny = std::cos(phi);  // across the line, in this map
        const double J[3] = {nx, ny, -std::cos(phi) * rx - std::sin(phi) * ry + nx * jx + ny * jy};
        add(J, nx * rx + ny * ry, w[i] * km);
      } else {
        const double Jx[3] = {1.0, 0.0, jx}, Jy[3] = {0.0, 1.0, jy};
        add(Jx, rx, w[i] * km);
        add(Jy, ry, w[i] * km);
      }
      const double J[3] = {0.0, 0.0, -1.0};
      add(J, normalize_angle(s[i].in_this.theta() - s[i].in_layer.theta() - theta), w[i] * kr);
    }
    // A hair of damping keeps the system solvable when a direction is free.
    const double damping = 1e-9 * (H[0] + H[3] + H[5]);
    H[0] += damping, H[3] += damping, H[5] += damping;
    double d[3];
    if (!geometry::solve_symmetric3(H, g, d)) break;
    tx += d[0], ty += d[1], theta = normalize_angle(theta + d[2]);
    if (std::abs(d[0]) + std::abs(d[1]) < 1e-12 && std::abs(d[2]) < 1e-14) break;
  }
  return Pose2(tx, ty, theta);
}

// The fit of every sample: the closed form when none is on a line (the
// refinement as it was without line samples, to the bit); else Gauss-Newton
// steps from the closed form of the whole-position samples. With none of
// those the steps start at `start` (where the samples leave the position
// along their lines free, it stays there: a line sample's place along its
// corridor is wherever the search found a best, not evidence), or, without
// one, at the closed form of every sample, lines taken whole.
Pose2 weighted_fit(const std::vector<RelationSample>& s, const std::vector<double>& w, double sigma_m,
                   double sigma_rad, const Pose2* start = nullptr) {
  bool lines = false, whole = false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!(w[i] > 0.0)) continue;
    (s[i].on_line() ? lines : whole) = true;
  }
  if (!lines) return closed_form_fit(s, w, sigma_m, sigma_rad);
  if (!whole && start) return line_fit(s, w, sigma_m, sigma_rad, *start);
  std::vector<double> start_w = w;
  if (whole) {
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (s[i].on_line()) start_w[i] = 0.0;
    }
  }
  return line_fit(s, w, sigma_m, sigma_rad, closed_form_fit(s, start_w, sigma_m, sigma_rad));
}

// A sample's distance from a relation: the position's (across its line, for
// a sample on one), and the heading's in metres (sigma_m per sigma_rad).
double residual(const RelationSample& s, const Pose2& relation, double sigma_m, double sigma_rad) {
  const Pose2 predicted = relation * s.in_layer;
  double dx = predicted.x() - s.in_this.x(), dy = predicted.y() - s.in_this.y();
  if (s.on_line()) {
    const double phi = relation.theta() + s.line_rad;
    dx = -std::sin(phi) * dx + std::cos(phi) * dy;
    dy = 0.0;
  }
  const double dt = normalize_angle(predicted.theta() - s.in_this.theta()) * sigma_m / sigma_rad;
  return std::sqrt(dx * dx + dy * dy + dt * dt);
}

}  // namespace

bool along_a_line(const RelativePoseResult& match, double max_turn_rad, double max_spread_rad,
                  double* line_rad) {
  if (match.verdict != MatchVerdict::kAmbiguous || !match.contenders_complete) return false;
  // The rivals' directions from the best are axes (either way along the
  // line): their mean is half the angle of the mean of twice theirs.
  double c2 = 0.0, s2 = 0.0;
  std::vector<double> directions;
  for (const RelativePoseResult::Contender& k : match.contenders) {
    if (!k.competes) continue;
    if (std::abs(normalize_angle(k.pose.theta() - match.pose.theta())) > max_turn_rad) return false;
    const double dx = k.pose.x() - match.pose.x(), dy = k.pose.y() - match.pose.y();
    if (!(std::hypot(dx, dy) > 0.0)) return false;
    directions.push_back(std::atan2(dy, dx));
    c2 += std::cos(2.0 * directions.back());
    s2 += std::sin(2.0 * directions.back());
  }
  if (directions.empty()) return false;
  const double mean = 0.5 * std::atan2(s2, c2);
  for (const double d : directions) {
    if (std::abs(0.5 * normalize_angle(2.0 * (d - mean))) > max_spread_rad) return false;
  }
  *line_rad = mean;
  return true;
}

bool fit_relation(const std::vector<RelationSample>& samples, double sigma_m, double sigma_rad, Pose2* out, int* used,
                  std::vector<char>* kept_mask, const Pose2* start) {
  if (samples.empty()) return false;
  std::vector<double> w(samples.size(), 1.0);
  const Pose2 first = weighted_fit(samples, w, sigma_m, sigma_rad, start);
  std::vector<double> r(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) r[i] = residual(samples[i], first, sigma_m, sigma_rad);
  std::vector<double> sorted = r;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double limit = std::max(3.0 * sorted[sorted.size() / 2], 0.1);
  int kept = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    w[i] = r[i] <= limit ? 1.0 : 0.0;
    kept += r[i] <= limit;
  }
  *out = weighted_fit(samples, w, sigma_m, sigma_rad, start);
  if (used) *used = kept;
  if (kept_mask) {
    kept_mask->resize(samples.size());
    for (std::size_t i = 0; i < samples.size(); ++i) (*kept_mask)[i] = w[i] > 0.0;
  }
  return true;
}

RelationField fit_field(const std::vector<RelationSample>& samples, const std::vector<char>& kept, const Pose2& base,
                        double local_m, double block_m, double sigma_m, double sigma_rad, double min_x_m,
                        double min_y_m, double max_x_m, double max_y_m) {
  RelationField field;
  field.block_m = block_m;
  field.fallback = base;
  if (!(local_m > 0.0) || samples.empty() || !(max_x_m > min_x_m) || !(max_y_m > min_y_m)) return field;
  field.min_bx = static_cast<int>(std::floor(min_x_m / block_m));
  field.min_by = static_cast<int>(std::floor(min_y_m / block_m));
  field.width = static_cast<int>(std::floor(max_x_m / block_m)) - field.min_bx + 1;
  field.height = static_cast<int>(std::floor(max_y_m / block_m)) - field.min_by + 1;
  field.blocks.assign(static_cast<std::size_t>(field.width) * field.height, base);
  field.weights.assign(field.blocks.size(), 0.0f);
  const double reach2 = 9.0 * local_m * local_m;  // beyond 3 widths a weight is below 1 %
  // The kept samples in squares as wide as the reach: a block looks at the
  // 3 x 3 squares around its own, not at every sample, so a refit costs the
  // blocks times the samples near them (a long run's samples spread over
  // its building). Their indices in the samples' order: each block's sums
  // run in the same order as over all samples, so the fit is the same to the bit.
  const double square_m = 3.0 * local_m * (1.0 + 1e-9);  // a hair wider: a sample at the reach is never two squares off
  const auto square_of = [square_m](double v) { return static_cast<std::int64_t>(std::floor(v / square_m)); };
  const auto key = [](std::int64_t sx, std::int64_t sy) {  // unsigned: a negative square shifts without UB
    return (static_cast<std::uint64_t>(sx) << 32) ^ (static_cast<std::uint64_t>(sy) & 0xffffffffULL);
  };
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> squares;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (kept[i]) squares[key(square_of(samples[i].in_this.x()), square_of(samples[i].in_this.y()))].push_back(i);
  }
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> around;  // by a block's square: the 3 x 3 squares' samples
  std::vector<RelationSample> near;
  std::vector<double> w;
  for (int by = 0; by < field.height; ++by) {
    for (int bx = 0; bx < field.width; ++bx) {
      const double cx = (field.min_bx + bx + 0.5) * block_m, cy = (field.min_by + by + 0.5) * block_m;
      const std::int64_t sx = square_of(cx), sy = square_of(cy);
      auto [candidates, fresh] = around.try_emplace(key(sx, sy));
      if (fresh) {
        for (std::int64_t dy = -1; dy <= 1; ++dy) {
          for (std::int64_t dx = -1; dx <= 1; ++dx) {
            const auto it = squares.find(key(sx + dx, sy + dy));
            if (it != squares.end()) candidates->second.insert(candidates->second.end(), it->second.begin(), it->second.end());
          }
        }
        std::sort(candidates->second.begin(), candidates->second.end());
      }
      near.clear();
      w.clear();
      double total = 0.0;
      for (const std::size_t i : candidates->second) {
        const double dx = samples[i].in_this.x() - cx, dy = samples[i].in_this.y() - cy;
        const double d2 = dx * dx + dy * dy;
        if (d2 > reach2) continue;
        near.push_back(samples[i]);
        w.push_back(std::exp(-0.5 * d2 / (local_m * local_m)));
        total += w.back();
      }
      if (near.empty()) continue;
      const Pose2 local = weighted_fit(near, w, sigma_m, sigma_rad, &base);
      const std::size_t k = static_cast<std::size_t>(by) * field.width + bx;
      field.blocks[k] = geometry::interpolate(base, local, total / (total + 1.0));
      field.weights[k] = static_cast<float>(total);
    }
  }
  return field;
}

void PeerLayers::attach(slam::Agent* agent) {
  if (agent_ == agent && agent->composing()) return;
  if (!agent->has_tbm_map()) throw std::invalid_argument("the peers' layers need cell_model: tbm");
  if (agent_ != agent) detach();
  agent_ = agent;
  map_scans_ = 0;
  agent_->set_compose([this](TbmGrid* composed) { compose(composed, "", last_stats_); }, !config_.track_composed);
}

void PeerLayers::detach() {
  if (agent_) agent_->set_compose(nullptr);
  agent_ = nullptr;
}

MergeStats PeerLayers::merge(const std::string& peer, TbmGrid map, const geometry::Pose2& peer_map_in_this_map,
                             const CellRegions& conflicts_in_this, const CellRegions& conflicts_in_peer) {
  if (!agent_ || !agent_->composing()) throw std::logic_error("PeerLayers::merge before attach()");
  PeerLayer layer;
  layer.map = std::move(map);
  layer.peer_map_in_this_map = layer.merged_relation = layer.field.fallback = peer_map_in_this_map;
  layer.conflicts_in_this = conflicts_in_this;
  layer.conflicts_in_peer = conflicts_in_peer;
  if (config_.refine_every_scans > 0 && config_.refine_backlog_per_scan > 0) {
    int k = 0;
    agent_->for_each_map_scan([&](const geometry::LaserScan& scan, const Pose2& pose) {
      if (++k % config_.refine_every_scans == 0) layer.backlog.push_back({scan, pose});
    });
  }
  layers_.insert_or_assign(peer, std::move(layer));  // a new map: its samples start afresh
  std::map<std::string, MergeStats> stats;
  struct Collect {  // the stats pointer never outlives `stats`, even if composing throws
    std::map<std::string, MergeStats>** slot;
    ~Collect() { *slot = nullptr; }
  } collect{&last_stats_};
  last_stats_ = &stats;
  agent_->recompose();
  // Composed now, not when next read (an agent tracking its own map composes
  // lazily): the merge's stats come from composing.
  static_cast<const slam::Agent*>(agent_)->tbm_map();
  return stats[peer];
}

bool PeerLayers::observe(const geometry::LaserScan& scan, const slam::StepResult& step) {
  if (!agent_ || layers_.empty() || config_.refine_every_scans <= 0 || !config_.layers) return false;
  if (step.loop_closed) {  // the agent's poses moved: the samples' own-map poses with them
    std::unordered_map<geometry::StampNs, Pose2> by_stamp;
    for (const slam::TimedPose& p : agent_->optimized_trajectory()) by_stamp[p.stamp_ns] = p.pose;
    for (auto& entry : layers_) {
      for (RelationSample& sample : entry.second.samples) {
        const auto at = by_stamp.find(sample.stamp_ns);
        if (at != by_stamp.end()) sample.in_this = at->second;
      }
      for (PeerLayer::Past& past : entry.second.backlog) {
        const auto at = by_stamp.find(past.scan.stamp_ns);
        if (at != by_stamp.end()) past.pose = at->second;
      }
    }
  }
  if (!step.map_updated) return false;
  const bool now = ++map_scans_ % config_.refine_every_scans == 0;
  bool moved = false;
  for (auto& entry : layers_) {
    PeerLayer& layer = entry.second;
    const double start = common::thread_cpu_ms();
    bool fitted = false;
    for (int k = 0; k < config_.refine_backlog_per_scan && layer.backlog_next < layer.backlog.size(); ++k) {
      const PeerLayer::Past& past = layer.backlog[layer.backlog_next++];
      fitted = refine(&layer, past.scan, past.pose) || fitted;
    }
    if (layer.backlog_next == layer.backlog.size()) {
      layer.backlog = {};  // done: its memory back
      layer.backlog_next = 0;
    }
    if (now) fitted = refine(&layer, scan, step.pose) || fitted;
    const bool layer_moved = fitted && fit(&layer, step.pose);
    moved = moved || layer_moved;
    layer.cpu_ms += common::thread_cpu_ms() - start;
  }
  if (moved) {
    const double start = common::thread_cpu_ms();
    agent_->recompose();
    const double share = (common::thread_cpu_ms() - start) / static_cast<double>(layers_.size());
    for (auto& entry : layers_) entry.second.cpu_ms += share;
  }
  return moved;
}

// A match of `scan` (at `pose`, this map) in the layer near where its
// relation puts it: a sample when accepted. True when one was added.
bool PeerLayers::refine(PeerLayer* layer, const geometry::LaserScan& scan, const Pose2& pose) {
  if (!layer->estimator) {
    RelativePoseConfig c;  // the meeting's search, in a window around the relation
    c.window_translation_m = config_.refine_window_m;
    c.window_rotation_rad = config_.refine_window_rad;
    c.min_score = config_.refine_min_score;
    c.score_observed_only = true;  // only where the layer saw: elsewhere a scan neither confirms nor contradicts
    layer->estimator = std::make_shared<RelativePoseEstimator>(layer->map, c);
  }
  const RelativePoseEstimator& estimator = *layer->estimator;
  const QueryPoints query = make_query(&scan, agent_->own_tbm_map(), pose, estimator.config());
  const RelativePoseResult match = estimator.estimate(query, layer->peer_map_in_this_map.inverse() * pose);
  ++layer->tried;
  RelationSample sample{scan.stamp_ns, pose, match.pose};
  // Along a corridor the rivals lie along it at the same heading: the match
  // still fixes the heading and the position across it. (A tenth of a
  // radian of turn, 10 degrees of spread: a corridor's rivals, not a
  // room's.)
  const bool on_a_line = !match.accepted && along_a_line(match, 0.1, 0.17,
                                                         &sample.line_rad);
  if (!match.accepted && !(config_.refine_line_samples && on_a_line)) {
    layer->weak_nothing += match.weak == WeakReason::kNothingInWindow;
    layer->weak_unobserved += match.weak == WeakReason::kUnobserved;
    layer->weak_score += match.weak == WeakReason::kLowScore;
    layer->rejected_ambiguous += match.verdict == MatchVerdict::kAmbiguous;
    layer->rejected_too_few += match.verdict == MatchVerdict::kTooFewPoints;
    layer->ambiguous_on_a_line += on_a_line;
    return false;
  }
  if (!on_a_line) sample.line_rad = std::numeric_limits<double>::quiet_NaN();
  layer->samples.push_back(sample);
  layer->line_samples += sample.on_line();
  return true;
}

// The relation refitted to every sample; true when it moved (put the
// agent, at `where` in this map, elsewhere in the layer by more than a
// quarter of a cell or a milliradian: a turn is measured where the robot
// is, not at the layer's origin).
bool PeerLayers::fit(PeerLayer* layer, const Pose2& where) {
  if (static_cast<int>(layer->samples.size()) < config_.refine_min_samples) return false;
  Pose2 fitted;
  int used = 0;
  std::vector<char> kept;
  if (!fit_relation(layer->samples, config_.refine_sigma_m, config_.refine_sigma_rad, &fitted, &used, &kept,
                    &layer->merged_relation)) {
    return false;
  }
  layer->fit_used = used;
  if (used < config_.refine_min_samples) return false;
  const Pose2 in_layer = layer->peer_map_in_this_map.inverse() * where;
  const bool moved = !relations_within(fitted, layer->peer_map_in_this_map, in_layer, 0.0125, 0.001);
  // Place by place, new samples move their places whether or not the global
  // fit moves: the field is fitted again every refine_min_samples of them.
  const bool refield = config_.refine_local_m > 0.0 &&
                       layer->samples.size() >= layer->field_samples + static_cast<std::size_t>(config_.refine_min_samples);
  if (!moved && !refield) return false;
  layer->peer_map_in_this_map = fitted;
  if (config_.refine_local_m > 0.0) {
    layer->field_samples = layer->samples.size();
    // The blocks over the layer's extent where the global fit carries it.
    double min_x = 0.0, min_y = 0.0, max_x = 0.0, max_y = 0.0;
    carried_extent(layer->map, fitted, &min_x, &min_y, &max_x, &max_y);
    // Where no sample is near, the meeting's relation stands: a fit of
    // samples elsewhere says less about a place than the match made there.
    layer->field = fit_field(layer->samples, kept, layer->merged_relation, config_.refine_local_m,
                             config_.refine_block_m, config_.refine_sigma_m, config_.refine_sigma_rad, min_x, min_y,
                             max_x, max_y);
  } else {
    layer->field = RelationField{};
    layer->field.fallback = fitted;
  }
  ++layer->moved;
  return true;
}

void PeerLayers::compose(TbmGrid* into, const std::string& except, std::map<std::string, MergeStats>* stats) const {
  for (const auto& [peer, layer] : layers_) {
    if (peer == except) continue;
    const MergeStats s = layer.field.blocks.empty()
                             ? merge_maps(into, layer.map, layer.peer_map_in_this_map, config_, layer.conflicts_in_this,
                                          layer.conflicts_in_peer)
                             : merge_maps(into, layer.map, layer.field, config_, layer.conflicts_in_this,
                                          layer.conflicts_in_peer);
    if (stats) (*stats)[peer] = s;
  }
}

MergeStats PeerLayers::merge_into(slam::Agent* agent, const std::string& peer, TbmGrid map,
                                  const geometry::Pose2& peer_map_in_this_map, const CellRegions& conflicts_in_this,
                                  const CellRegions& conflicts_in_peer) {
  if (!config_.layers) {
    return merge_maps(agent->tbm_map(), map, peer_map_in_this_map, config_, conflicts_in_this, conflicts_in_peer);
  }
  const double start = common::thread_cpu_ms();
  attach(agent);
  MergeStats stats = merge(peer, std::move(map), peer_map_in_this_map, conflicts_in_this, conflicts_in_peer);
  stats.cpu_ms = common::thread_cpu_ms() - start;
  return stats;
}

TbmGrid PeerLayers::map_for(const slam::Agent& agent, const std::string& peer) const {
  if (sends_own_map() && agent_ == &agent) return offer_for(peer);
  return copy_map(*agent.tbm_map());
}

TbmGrid PeerLayers::offer_for(const std::string& peer) const {
  if (!agent_) throw std::logic_error("PeerLayers::offer_for before attach()");
  TbmGrid out = copy_map(*agent_->own_tbm_map());
  compose(&out, peer);
  return out;
}

}  // namespace flock_slam::flock
