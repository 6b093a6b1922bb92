// flock_slam_node's body: feeds the scans of one robot (with odometry from
// tf) to the core's per-agent loop and publishes what a ROS user expects -
// a latched nav_msgs/OccupancyGrid map, tf map → odom (REP-105), the pose
// and the path - with services to save and reset the map. Scans are queued
// for a worker thread, each waits (in ROS time) for the odometry that
// brackets its stamp, as the offline reader interpolates it; when the worker
// falls behind, the queue is thinned where scans lie closest together, and
// every scan not processed is counted by reason on ~statistics. With ~agent_id set, the node is one agent of a flock: its
// MultiAgentHandler (ros/multi_agent_handler.h) exchanges with the others
// and merges their maps into this one.
#pragma once

#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/OccupancyGrid.h>
#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>

#include <condition_variable>
#include <limits>
#include <deque>
#include <memory>
#include <mutex>
#include <map>
#include <optional>
#include <set>
#include <thread>

#include "flock_slam/SaveMap.h"
#include "flock_slam/flock/peer_layers.h"
#include "flock_slam/ros/multi_agent_handler.h"
#include "flock_slam/slam/resume_state.h"
#include "flock_slam/slam/agent.h"

namespace flock_slam::ros_bridge {

struct SlamNodeParams {
  std::string config_file;  // the core's YAML (config/slam.yaml)
  std::string scan_topic = "scan";
  std::string map_frame = "map";
  std::string odom_frame = "odom";
  std::string base_frame = "base_link";
  double map_publish_period_s = 2.0;  // the map and the path (the pose goes out per scan)
  // A scan waits for odometry at its stamp until the clock (bag time under
  // use_sim_time) is odometry_wait_s past it; past that the scan is placed
  // by the scan alone, and so are the next ones until odometry flows again.
  double odometry_wait_s = 5.0;
  double transform_timeout_s = 1.0;   // wall time a wait lasts while the clock stands still (a bag paused or ended)
  double tf_publish_period_s = 0.05;  // map → odom is re-sent this often between scans
  int queue_size = 100;               // scans waiting for the worker; beyond, the queue is thinned
  std::string save_prefix_on_shutdown;  // when set, the map is saved there on exit
  int seed = -1;                        // >= 0 overrides the config's seed
  // Persistence: <autosave_prefix>.tbm and .resume.yaml, written atomically
  // every autosave_period_s (wall time) when the map changed, and on exit.
  std::string autosave_prefix;
  double autosave_period_s = 10.0;
  bool resume = false;   // start from <autosave_prefix> when it is there
  std::string load_map;  // start from this prefix (.tbm, + .resume.yaml if present); must exist
};

// The resume state is the core's (slam/resume_state.h).
using slam::ResumeState;
using slam::read_resume_state;
using slam::write_resume_state;

// Reads ~parameters; throws std::runtime_error on a bad value.
SlamNodeParams read_params(const ros::NodeHandle& private_nh);

class SlamNode : public FlockMapOwner {
 public:
  SlamNode(ros::NodeHandle nh, ros::NodeHandle private_nh);
  ~SlamNode() override;

  bool snapshot(Snapshot* out, const std::string& peer) override;
  bool state(geometry::Pose2* pose, std::uint32_t* map_version) override;
  flock::MergeStats merge_peer(const std::string& peer, const flock::TbmGrid& map,
                               const geometry::Pose2& peer_map_in_this_map, const flock::CellRegions& conflicts_in_this,
                               const flock::CellRegions& conflicts_in_peer) override;
  void hold_scans_after(double stamp_s, double max_s) override;
  bool layer_relation(const std::string& peer, geometry::Pose2* peer_map_in_this_map) override;
  bool optimised_pose(geometry::StampNs stamp, geometry::Pose2* pose) override;

  std::size_t dropped() const { return dropped_; }
  // "N scans received: P processed (Q without odometry), D dropped ..., S skipped (...)".
  std::string summary_line();

 private:
  void on_scan(const sensor_msgs::LaserScan::ConstPtr& msg);
  void work();
  void process(const sensor_msgs::LaserScan::ConstPtr& scan_msg);
  enum class OdometryWait { kReady, kGap, kTooOld, kStopped };
  OdometryWait wait_for_odometry(const ros::Time& stamp, std::string* error);
  // base → the scan's frame, looked up (and kept) per frame; nullptr when tf has none.
  const geometry::Pose2* mount_for(const std::string& frame, std::string* error);
  void skip(const std::string& reason);
  void publish_statistics();
  void send_map_to_odom(geometry_msgs::TransformStamped t, bool from_scan);
  void publish_map(const ros::TimerEvent&);
  void publish_tf(const ros::TimerEvent&);
  bool save_map(flock_slam::SaveMap::Request& request, flock_slam::SaveMap::Response& response);
  bool reset(std_srvs::Trigger::Request& request, std_srvs::Trigger::Response& response);
  void save(const std::string& prefix);
  // Writes <autosave_prefix>.tbm + .resume.yaml when the map changed since
  // the last time (or always with force) and announces it on ~saved.
  void autosave(bool force);
  void load(const std::string& prefix, bool must_exist);

  ros::NodeHandle nh_, private_nh_;
  SlamNodeParams params_;
  std::unique_ptr<slam::Agent> agent_;
  mutable std::mutex agent_mutex_;  // the agent: worker vs timers and services

  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  ros::Subscriber scan_sub_;
  ros::Publisher map_pub_, metadata_pub_, pose_pub_, path_pub_;
  ros::ServiceServer save_srv_, reset_srv_;
  ros::Timer map_timer_, tf_timer_;
  ros::WallTimer autosave_timer_;
  ros::Publisher saved_pub_, statistics_pub_;
  std::mutex save_mutex_;  // autosave(): the two below and the files
  std::uint32_t saved_version_ = 0;
  bool saved_once_ = false;
  nav_msgs::Path path_;
  geometry_msgs::TransformStamped last_map_to_odom_;
  bool have_map_to_odom_ = false;
  bool map_dirty_ = false;
  bool path_dirty_ = false;

  std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  // The flock's hold (under queue_mutex_): scans stamped after hold_after_s_
  // wait until hold_until_ (wall) or the release; NaN: none.
  double hold_after_s_ = std::numeric_limits<double>::quiet_NaN();
  ros::WallTime hold_until_;
  bool held(double stamp_s) const;
  std::deque<sensor_msgs::LaserScan::ConstPtr> queue_;
  bool stopping_ = false;
  std::size_t received_ = 0, dropped_ = 0;
  ros::Time last_taken_stamp_;  // the newest scan the worker took: the thinning's left neighbour
  // The worker's counts (read under queue_mutex_ too, by the statistics).
  std::size_t processed_ = 0, without_odometry_ = 0;
  std::map<std::string, std::size_t> skipped_;
  geometry::ScanDefectLog refused_;
  bool statistics_dirty_ = true;
  std::mutex statistics_mutex_;  // publish_statistics(): the worker vs the map timer
  ros::Time last_stamp_;         // the worker's last scan: time going backwards resets the two below
  ros::WallTime statistics_due_;  // the worker's next publication of ~statistics while busy
  // An odometry gap past odometry_wait_s: the newest odometry stamp then. No
  // scan waits again until odometry newer than it is in.
  std::optional<ros::Time> odometry_lost_at_;
  bool odometry_gap_said_ = false;  // the gap's warning is out (once per gap)
  std::thread worker_;
  std::map<std::string, std::optional<geometry::Pose2>> mounts_;  // base → laser, per frame_id
  std::mutex tf_mutex_;                                          // map → odom stamps sent: timer vs worker
  std::set<ros::Time> sent_stamps_;                              // the last few, so none is sent twice
  sensor_msgs::LaserScan::ConstPtr last_scan_;  // the latest processed, with the pose after it
  geometry::Pose2 last_pose_;
  geometry::Pose2 last_mount_;  // the laser's mount for last_scan_
  std::unique_ptr<flock::RecentScans> recent_;  // with ~agent_id: the last scans, for the flock's offers
  flock::MergeConfig merge_config_;
  std::unique_ptr<flock::PeerLayers> layers_;  // with ~agent_id: the peers' maps merged (under agent_mutex_)
  std::uint32_t map_version_ = 0;  // grows with every map change
  std::unique_ptr<MultiAgentHandler> flock_;  // with ~agent_id; stopped before the agent goes
};

}  // namespace flock_slam::ros_bridge
