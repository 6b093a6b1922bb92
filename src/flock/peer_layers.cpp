#include "flock_slam/flock/peer_layers.h"

#include <algorithm>
#include <stdexcept>

#include "flock_slam/flock/rendezvous.h"

namespace flock_slam::flock {

void PeerLayers::attach(slam::Agent* agent) {
  if (agent_ == agent && agent->composing()) return;  // (a reset or resumed agent forgets its compose)
  if (!agent->has_tbm_map()) throw std::invalid_argument("the peers' layers need cell_model: tbm");
  agent_ = agent;
  agent_->set_compose([this](TbmGrid* composed) {
    compose(composed, agent_->optimized_trajectory(), "", last_stats_);
  });
}

void PeerLayers::detach() {
  if (agent_) agent_->set_compose(nullptr);
  agent_ = nullptr;
}

MergeStats PeerLayers::merge(const std::string& peer, TbmGrid map, const geometry::Pose2& peer_map_in_this_map,
                             const CellRegions& conflicts_in_this, const CellRegions& conflicts_in_peer,
                             std::optional<geometry::StampNs> anchor_stamp) {
  if (!agent_ || !agent_->composing()) throw std::logic_error("PeerLayers::merge before attach()");
  PeerLayer layer;
  layer.map = std::move(map);
  layer.peer_map_in_this_map = peer_map_in_this_map;
  const std::vector<slam::TimedPose> trajectory = agent_->optimized_trajectory();
  if (!trajectory.empty()) {
    auto at = trajectory.end() - 1;
    if (anchor_stamp) {
      at = std::lower_bound(trajectory.begin(), trajectory.end(), *anchor_stamp,
                            [](const slam::TimedPose& p, geometry::StampNs s) { return p.stamp_ns < s; });
      if (at == trajectory.end()) --at;  // after the last scan: the last one
    }
    layer.anchor_stamp = at->stamp_ns;
    layer.anchor_pose = at->pose;
  }
  layer.conflicts_in_this = conflicts_in_this;
  layer.conflicts_in_peer = conflicts_in_peer;
  layers_.insert_or_assign(peer, std::move(layer));
  std::map<std::string, MergeStats> stats;
  last_stats_ = &stats;
  agent_->recompose();
  last_stats_ = nullptr;
  return stats[peer];
}

geometry::Pose2 PeerLayers::moved(const PeerLayer& layer, const std::vector<slam::TimedPose>& trajectory) const {
  const auto at = std::lower_bound(trajectory.begin(), trajectory.end(), layer.anchor_stamp,
                                   [](const slam::TimedPose& p, geometry::StampNs s) { return p.stamp_ns < s; });
  if (at == trajectory.end() || at->stamp_ns != layer.anchor_stamp) return layer.peer_map_in_this_map;
  // The anchor scan's move since the merge, applied to the peer's frame.
  return at->pose * layer.anchor_pose.inverse() * layer.peer_map_in_this_map;
}

void PeerLayers::compose(TbmGrid* into, const std::vector<slam::TimedPose>& trajectory, const std::string& except,
                         std::map<std::string, MergeStats>* stats) const {
  for (const auto& [peer, layer] : layers_) {
    if (peer == except) continue;
    const MergeStats s =
        merge_maps(into, layer.map, moved(layer, trajectory), config_, layer.conflicts_in_this, layer.conflicts_in_peer);
    if (stats) (*stats)[peer] = s;
  }
}

TbmGrid PeerLayers::offer_for(const std::string& peer) const {
  if (!agent_) throw std::logic_error("PeerLayers::offer_for before attach()");
  TbmGrid out = copy_map(*agent_->own_tbm_map());
  compose(&out, agent_->optimized_trajectory(), peer);
  return out;
}

}  // namespace flock_slam::flock
