// The MultiAgentHandler's parameters and the two steps of a meeting on its
// messages: offers and replies decoded and checked (a peer's data is never
// trusted), matched or merged with the core (flock::align_peer,
// flock::merge_maps), reports filled. The protocol that decides when each
// step runs is flock::Exchange (core); the transport is MultiAgentHandler.
#pragma once

#include <ros/ros.h>

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "flock_slam/FlockExchange.h"
#include "flock_slam/MergeReport.h"
#include "flock_slam/Presence.h"
#include "flock_slam/Rendezvous.h"
#include <geometry_msgs/TransformStamped.h>
#include <sensor_msgs/LaserScan.h>
#include "flock_slam/flock/places.h"
#include "flock_slam/flock/rendezvous.h"
#include "flock_slam/ros/map_msg.h"

namespace flock_slam::ros_bridge {

struct FlockNodeParams {
  std::string agent_id;      // ~agent_id; the handler runs only when it is set
  std::string map_frame;     // this agent's (from the SLAM node)
  std::string flock_config;  // ~flock_config: config/flock.yaml (empty: built-in defaults)
  flock::FlockConfig flock;  // loaded from it; ~flock/<protocol key> overrides its protocol timings
  std::string exchange_topic = "/flock/exchange";
  std::string rendezvous_topic = "/flock/rendezvous";
  std::string reports_topic = "/flock/merge_reports";
  std::string rendezvous_file;  // ~flock/rendezvous_file: the simulator's schedule (bag times)
  std::vector<flock::Meeting> schedule;  // read from it
  double max_peer_map_mb = 256.0;
  std::string presence_topic = "/flock/presence";  // flock_slam/Presence heartbeats
  // Place recognition (flock.places, flock::PlaceRecognizer) runs when
  // flock.place_recognition is on: the config's places.enabled, or
  // ~flock/place_recognition.
  double presence_period_s = 1.0;
};

// Reads ~agent_id, ~flock_config and ~flock/*; throws std::runtime_error on a bad value.
FlockNodeParams read_flock_params(const ros::NodeHandle& private_nh, const std::string& map_frame);

// A peer's offer, decoded: its map, scan and pose (throws std::runtime_error
// on bad data: a pose beyond reach, a map over the limits, a bad scan).
struct PeerOffer {
  flock::TbmGrid map;
  geometry::LaserScan scan;
  geometry::Pose2 pose;
  std::vector<geometry::Point2> recent;  // its recent scans' points at `pose`
};
PeerOffer decode_offer(const flock_slam::FlockExchange& offer, const MapMsgLimits& limits);

// A peer's accepted reply, decoded: its map, the conflict boxes (cells) and
// the pose of its map in ours. Throws std::runtime_error on bad data.
struct PeerReply {
  flock::TbmGrid map;
  flock::CellRegions conflicts;
  geometry::Pose2 peer_in_this_map;
};
PeerReply decode_reply(const flock_slam::FlockExchange& reply, const MapMsgLimits& limits);

// What the handler needs of the agent it serves (SlamNode).
class FlockMapOwner {
 public:
  struct Snapshot {
    std::optional<flock::TbmGrid> map;  // a deep copy: what this agent matches against
    // What to send the peer the snapshot is for, when it is not `map` (with
    // merge.layers: this agent's own map and every other peer's layer over it).
    std::optional<flock::TbmGrid> sent;
    const flock::TbmGrid& to_send() const { return sent ? *sent : *map; }
    sensor_msgs::LaserScan scan_msg;     // the latest processed scan
    geometry::Pose2 mount;               // the laser in base_link
    geometry::Pose2 pose;                // base_link in the map at that scan
    std::vector<geometry::Point2> recent;  // the agent's recent scans' points at `pose` (flock::RecentScans)
    std::uint32_t map_version = 0;
  };
  virtual ~FlockMapOwner() = default;
  // False while the agent has no map yet. `peer`: whom the map is sent to.
  virtual bool snapshot(Snapshot* out, const std::string& peer) = 0;
  // The latest pose and map version, cheaply (for the heartbeat); false while there is no map.
  virtual bool state(geometry::Pose2* pose, std::uint32_t* map_version) = 0;
  // `peer`'s map merged into the live one under the agent's lock (as a
  // layer with merge.layers, flock::PeerLayers, else fused); the map is then
  // republished.
  virtual flock::MergeStats merge_peer(const std::string& peer, const flock::TbmGrid& map,
                                       const geometry::Pose2& peer_map_in_this_map,
                                       const flock::CellRegions& conflicts_in_this,
                                       const flock::CellRegions& conflicts_in_peer) = 0;
  // Processes no scan stamped after stamp_s (ROS time, s) for at most max_s
  // (wall), so that a meeting is atomic for the map as in flock offline; NaN
  // releases the hold.
  virtual void hold_scans_after(double stamp_s, double max_s) = 0;
  // Where `peer`'s map frame is in this one now: its layer's relation as
  // refined from this agent's scans since the merge (flock::PeerLayers,
  // merge.refine_every_scans: the rigid fit over every sample). False when
  // this agent holds no layer of `peer` (merge.layers off, or never merged).
  virtual bool layer_relation(const std::string& peer, geometry::Pose2* peer_map_in_this_map) {
    (void)peer, (void)peer_map_in_this_map;
    return false;
  }
  // The pose of the scan processed at `stamp` after the agent's last
  // optimisation (a loop closure may have moved it); false when the
  // trajectory holds no pose of that stamp (place recognition then takes
  // the pose the place was described at, as flock offline does).
  virtual bool optimised_pose(geometry::StampNs stamp, geometry::Pose2* pose) {
    (void)stamp, (void)pose;
    return false;
  }
};

// One step of a meeting, done: what to send, what to report, how it ended.
struct Answer {
  flock_slam::FlockExchange reply;  // answer_offer: the reply to send
  flock_slam::MergeReport report;
  flock::Outcome outcome = flock::Outcome::kRejected;
  std::optional<geometry_msgs::TransformStamped> tf;  // between the two map frames, after a merge
};
// The computing agent's step: decode and check the offer, match it against
// a snapshot of the owner's map (with `memory`, the caller's of this peer:
// flock::align_peer), merge it on acceptance.
// With `readings` (this agent's recent proximity readings of the peer, in
// stamp order), the search is limited to the distance of the last one at
// or before the peer's scan (the first one when all are later), as flock
// offline takes it (flock::PeerRange).
struct RangeReading {
  double distance_m = 0.0;
  double stamp_s = 0.0;
};
Answer answer_offer(const flock_slam::FlockExchange& offer, FlockMapOwner* owner, const FlockNodeParams& params,
                    const MapMsgLimits& peer_limits, flock::PeerHypotheses* memory = nullptr,
                    const std::vector<RangeReading>* readings = nullptr);
// Which of `readings` (stamp order) an attempt on a peer scan of scan_s
// uses: the last at or before it, else the first; nullptr when none.
const RangeReading* reading_for(const std::vector<RangeReading>& readings, double scan_s);
// The tf between two map frames that a merge published (`published`, from
// the smaller name's frame to the greater's), at the layer's relation now
// (peer_map_in_this_map: the peer's map frame in `map_frame`, this agent's):
// the transform to send again, stamped `now`, when the relation moved by
// more than a millimetre (the peer's map origin, in this map) or a tenth of
// a milliradian; none otherwise.
std::optional<geometry_msgs::TransformStamped> refined_map_tf(const geometry_msgs::TransformStamped& published,
                                                              const std::string& map_frame,
                                                              const geometry::Pose2& peer_map_in_this_map,
                                                              const ros::Time& now);
// The tf between the two map frames after a merge at `peer_map_in_this_map`
// (the peer's frame: peer_frame_id, else "<peer>/map"), from the smaller
// name's frame to the greater's.
geometry_msgs::TransformStamped map_frames_tf(const FlockNodeParams& params, const std::string& peer,
                                             const std::string& peer_frame_id,
                                             const geometry::Pose2& peer_map_in_this_map);
std::uint64_t message_bytes(const flock_slam::FlockExchange& msg);  // serialised
// The computing agent's side of an accepted match, a meeting's or a
// place's: `peer`'s map merged into the owner's (`conflicts` left out), the
// report's merge figures, the reply given this agent's map as it was before
// (`own`, the snapshot matched against) and the conflict boxes; returns the
// tf between the two map frames (map_frames_tf).
geometry_msgs::TransformStamped merge_accepted(const std::string& peer, const std::string& peer_frame_id,
                                              const flock::TbmGrid& peer_map, const geometry::Pose2& peer_map_in_this_map,
                                              const flock::CellRegions& conflicts, const FlockMapOwner::Snapshot& own,
                                              FlockMapOwner* owner, const FlockNodeParams& params,
                                              flock_slam::MergeReport* report, flock_slam::FlockExchange* reply);
// The other agent's step: merge an accepted reply.
Answer take_reply(const flock_slam::FlockExchange& reply, FlockMapOwner* owner, const FlockNodeParams& params,
                  const MapMsgLimits& peer_limits);

flock_slam::MergeReport blank_report(const FlockNodeParams& params, const std::string& peer);
// The offer of `session` to `peer`: a snapshot of the owner's map and scan ("no map yet" without one).
flock_slam::FlockExchange make_offer(FlockMapOwner* owner, const FlockNodeParams& params, const std::string& peer,
                                     std::uint32_t session);
// A kAnnounce as a message, stamped with the announcer's latest scan (now without one).
flock_slam::Rendezvous rendezvous_msg(const flock::Action& announce, double stamp_s);
flock_slam::MergeReport abandoned_report(const FlockNodeParams& params, const flock::Action& abandoned);
// The heartbeat: agent, map version, pose (has_map false before the first scan).
flock_slam::Presence presence_msg(FlockMapOwner* owner, const FlockNodeParams& params);
void log_report(const flock_slam::MergeReport& report);  // ROS_INFO a merge, ROS_WARN the rest

// The match figures of `alignment` into `report`.
void fill_report(const flock::Alignment& alignment, flock_slam::MergeReport* report);
// The excluded share of a merge.
double excluded_fraction(const flock::MergeStats& stats);

// Place recognition's messages (FlockExchange PLACE*): a described place
// broadcast, and one decoded (throws std::runtime_error on bad data: a pose
// beyond reach, keypoints and descriptors that do not pair, more keypoints
// than `max_keypoints`).
flock_slam::FlockExchange place_msg(const flock::PlaceDescriptor& place, const std::string& agent);
flock::PlaceDescriptor decode_place(const flock_slam::FlockExchange& msg, std::size_t max_keypoints);
// A verification borne out, from the sender's view (VerifiedPlace), and back.
flock_slam::FlockExchange verified_msg(const flock::VerifiedPlace& v, const std::string& from, const std::string& to);
flock::VerifiedPlace decode_verified(const flock_slam::FlockExchange& msg);

geometry::Pose2 from_pose2d(const geometry_msgs::Pose2D& p);
geometry_msgs::Pose2D to_pose2d(const geometry::Pose2& p);

}  // namespace flock_slam::ros_bridge
