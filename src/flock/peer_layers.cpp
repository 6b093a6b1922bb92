#include "flock_slam/flock/peer_layers.h"

#include <stdexcept>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/flock/rendezvous.h"

namespace flock_slam::flock {

void PeerLayers::attach(slam::Agent* agent) {
  if (agent_ == agent && agent->composing()) return;
  if (!agent->has_tbm_map()) throw std::invalid_argument("the peers' layers need cell_model: tbm");
  if (agent_ != agent) detach();
  agent_ = agent;
  agent_->set_compose([this](TbmGrid* composed) { compose(composed, "", last_stats_); }, !config_.track_composed);
}

void PeerLayers::detach() {
  if (agent_) agent_->set_compose(nullptr);
  agent_ = nullptr;
}

MergeStats PeerLayers::merge(const std::string& peer, TbmGrid map, const geometry::Pose2& peer_map_in_this_map,
                             const CellRegions& conflicts_in_this, const CellRegions& conflicts_in_peer) {
  if (!agent_ || !agent_->composing()) throw std::logic_error("PeerLayers::merge before attach()");
  layers_.insert_or_assign(peer, PeerLayer{std::move(map), peer_map_in_this_map, conflicts_in_this, conflicts_in_peer});
  std::map<std::string, MergeStats> stats;
  struct Collect {  // the stats pointer never outlives `stats`, even if composing throws
    std::map<std::string, MergeStats>** slot;
    ~Collect() { *slot = nullptr; }
  } collect{&last_stats_};
  last_stats_ = &stats;
  agent_->recompose();
  return stats[peer];
}

void PeerLayers::compose(TbmGrid* into, const std::string& except, std::map<std::string, MergeStats>* stats) const {
  for (const auto& [peer, layer] : layers_) {
    if (peer == except) continue;
    const MergeStats s =
        merge_maps(into, layer.map, layer.peer_map_in_this_map, config_, layer.conflicts_in_this, layer.conflicts_in_peer);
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
