// The peers' evidence kept apart (issue 19, towards item 2). An agent that
// merges a peer's map keeps it as a layer: the peer's last map as it came,
// at the relation the match found. The map the agent matches against,
// publishes and saves is its own map with every layer written over it
// (slam::Agent::set_compose), composed again when a layer changes: a peer
// met again replaces its layer, so its evidence counts once, not once per
// meeting (Dempster's rule is not idempotent: re-fusing a map that already
// holds it counts it twice).
// A layer is not re-rendered after a merge (slam/agent.cpp says why). Its
// relation, one meeting's match, may be refined (merge.refine_every_scans):
// where this agent's own scans show a place the layer also holds, each
// such scan matched in the layer near where the relation puts it is one
// sample of the relation, and the relation becomes the rigid transform
// that best puts every sample's layer pose on its own-map pose (positions
// and headings, the outliers trimmed). Many places instead of one moment:
// the two maps' drift is averaged over where both saw, which is what the
// relations across two robots' trajectories measure. With
// merge.track_composed the agent tracks against the layer and its poses
// follow it, so the samples would agree with whatever relation it has;
// the refinement is meant for agents that track their own map. What would
// let a merged map bend with later loop closures is the peer's submaps as
// nodes of this agent's pose graph (issue 19, item 2).
// What an agent sends a peer (its offer, or its reply) is its own map with
// the other peers' layers over it, never the layer of that peer. What this
// does not stop: evidence that reaches an agent by two paths counts twice
// (a third robot met directly and inside a peer's offer; a peer's own
// evidence coming back inside a third robot's layer), as every merge did
// before; and a saved map is the composed one, so an agent restarted from
// it holds its peers' evidence fused, and a peer met again counts twice.
// ROS-free; the offline flock and flock_slam_node both hold one per agent.
#pragma once

#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "flock_slam/flock/map_merge.h"
#include "flock_slam/flock/relative_pose.h"
#include "flock_slam/geometry/pose2.h"
#include "flock_slam/slam/agent.h"

namespace flock_slam::flock {

// One match of this agent's scan in a layer: where it was in its own map
// and where it fits in the layer's.
struct RelationSample {
  geometry::StampNs stamp_ns = 0;
  geometry::Pose2 in_this;
  geometry::Pose2 in_layer;
  // A match along a corridor (MergeConfig::refine_line_samples): poses along
  // this direction (radians, in the layer's frame) score alike, so the sample
  // fixes its heading and its position across the line, not along it. NaN:
  // the whole position.
  double line_rad = std::numeric_limits<double>::quiet_NaN();
  bool on_line() const { return !std::isnan(line_rad); }
};

// Whether an ambiguous match is one along a line (a corridor): every pose
// apart from the best that competes with it (Contender::competes) has the
// best's heading (within max_turn_rad) and lies along one direction from it
// (within max_spread_rad of their mean, either way along it), and the list
// of such poses is complete. `line_rad`: that direction, in the match's map.
bool along_a_line(const RelativePoseResult& match, double max_turn_rad, double max_spread_rad,
                  double* line_rad);

// The layer's map frame in this map that best puts the samples' layer
// poses on their own-map poses: least squares over positions (sigma_m) and
// headings (sigma_rad), the samples far off the first fit (three times the
// median residual, at least 0.1 m) left out of the second. A sample on a
// line counts its position across the line only (Gauss-Newton steps from
// the fit of the whole-position samples). `used`: the samples the second
// fit kept. False with no sample.
// `start`: where the fit starts when every sample is on a line (what the
// lines leave free stays there: the layer passes the meeting's relation).
bool fit_relation(const std::vector<RelationSample>& samples, double sigma_m, double sigma_rad, geometry::Pose2* out,
                  int* used = nullptr, std::vector<char>* kept = nullptr, const geometry::Pose2* start = nullptr);

// The relation place by place (MergeConfig::refine_local_m): for each block
// of `bounds_m` (this map, metres; blocks of block_m), the fit of the
// `kept` samples weighted by a Gaussian of width local_m around the
// block's centre (their positions in this map; a block whose samples are all on
// lines starts from `base`, which keeps what the lines leave free), blended with `base` by
// weight: a block with samples of total weight W near it takes W / (W + 1)
// of the way from `base` to its own fit; `base` where none is near (the
// layers take the meeting's relation: a fit of samples elsewhere says
// less about a place than the match made there).
RelationField fit_field(const std::vector<RelationSample>& samples, const std::vector<char>& kept,
                        const geometry::Pose2& base, double local_m, double block_m, double sigma_m,
                        double sigma_rad, double min_x_m, double min_y_m, double max_x_m, double max_y_m);

struct PeerLayer {
  TbmGrid map{0.05};
  geometry::Pose2 peer_map_in_this_map;
  CellRegions conflicts_in_this;  // cells of this map left out
  CellRegions conflicts_in_peer;  // cells of the peer's map left out
  // The refinement (merge.refine_every_scans).
  geometry::Pose2 merged_relation;  // as the meeting's match gave it
  std::vector<RelationSample> samples;
  std::shared_ptr<const RelativePoseEstimator> estimator;  // on the layer's map, built at its first sample
  // This agent's scans from before the merge, every refine_every_scans-th
  // map scan at its optimised pose, matched refine_backlog_per_scan a step
  // (the layer holds the peer's past: this agent's past saw the same places).
  struct Past {
    geometry::LaserScan scan;
    geometry::Pose2 pose;
  };
  std::vector<Past> backlog;
  std::size_t backlog_next = 0;
  int tried = 0;     // scans matched in it
  int moved = 0;     // times its relation moved
  int fit_used = 0;  // samples the last fit kept
  int line_samples = 0;  // of the samples, those on a line (merge.refine_line_samples)
  // The matches left out, by verdict: weak (nothing in the window scores
  // min_score; under half the points on cells the layer observed; a best
  // below min_score over those), ambiguous (of them, those whose rivals lie
  // along one line at their heading), too few points.
  int weak_nothing = 0, weak_unobserved = 0, weak_score = 0;
  int rejected_ambiguous = 0, ambiguous_on_a_line = 0, rejected_too_few = 0;
  RelationField field;  // with refine_local_m, place by place (its fallback, where no sample is near: merged_relation)
  std::size_t field_samples = 0;  // the samples when it was fitted
  double cpu_ms = 0.0;  // matching, fitting and composing again
};

class PeerLayers {
 public:
  explicit PeerLayers(MergeConfig config = {}) : config_(std::move(config)) {}
  ~PeerLayers() { detach(); }  // the agent must outlive the layers (both owners declare it first)
  PeerLayers(const PeerLayers&) = delete;
  PeerLayers& operator=(const PeerLayers&) = delete;

  // Makes `agent` compose its map from its own and these layers (again after
  // the agent was reset or resumed, which forgets it).
  void attach(slam::Agent* agent);
  void detach();

  // `peer`'s map merged into the attached agent: it replaces what the peer
  // sent before, and the agent's map is composed again. Returns the stats of
  // this layer's merge.
  MergeStats merge(const std::string& peer, TbmGrid map, const geometry::Pose2& peer_map_in_this_map,
                   const CellRegions& conflicts_in_this = {}, const CellRegions& conflicts_in_peer = {});

  // After each of the attached agent's steps (its scan, as processed; the
  // step's result): every merge.refine_every_scans map scans, the scan is
  // matched in each layer and the layers' relations refitted; the agent's
  // map is composed again when one moved. After a loop closure the samples
  // take the agent's optimised poses. Returns whether a relation moved.
  bool observe(const geometry::LaserScan& scan, const slam::StepResult& step);

  // Writes every layer but `except`'s into `into`.
  void compose(TbmGrid* into, const std::string& except = "", std::map<std::string, MergeStats>* stats = nullptr) const;

  // What to send `peer`: the attached agent's own map with every other
  // peer's layer over it (the agent's map as it is, without layers).
  TbmGrid offer_for(const std::string& peer) const;

  // What both owners (the offline flock, flock_slam_node) call, whichever
  // merge.layers says. A merge: as a layer (attaching `agent`; cpu_ms the
  // whole composition), or fused into the agent's map for good.
  MergeStats merge_into(slam::Agent* agent, const std::string& peer, TbmGrid map,
                        const geometry::Pose2& peer_map_in_this_map, const CellRegions& conflicts_in_this,
                        const CellRegions& conflicts_in_peer);
  // Whether what goes to a peer differs from the agent's map (layers on, and some).
  bool sends_own_map() const { return config_.layers && !layers_.empty(); }
  // What `agent` sends `peer`: offer_for(peer), or a copy of its map.
  TbmGrid map_for(const slam::Agent& agent, const std::string& peer) const;

  const PeerLayer* find(const std::string& peer) const {
    const auto it = layers_.find(peer);
    return it == layers_.end() ? nullptr : &it->second;
  }
  bool empty() const { return layers_.empty(); }
  std::size_t size() const { return layers_.size(); }
  const MergeConfig& config() const { return config_; }

 private:
  MergeConfig config_;
  std::map<std::string, PeerLayer> layers_;  // by peer, composed in name order
  bool refine(PeerLayer* layer, const geometry::LaserScan& scan, const geometry::Pose2& pose);
  bool fit(PeerLayer* layer, const geometry::Pose2& where);

  slam::Agent* agent_ = nullptr;
  int map_scans_ = 0;  // the attached agent's, since attach()
  std::map<std::string, MergeStats>* last_stats_ = nullptr;  // during merge(): where compose puts its stats
};

}  // namespace flock_slam::flock
