// The peers' evidence kept apart (issue 19, towards item 2). An agent that
// merges a peer's map keeps it as a layer: the peer's last map as it came,
// at the relation the match found. The map the agent matches against,
// publishes and saves is its own map with every layer written over it
// (slam::Agent::set_compose), composed again when a layer changes: a peer
// met again replaces its layer, so its evidence counts once, not once per
// meeting (Dempster's rule is not idempotent: re-fusing a map that already
// holds it counts it twice).
// A layer stays at the relation it was merged at, as the own map stays
// where it was: neither is re-rendered after a merge (slam/agent.cpp says
// why). What would let a merged map straighten with later loop closures is
// the peer's submaps as nodes of this agent's pose graph (issue 19, item 2),
// for which a layer is the unit a constraint would move.
// What an agent sends a peer (its offer, or its reply) is its own map with
// the other peers' layers over it, never the layer of that peer. What this
// does not stop: evidence that reaches an agent by two paths counts twice
// (a third robot met directly and inside a peer's offer; a peer's own
// evidence coming back inside a third robot's layer), as every merge did
// before; and a saved map is the composed one, so an agent restarted from
// it holds its peers' evidence fused, and a peer met again counts twice.
// ROS-free; the offline flock and flock_slam_node both hold one per agent.
#pragma once

#include <map>
#include <string>

#include "flock_slam/flock/map_merge.h"
#include "flock_slam/geometry/pose2.h"
#include "flock_slam/slam/agent.h"

namespace flock_slam::flock {

struct PeerLayer {
  TbmGrid map{0.05};
  geometry::Pose2 peer_map_in_this_map;
  CellRegions conflicts_in_this;  // cells of this map left out
  CellRegions conflicts_in_peer;  // cells of the peer's map left out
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
  slam::Agent* agent_ = nullptr;
  std::map<std::string, MergeStats>* last_stats_ = nullptr;  // during merge(): where compose puts its stats
};

}  // namespace flock_slam::flock
