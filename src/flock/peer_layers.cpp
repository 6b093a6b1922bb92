#include "flock_slam/flock/peer_layers.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <unordered_map>

#include "flock_slam/common/cpu_time.h"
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
Pose2 weighted_fit(const std::vector<RelationSample>& s, const std::vector<double>& w, double sigma_m,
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

// A sample's distance from a relation: the position's, and the heading's in
// metres (sigma_m per sigma_rad).
double residual(const RelationSample& s, const Pose2& relation, double sigma_m, double sigma_rad) {
  const Pose2 predicted = relation * s.in_layer;
  const double dx = predicted.x() - s.in_this.x(), dy = predicted.y() - s.in_this.y();
  const double dt = normalize_angle(predicted.theta() - s.in_this.theta()) * sigma_m / sigma_rad;
  return std::sqrt(dx * dx + dy * dy + dt * dt);
}

}  // namespace

bool fit_relation(const std::vector<RelationSample>& samples, double sigma_m, double sigma_rad, Pose2* out, int* used,
                  std::vector<char>* kept_mask) {
  if (samples.empty()) return false;
  std::vector<double> w(samples.size(), 1.0);
  const Pose2 first = weighted_fit(samples, w, sigma_m, sigma_rad);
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
  *out = weighted_fit(samples, w, sigma_m, sigma_rad);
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
  const auto key = [](std::int64_t sx, std::int64_t sy) { return (sx << 32) ^ (sy & 0xffffffffLL); };
  std::unordered_map<std::int64_t, std::vector<std::size_t>> squares;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (kept[i]) squares[key(square_of(samples[i].in_this.x()), square_of(samples[i].in_this.y()))].push_back(i);
  }
  std::unordered_map<std::int64_t, std::vector<std::size_t>> around;  // by a block's square: the 3 x 3 squares' samples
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
      const Pose2 local = weighted_fit(near, w, sigma_m, sigma_rad);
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
  if (!match.accepted) return false;
  layer->samples.push_back({scan.stamp_ns, pose, match.pose});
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
  if (!fit_relation(layer->samples, config_.refine_sigma_m, config_.refine_sigma_rad, &fitted, &used, &kept)) {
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
