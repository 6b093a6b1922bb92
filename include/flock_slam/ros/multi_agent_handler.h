// The MultiAgentHandler (method.md §4) of one agent, inside its
// flock_slam_node (one per robot, namespaced): it starts a rendezvous when
// told to (the ~meet service, a Rendezvous on /flock/rendezvous), when a peer
// comes near (the agent's `proximity` topic) or when a schedule says so (the
// simulator's rendezvous file, for replays); then the pair exchanges on
// /flock/exchange. The agent with the greater name computes the relative pose on a
// copy of its map while its SLAM goes on, merges the peer's map into its own,
// publishes the tf between the two map frames and replies; the other merges
// the reply. Both publish a MergeReport on /flock/merge_reports and go on
// mapping in the merged map. Decoding, matching and merging run on the
// handler's own thread; an exchange whose peer goes quiet is abandoned after
// protocol.exchange_timeout_s, with a report, and never holds up the others.
// The protocol itself (roles, retries, cooldowns, timeouts, the schedule) is
// flock::Exchange, the one `flock offline` runs: this class is its transport.
#pragma once

#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include <atomic>
#include <condition_variable>
#include <limits>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "flock_slam/FlockExchange.h"
#include "flock_slam/Meet.h"
#include "flock_slam/Presence.h"
#include "flock_slam/MergeReport.h"
#include "flock_slam/Proximity.h"
#include "flock_slam/Rendezvous.h"
#include "flock_slam/flock/exchange.h"
#include "flock_slam/flock/places.h"
#include "flock_slam/flock/rendezvous.h"
#include "flock_slam/ros/flock_messages.h"
#include "flock_slam/ros/map_msg.h"

namespace flock_slam::ros_bridge {

class MultiAgentHandler {
 public:
  MultiAgentHandler(ros::NodeHandle nh, ros::NodeHandle private_nh, FlockNodeParams params, FlockMapOwner* owner,
                    double cell_size_m);
  ~MultiAgentHandler();
  // The agent processed a scan of this stamp (ROS time, s): the schedule's
  // clock, so that a meeting is announced once the map has reached it (as
  // flock offline does), then the protocol's timeouts and retries.
  void scan_processed(double stamp_s);
  // With place recognition on: the agent's map after processing `scan`
  // (msg: as received, mount: the laser in base_link), under the agent's
  // lock. Every places.spacing_m driven it describes the place and sends
  // it to the flock (flock offline: the same PlaceRecognizer).
  void scan_observed(const flock::TbmGrid& map, const geometry::LaserScan& scan,
                     const sensor_msgs::LaserScan::ConstPtr& msg, const geometry::Pose2& mount,
                     const geometry::Pose2& pose);
  bool place_recognition() const { return places_.has_value(); }
  // The agent's map was reset (~reset, under its lock): its places, the
  // requests under way and the merges it knew of belong to the old map.
  void map_reset();

 private:
  void on_rendezvous(const flock_slam::Rendezvous::ConstPtr& msg);
  void on_exchange(const flock_slam::FlockExchange::ConstPtr& msg);
  void on_proximity(const flock_slam::Proximity::ConstPtr& msg);
  bool meet(flock_slam::Meet::Request& request, flock_slam::Meet::Response& response);
  void tick();
  flock::Instant now() const;
  // Performs what the protocol asks for (holds no lock).
  // meeting_stamp_s: of a rendezvous, which the offer's map must have reached.
  void perform(const std::vector<flock::Action>& actions, const flock_slam::FlockExchange::ConstPtr& msg = nullptr,
               double meeting_stamp_s = 0.0);

  void send_offer(const std::string& peer, std::uint32_t session);
  void compute(const flock_slam::FlockExchange::ConstPtr& offer);
  void merge_reply(const flock_slam::FlockExchange::ConstPtr& reply);
  // Ends the session in the protocol; the report gets its exchange time (and a note of a retry).
  void finish(const std::string& peer, flock::Outcome outcome, flock_slam::MergeReport* report);
  flock_slam::MergeReport blank_report(const std::string& peer) const;
  void publish_report(flock_slam::MergeReport report);
  void publish_presence();
  void guarded(const std::string& peer, const std::function<void()>& step);  // a step that throws ends the session
  void post(std::function<void()> job);
  void work();

  ros::NodeHandle nh_, private_nh_;
  FlockNodeParams params_;
  FlockMapOwner* owner_;
  MapMsgLimits peer_limits_;  // what a peer's map must satisfy: our cell size, ~flock/max_peer_map_mb

  ros::Publisher exchange_pub_, rendezvous_pub_, report_pub_, presence_pub_;
  ros::Subscriber exchange_sub_, rendezvous_sub_, proximity_sub_;
  ros::ServiceServer meet_srv_;
  ros::WallTimer timer_, presence_timer_;
  tf2_ros::StaticTransformBroadcaster static_tf_;  // sent from the worker thread only
  // By peer: the tf between the two map frames this agent published at its
  // last merge with it, as computing agent, and last sent (worker thread only).
  std::map<std::string, geometry_msgs::TransformStamped> map_tfs_;
  // The map tfs again where the layers' relations moved (worker thread).
  void refresh_map_tfs();
  std::atomic<bool> refresh_pending_{false};  // one refresh queued at a time

  std::mutex mutex_;  // guards exchange_, holds_, hypotheses_ and ranges_
  flock::Exchange exchange_;
  // By peer, while an exchange step with it runs (from the offer sent, or the
  // offer taken, to the merge): the map's stamp then and the wall time the
  // hold ends at the latest (protocol.hold_max_s: a silent peer stalls nothing longer).
  std::map<std::string, std::pair<double, double>> holds_;
  std::map<std::string, flock::PeerHypotheses> hypotheses_;  // by peer, as its computing agent (under mutex_)
  // By peer: its proximity readings with a distance of the last few seconds, in stamp order (under mutex_).
  std::map<std::string, std::vector<RangeReading>> ranges_;
  // Holds the owner's scans after the earliest live stamp of holds_ (holds mutex_); NaN ends `peer`'s.
  void hold(const std::string& peer, double stamp_s);
  std::atomic<double> scan_stamp_s_{std::numeric_limits<double>::quiet_NaN()};  // of the latest processed scan

  // ---- place recognition (flock::PlaceRecognizer; FlockExchange PLACE*) ----
  void on_place_message(const flock_slam::FlockExchange::ConstPtr& msg);
  void place_step();  // worker: comparisons, then a verification's request when the budget allows
  void answer_place_request(const flock_slam::FlockExchange::ConstPtr& msg);  // worker
  void verify_place(const flock_slam::FlockExchange::ConstPtr& offer);         // worker
  void merge_place_reply(const flock_slam::FlockExchange::ConstPtr& reply);    // worker
  bool merged_with(const std::string& peer) const;  // holds places_mutex_
  std::mutex places_mutex_;  // guards what follows
  std::optional<flock::PlaceRecognizer> places_;
  struct OwnPlaceScan {
    sensor_msgs::LaserScan::ConstPtr msg;
    geometry::Pose2 mount;
  };
  std::vector<OwnPlaceScan> place_scans_;  // by own place id
  struct Request {
    flock::PlaceRecognizer::Candidate candidate;
    double sent_wall_s = 0.0;
  };
  std::map<std::uint32_t, Request> place_requests_;  // by session, until the peer's offer comes (or timeout)
  std::uint32_t place_session_ = 0;
  std::set<std::string> merged_peers_;  // by a meeting or a place: no more place comparisons with them
  std::set<std::string> place_peers_;   // agents whose places it heard: its own go out while one is not merged
  std::atomic<bool> place_step_pending_{false};

  std::mutex jobs_mutex_;
  std::condition_variable jobs_cv_;
  std::deque<std::function<void()>> jobs_;
  bool stopping_ = false;
  std::thread worker_;
};

}  // namespace flock_slam::ros_bridge
