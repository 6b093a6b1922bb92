#include "flock_slam/ros/slam_node.h"

#include <algorithm>
#include <utility>

#include <nav_msgs/MapMetaData.h>
#include <tf2/exceptions.h>

#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <vector>
#include <stdexcept>

#include "flock_slam/MapSaved.h"
#include "flock_slam/NodeStatistics.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/ros/conversions.h"
#include "flock_slam/ros/node_main.h"
#include "flock_slam/ros/param_reader.h"
#include "flock_slam/slam/config.h"

namespace flock_slam::ros_bridge {
namespace {

geometry_msgs::TransformStamped stamped(const geometry::Pose2& pose, const std::string& parent,
                                        const std::string& child, const ros::Time& stamp) {
  geometry_msgs::TransformStamped t;
  t.header.stamp = stamp;
  t.header.frame_id = parent;
  t.child_frame_id = child;
  t.transform = to_transform(pose);
  return t;
}

}  // namespace

SlamNodeParams read_params(const ros::NodeHandle& pnh) {
  SlamNodeParams p;
  ParamReader r(pnh);
  r.param("config_file", &p.config_file);
  r.param("scan_topic", &p.scan_topic);
  r.param("map_frame", &p.map_frame);
  r.param("odom_frame", &p.odom_frame);
  r.param("base_frame", &p.base_frame);
  r.param("map_publish_period_s", &p.map_publish_period_s);
  r.param("odometry_wait_s", &p.odometry_wait_s);
  r.param("transform_timeout_s", &p.transform_timeout_s);
  r.param("tf_publish_period_s", &p.tf_publish_period_s);
  r.param("queue_size", &p.queue_size);
  r.param("save_prefix_on_shutdown", &p.save_prefix_on_shutdown);
  r.param("autosave_prefix", &p.autosave_prefix);
  r.param("autosave_period_s", &p.autosave_period_s);
  r.param("resume", &p.resume);
  r.param("load_map", &p.load_map);
  r.param("seed", &p.seed);
  r.also({"agent_id", "flock_config", "flock"});  // read_flock_params
  r.refuse_unknown();
  const auto positive = [](double value, const char* key) {
    if (!(value > 0.0) || !std::isfinite(value)) {
      throw std::runtime_error(std::string("~") + key + " is " + std::to_string(value) + ", must be positive");
    }
  };
  positive(p.autosave_period_s, "autosave_period_s");
  positive(p.map_publish_period_s, "map_publish_period_s");
  positive(p.tf_publish_period_s, "tf_publish_period_s");
  if (p.resume && p.autosave_prefix.empty()) throw std::runtime_error("~resume needs ~autosave_prefix");
  if (p.resume && !p.load_map.empty()) throw std::runtime_error("~resume and ~load_map are exclusive: give one");
  if (!(p.odometry_wait_s >= 0.0)) {
    throw std::runtime_error("~odometry_wait_s is " + std::to_string(p.odometry_wait_s) + ", must be >= 0");
  }
  if (!(p.transform_timeout_s >= 0.0)) {
    throw std::runtime_error("~transform_timeout_s is " + std::to_string(p.transform_timeout_s) + ", must be >= 0");
  }
  if (p.queue_size < 1) throw std::runtime_error("~queue_size is " + std::to_string(p.queue_size) + ", must be >= 1");
  if (p.map_frame.empty() || p.odom_frame.empty() || p.base_frame.empty()) {
    throw std::runtime_error("~map_frame, ~odom_frame and ~base_frame must not be empty");
  }
  return p;
}

namespace {

// The directory a file prefix (e.g. /tmp/maps/office) lives in, made when
// missing; throws naming `what` when it cannot be.
void make_parent_directory(const std::string& prefix, const std::string& what) {
  const std::filesystem::path dir = std::filesystem::path(prefix).parent_path();
  std::error_code error;
  if (!dir.empty()) std::filesystem::create_directories(dir, error);
  if (error) throw std::runtime_error(what + ": cannot create " + dir.string() + ": " + error.message());
}

}  // namespace

SlamNode::SlamNode(ros::NodeHandle nh, ros::NodeHandle private_nh)
    : nh_(nh), private_nh_(private_nh), params_(read_params(private_nh)), tf_listener_(tf_buffer_) {
  slam::SlamConfig config = params_.config_file.empty() ? slam::SlamConfig() : slam::load_slam_config(params_.config_file);
  if (params_.seed >= 0) config.seed = static_cast<std::uint64_t>(params_.seed);
  agent_ = slam::make_agent(config);
  if (!params_.load_map.empty()) load(params_.load_map, true);
  if (params_.resume) load(params_.autosave_prefix, false);
  FlockNodeParams flock_params = read_flock_params(private_nh_, params_.map_frame);
  if (!flock_params.agent_id.empty()) {
    if (!agent_->has_tbm_map()) throw std::runtime_error("~agent_id is set: the flock needs cell_model: tbm");
    recent_ = std::make_unique<flock::RecentScans>(flock_params.flock.relative_pose);
    merge_config_ = flock_params.flock.merge;
    layers_ = std::make_unique<flock::PeerLayers>(merge_config_);
    flock_ = std::make_unique<MultiAgentHandler>(nh_, private_nh_, flock_params, this, config.cell_size_m);
  }
  map_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("map", 1, true);
  metadata_pub_ = nh_.advertise<nav_msgs::MapMetaData>("map_metadata", 1, true);
  pose_pub_ = private_nh_.advertise<geometry_msgs::PoseStamped>("pose", 10);
  path_pub_ = private_nh_.advertise<nav_msgs::Path>("path", 1, true);
  statistics_pub_ = private_nh_.advertise<flock_slam::NodeStatistics>("statistics", 1, true);
  save_srv_ = private_nh_.advertiseService("save_map", &SlamNode::save_map, this);
  reset_srv_ = private_nh_.advertiseService("reset", &SlamNode::reset, this);
  path_.header.frame_id = params_.map_frame;
  // roscpp's own queue never drops: the node's queue decides what goes.
  scan_sub_ = nh_.subscribe(params_.scan_topic, 0, &SlamNode::on_scan, this);
  map_timer_ = nh_.createTimer(ros::Duration(params_.map_publish_period_s), &SlamNode::publish_map, this);
  tf_timer_ = nh_.createTimer(ros::Duration(params_.tf_publish_period_s), &SlamNode::publish_tf, this);
  if (!params_.autosave_prefix.empty()) {
    make_parent_directory(params_.autosave_prefix, "~autosave_prefix");
    saved_pub_ = private_nh_.advertise<flock_slam::MapSaved>("saved", 5, true);
    autosave_timer_ = nh_.createWallTimer(ros::WallDuration(params_.autosave_period_s),
                                          [this](const ros::WallTimerEvent&) { autosave(false); });
  }
  // Last: a joinable thread destroyed by an exception above would abort.
  worker_ = std::thread(&SlamNode::work, this);
  ROS_INFO("flock_slam: %s cells of %.3f m, scans on %s, frames %s -> %s -> %s, config %s", config.cell_model.c_str(),
           config.cell_size_m, scan_sub_.getTopic().c_str(), params_.map_frame.c_str(), params_.odom_frame.c_str(),
           params_.base_frame.c_str(), params_.config_file.empty() ? "(built-in defaults)" : params_.config_file.c_str());
}

SlamNode::~SlamNode() {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    stopping_ = true;
  }
  queue_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
  flock_.reset();  // after the worker, which tells it of each scan
  if (!params_.autosave_prefix.empty()) {
    autosave_timer_.stop();
    autosave(false);
  }
  if (!params_.save_prefix_on_shutdown.empty()) {
    try {
      save(params_.save_prefix_on_shutdown);
    } catch (const std::exception& error) {
      ROS_ERROR("flock_slam: could not save the map on shutdown: %s", error.what());
    }
  }
  publish_statistics();
  say_at_exit("flock_slam_node", summary_line());
}

std::string SlamNode::summary_line() {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  std::string text = std::to_string(received_) + " scans received: " + std::to_string(processed_) + " processed";
  if (without_odometry_ > 0) text += " (" + std::to_string(without_odometry_) + " without odometry)";
  text += ", " + std::to_string(dropped_) + " dropped because processing fell behind";
  std::size_t skipped = 0;
  std::string reasons;
  for (const auto& [reason, count] : skipped_) {
    skipped += count;
    reasons += (reasons.empty() ? "" : ", ") + std::to_string(count) + " " + reason;
  }
  text += ", " + std::to_string(skipped) + " skipped" + (reasons.empty() ? "" : " (" + reasons + ")");
  if (!queue_.empty()) text += ", " + std::to_string(queue_.size()) + " still queued at exit";
  return text;
}

void SlamNode::skip(const std::string& reason) {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  ++skipped_[reason];
  statistics_dirty_ = true;
}

void SlamNode::publish_statistics() {
  // One publisher at a time, copy and publish together: the worker and the
  // map timer both publish, and an older copy must not go out (and stay
  // latched) after a newer one.
  std::lock_guard<std::mutex> publishing(statistics_mutex_);
  flock_slam::NodeStatistics msg;
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    if (!statistics_dirty_) return;
    statistics_dirty_ = false;
    msg.received = received_;
    msg.processed = processed_;
    msg.processed_without_odometry = without_odometry_;
    msg.dropped_behind = dropped_;
    for (const auto& [reason, count] : skipped_) {
      msg.skipped_reasons.push_back(reason);
      msg.skipped_counts.push_back(count);
    }
  }
  msg.header.stamp = ros::Time::now();
  statistics_pub_.publish(msg);
}

void SlamNode::on_scan(const sensor_msgs::LaserScan::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  ++received_;
  statistics_dirty_ = true;
  queue_.push_back(msg);
  if (static_cast<int>(queue_.size()) > params_.queue_size) {
    // Behind: drop the scan whose neighbours lie closest in time, so what is
    // lost is a scan the next one nearly repeats (the correlation filter's
    // and the matcher's easy case) - never the newest, and never a scan at
    // the end of a pause (an odometry or sensor gap), which re-anchors.
    std::size_t drop = 0;
    double best_gap = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i + 1 < queue_.size(); ++i) {
      const ros::Time before = i == 0 ? last_taken_stamp_ : queue_[i - 1]->header.stamp;
      if (before.isZero()) continue;
      const double gap = (queue_[i + 1]->header.stamp - before).toSec();
      if (gap < best_gap) best_gap = gap, drop = i;
    }
    queue_.erase(queue_.begin() + static_cast<std::ptrdiff_t>(drop));
    ++dropped_;
    ROS_WARN_THROTTLE(5.0, "flock_slam: processing fell behind the scans: %zu dropped so far (queue of %d)", dropped_,
                      params_.queue_size);
  }
  queue_cv_.notify_one();
}

void SlamNode::work() {
  while (true) {
    sensor_msgs::LaserScan::ConstPtr msg;
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      // Idle for half a second with counts not yet out (the end of a bag,
      // whose clock no longer drives the map timer): they go out now.
      // A scan after the stamp the flock holds at waits (a meeting is atomic
      // for this agent's map, as offline); the hold ends with the exchange or
      // after protocol.hold_max_s.
      const auto ready = [this] {
        return stopping_ || (!queue_.empty() && !held(queue_.front()->header.stamp.toSec()));
      };
      while (!queue_cv_.wait_for(lock, std::chrono::milliseconds(queue_.empty() ? 500 : 10), ready)) {
        if (!statistics_dirty_ || !queue_.empty()) continue;
        lock.unlock();
        publish_statistics();
        lock.lock();
      }
      if (stopping_) return;
      msg = queue_.front();
      queue_.pop_front();
      last_taken_stamp_ = msg->header.stamp;
    }
    try {
      process(msg);
    } catch (const std::exception& error) {
      skip("error");
      ROS_ERROR_THROTTLE(1.0, "flock_slam: scan at %.3f not processed: %s", msg->header.stamp.toSec(), error.what());
    }
    // ~statistics from here too, at most once a second of wall time: the map
    // timer runs on ROS time, which stops with a bag.
    if (ros::WallTime::now() > statistics_due_) {
      statistics_due_ = ros::WallTime::now() + ros::WallDuration(1.0);
      publish_statistics();
    }
  }
}

// Waits until tf can interpolate odometry at the stamp - the offline
// reader's interpolation between the odometry that brackets the scan. The
// wait is bounded in ROS time (bag time under use_sim_time: a gap of 3 s in
// the log is 3 s of the bag's clock at any replay rate) by odometry_wait_s,
// and in wall time by transform_timeout_s while the clock stands still (a
// bag paused or ended: the last scans would otherwise wait for ever).
SlamNode::OdometryWait SlamNode::wait_for_odometry(const ros::Time& stamp, std::string* error) {
  const std::string& odom = params_.odom_frame;
  const std::string& base = params_.base_frame;
  const auto newest = [&]() -> ros::Time {
    try {
      return tf_buffer_.lookupTransform(odom, base, ros::Time(0)).header.stamp;
    } catch (const tf2::TransformException&) {
      return ros::Time();
    }
  };
  if (odometry_lost_at_) {
    // Odometry stopped past the horizon: no scan waits until newer odometry is in.
    if (tf_buffer_.canTransform(odom, base, stamp, error)) return OdometryWait::kReady;
    if (newest() == *odometry_lost_at_) return OdometryWait::kGap;
    odometry_lost_at_.reset();
  }
  ros::Time clock = ros::Time::now();
  ros::WallTime clock_moved = ros::WallTime::now();
  const ros::Duration horizon(params_.odometry_wait_s);
  while (!tf_buffer_.canTransform(odom, base, stamp, error)) {
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      if (stopping_) return OdometryWait::kStopped;
    }
    if (!ros::ok()) return OdometryWait::kStopped;
    // Odometry newer than the stamp is in and still cannot serve it: the
    // stamp is older than tf keeps (checked again: the newer data may have
    // come in between the two calls).
    const ros::Time latest = newest();
    if (!latest.isZero() && latest > stamp && !tf_buffer_.canTransform(odom, base, stamp, error)) {
      return OdometryWait::kTooOld;
    }
    const ros::Time now = ros::Time::now();
    if (now != clock) clock = now, clock_moved = ros::WallTime::now();
    if (now > stamp + horizon || (ros::WallTime::now() - clock_moved).toSec() > params_.transform_timeout_s) {
      odometry_lost_at_ = latest;
      return OdometryWait::kGap;
    }
    ros::WallDuration(0.002).sleep();
  }
  return OdometryWait::kReady;
}

const geometry::Pose2* SlamNode::mount_for(const std::string& frame, std::string* error) {
  const auto known = mounts_.find(frame);
  if (known != mounts_.end() && known->second) return &*known->second;
  // A frame seen for the first time: looked up (tf's static data is in at
  // once, or within a moment after start-up).
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(params_.transform_timeout_s);
  while (!tf_buffer_.canTransform(params_.base_frame, frame, ros::Time(0), error)) {
    if (!ros::ok() || ros::WallTime::now() >= deadline) return nullptr;
    ros::WallDuration(0.005).sleep();
  }
  const geometry::Pose2 mount =
      to_pose2(tf_buffer_.lookupTransform(params_.base_frame, frame, ros::Time(0)).transform);
  if (!mounts_.empty()) ROS_INFO("flock_slam: scans now in frame '%s' (its mount is looked up)", frame.c_str());
  return &*(mounts_[frame] = mount);
}

void SlamNode::process(const sensor_msgs::LaserScan::ConstPtr& scan_msg) {
  const sensor_msgs::LaserScan& msg = *scan_msg;
  if (msg.header.stamp < last_stamp_) {
    // A bag played again (or a clock that jumped back): what was kept about
    // the past - an odometry gap, the map -> odom stamps sent - is of another
    // time line. (The core refuses the scan until ~reset.)
    odometry_lost_at_.reset();
    odometry_gap_said_ = false;
    std::lock_guard<std::mutex> lock(tf_mutex_);
    sent_stamps_.clear();
  }
  last_stamp_ = msg.header.stamp;
  // The one layout check every entry point makes (the bag reader's too).
  std::string why;
  const geometry::ScanDefect defect = check_scan(msg, &why);
  if (defect != geometry::ScanDefect::kNone) {
    skip(geometry::to_string(defect));
    ROS_WARN_THROTTLE(2.0, "flock_slam: scan at %.3f skipped (%s): %s", msg.header.stamp.toSec(),
                      geometry::to_string(defect), why.c_str());
    return;
  }
  const geometry::Pose2* mount = mount_for(msg.header.frame_id, &why);
  if (!mount) {
    skip(geometry::to_string(geometry::ScanDefect::kUnknownFrame));
    ROS_WARN_THROTTLE(2.0, "flock_slam: no transform from '%s' to the scan's frame '%s' (%s): scan skipped",
                      params_.base_frame.c_str(), msg.header.frame_id.c_str(), why.c_str());
    return;
  }
  std::optional<geometry::Pose2> odom;
  if (agent_->config().use_odometry) {
    std::string error;
    switch (wait_for_odometry(msg.header.stamp, &error)) {
      case OdometryWait::kReady:
        odom = to_pose2(tf_buffer_.lookupTransform(params_.odom_frame, params_.base_frame, msg.header.stamp).transform);
        break;
      case OdometryWait::kStopped:
        skip("node_stopping");
        return;
      case OdometryWait::kTooOld:
        skip("odometry_too_old");
        ROS_WARN_THROTTLE(2.0, "flock_slam: the scan at %.3f is older than the odometry tf keeps (%s): scan skipped",
                          msg.header.stamp.toSec(), error.c_str());
        return;
      case OdometryWait::kGap: {
        if (!odometry_gap_said_) {
          ROS_WARN("flock_slam: no odometry %s -> %s at the scan's stamp %.3f within odometry_wait_s (%.1f s) (%s): "
                   "going on from the scans alone until odometry is back",
                   params_.odom_frame.c_str(), params_.base_frame.c_str(), msg.header.stamp.toSec(),
                   params_.odometry_wait_s, error.c_str());
        }
        odometry_gap_said_ = true;
        break;
      }
    }
    if (odom && odometry_gap_said_) {
      odometry_gap_said_ = false;
      ROS_INFO("flock_slam: odometry is back at %.3f", msg.header.stamp.toSec());
    }
  }
  const geometry::LaserScan scan = from_msg(msg, *mount);  // cannot throw: checked above
  slam::StepResult step;
  geometry::Pose2 map_to_odom;
  {
    std::lock_guard<std::mutex> lock(agent_mutex_);
    step = agent_->process(scan, odom);
    map_to_odom = agent_->map_to_odom();
    if (layers_) layers_->observe(scan, step);  // the layers' relations refined from this scan (as flock offline)
    if (step.map_updated) map_dirty_ = true, ++map_version_;
    // Place recognition describes the map after this scan (as flock offline).
    if (flock_ && flock_->place_recognition() && step.status != slam::StepStatus::kSkipped) {
      if (const flock::TbmGrid* map = std::as_const(*agent_).tbm_map()) {
        flock_->scan_observed(*map, scan, scan_msg, *mount, step.pose);
      }
    }
  }
  if (step.loop_closed) {
    ROS_INFO("flock_slam: scan at %.3f: %s", msg.header.stamp.toSec(), step.reason.c_str());
  } else if (!step.reason.empty() && step.status != slam::StepStatus::kFiltered) {
    ROS_WARN_THROTTLE(1.0, "flock_slam: scan at %.3f: %s", msg.header.stamp.toSec(), step.reason.c_str());
  }
  if (!step.note.empty()) ROS_DEBUG("flock_slam: scan at %.3f: %s", msg.header.stamp.toSec(), step.note.c_str());
  if (!step.loop_closed && !step.loop_match.empty()) {
    ROS_DEBUG("flock_slam: scan at %.3f: %s", msg.header.stamp.toSec(), step.loop_match.c_str());
  }
  if (step.status == slam::StepStatus::kSkipped) {
    skip("slam_skipped");
    return;
  }
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    ++processed_;
    if (agent_->config().use_odometry && !odom) ++without_odometry_;
    statistics_dirty_ = true;
  }
  const geometry_msgs::TransformStamped t =
      stamped(map_to_odom, params_.map_frame, params_.odom_frame, msg.header.stamp);
  geometry_msgs::PoseStamped pose;
  pose.header.stamp = msg.header.stamp;
  pose.header.frame_id = params_.map_frame;
  pose.pose = to_pose_msg(step.pose);
  {
    std::lock_guard<std::mutex> lock(agent_mutex_);
    last_map_to_odom_ = t;
    have_map_to_odom_ = true;
    last_scan_ = scan_msg;  // shared, not copied: the flock's offers read it
    last_pose_ = step.pose;
    if (recent_) recent_->add(scan, step.pose, step.loop_closed);  // what the offers carry of the last scans
    last_mount_ = *mount;
    path_.header.stamp = msg.header.stamp;
    if (step.loop_closed) {
      // The loop closure moved every pose so far: ~path (and the saved .tum) follow.
      path_.poses.clear();
      for (const slam::TimedPose& p : agent_->optimized_trajectory()) {
        geometry_msgs::PoseStamped optimised;
        optimised.header.stamp = to_ros_time(p.stamp_ns);
        optimised.header.frame_id = params_.map_frame;
        optimised.pose = to_pose_msg(p.pose);
        path_.poses.push_back(optimised);
      }
    } else {
      path_.poses.push_back(pose);
    }
    path_dirty_ = true;
  }
  send_map_to_odom(t, true);
  pose_pub_.publish(pose);
  // The flock's schedule runs on the stamps of processed scans, as offline.
  if (flock_) flock_->scan_processed(msg.header.stamp.toSec());
}

// tf2 (and rviz) warn of TF_REPEATED_DATA when one stamp comes twice: the
// timer re-sends at "now", which under a bag's clock can equal a scan's
// stamp. A stamp already sent is not sent again: the timer skips it, a
// scan's correction goes out a nanosecond later.
void SlamNode::send_map_to_odom(geometry_msgs::TransformStamped t, bool from_scan) {
  std::lock_guard<std::mutex> lock(tf_mutex_);
  while (sent_stamps_.count(t.header.stamp)) {
    if (!from_scan) return;
    t.header.stamp += ros::Duration(0, 1);
  }
  sent_stamps_.insert(t.header.stamp);
  // The last 30 s are enough: older stamps are behind tf's own buffer.
  while (!sent_stamps_.empty() && *sent_stamps_.begin() + ros::Duration(30.0) < *sent_stamps_.rbegin()) {
    sent_stamps_.erase(sent_stamps_.begin());
  }
  tf_broadcaster_.sendTransform(t);
}

bool SlamNode::held(double stamp_s) const {
  return std::isfinite(hold_after_s_) && stamp_s > hold_after_s_ + flock::kStampTolerance_s && ros::WallTime::now() < hold_until_;
}

void SlamNode::hold_scans_after(double stamp_s, double max_s) {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    hold_after_s_ = stamp_s;
    hold_until_ = ros::WallTime::now() + ros::WallDuration(std::isfinite(stamp_s) ? max_s : 0.0);
  }
  queue_cv_.notify_all();
}

bool SlamNode::snapshot(Snapshot* out, const std::string& peer) {
  std::lock_guard<std::mutex> lock(agent_mutex_);
  const flock::TbmGrid* map = std::as_const(*agent_).tbm_map();
  if (!last_scan_ || !map || map->bounds().empty()) return false;
  out->map.emplace(flock::copy_map(*map));
  if (layers_ && layers_->sends_own_map()) out->sent.emplace(layers_->offer_for(peer));
  out->scan_msg = *last_scan_;
  out->mount = last_mount_;
  out->pose = last_pose_;
  out->recent = recent_ ? recent_->view(last_pose_) : std::vector<geometry::Point2>();
  out->map_version = map_version_;
  return true;
}

bool SlamNode::state(geometry::Pose2* pose, std::uint32_t* map_version) {
  std::lock_guard<std::mutex> lock(agent_mutex_);
  *pose = agent_->pose();
  *map_version = map_version_;
  // Its own map: asking the composed one would compose it (an agent that
  // tracks its own map composes when the composed map is read), once a second.
  const flock::TbmGrid* map = agent_->own_tbm_map();
  return map && !map->bounds().empty();
}

flock::MergeStats SlamNode::merge_peer(const std::string& peer, const flock::TbmGrid& map,
                                       const geometry::Pose2& peer_map_in_this_map,
                                       const flock::CellRegions& conflicts_in_this,
                                       const flock::CellRegions& conflicts_in_peer) {
  flock::MergeStats stats;
  {
    std::lock_guard<std::mutex> lock(agent_mutex_);
    if (!layers_) layers_ = std::make_unique<flock::PeerLayers>(merge_config_);
    stats = layers_->merge_into(agent_.get(), peer, flock::copy_map(map), peer_map_in_this_map, conflicts_in_this,
                                conflicts_in_peer);
    map_dirty_ = true;
    ++map_version_;
  }
  // A merge is the biggest change a map sees: on disk at once.
  if (!params_.autosave_prefix.empty()) autosave(false);
  return stats;
}

bool SlamNode::layer_relation(const std::string& peer, geometry::Pose2* peer_map_in_this_map) {
  std::lock_guard<std::mutex> lock(agent_mutex_);
  const flock::PeerLayer* layer = layers_ ? layers_->find(peer) : nullptr;
  if (!layer) return false;
  *peer_map_in_this_map = layer->peer_map_in_this_map;
  return true;
}

bool SlamNode::optimised_pose(geometry::StampNs stamp, geometry::Pose2* pose) {
  std::lock_guard<std::mutex> lock(agent_mutex_);
  const std::vector<slam::TimedPose> t = agent_->optimized_trajectory();
  const auto at = std::lower_bound(t.begin(), t.end(), stamp,
                                   [](const slam::TimedPose& x, geometry::StampNs s) { return x.stamp_ns < s; });
  if (at == t.end() || at->stamp_ns != stamp) return false;
  *pose = at->pose;
  return true;
}

void SlamNode::publish_tf(const ros::TimerEvent&) {
  geometry_msgs::TransformStamped t;
  {
    std::lock_guard<std::mutex> lock(agent_mutex_);
    if (!have_map_to_odom_) return;
    t = last_map_to_odom_;
  }
  // Between scans the last correction holds; re-sent with the current time
  // so that lookups at "now" succeed.
  const ros::Time now = ros::Time::now();
  if (now > t.header.stamp) {
    t.header.stamp = now;
    send_map_to_odom(t, false);
  }
}

void SlamNode::publish_map(const ros::TimerEvent&) {
  publish_statistics();
  nav_msgs::OccupancyGrid grid;
  {
    std::lock_guard<std::mutex> lock(agent_mutex_);
    // The path grows with every scan: sent with the map, not per scan (the
    // pose topic is per scan).
    if (path_dirty_) {
      path_pub_.publish(path_);
      path_dirty_ = false;
    }
    if (!map_dirty_) return;
    map_dirty_ = false;
    int width = 0, height = 0;
    double origin_x = 0.0, origin_y = 0.0;
    agent_->occupancy_grid(&grid.data, &width, &height, &origin_x, &origin_y);
    grid.info.width = static_cast<std::uint32_t>(width);
    grid.info.height = static_cast<std::uint32_t>(height);
    grid.info.resolution = static_cast<float>(agent_->config().cell_size_m);
    grid.info.origin.position.x = origin_x;
    grid.info.origin.position.y = origin_y;
    grid.info.origin.orientation.w = 1.0;
  }
  grid.header.frame_id = params_.map_frame;
  grid.header.stamp = ros::Time::now();
  grid.info.map_load_time = grid.header.stamp;
  map_pub_.publish(grid);
  metadata_pub_.publish(grid.info);
}

void SlamNode::save(const std::string& prefix) {
  make_parent_directory(prefix, "save");
  std::lock_guard<std::mutex> lock(agent_mutex_);
  io::write_map_image(prefix + ".yaml", prefix + ".pgm", agent_->occupancy_image());
  agent_->save_map(prefix + ".tbm");
  // The trajectory so far (~path: a pose per processed scan, in the map frame)
  // for `flock eval`, as flock_offline writes it.
  io::Trajectory trajectory;
  trajectory.reserve(path_.poses.size());
  for (const geometry_msgs::PoseStamped& pose : path_.poses) {
    trajectory.push_back({to_stamp(pose.header.stamp), to_pose2(pose.pose)});
  }
  io::write_tum(prefix + ".tum", trajectory);
}

void SlamNode::autosave(bool force) {
  std::lock_guard<std::mutex> saving(save_mutex_);  // the timer and a merge: one save at a time
  ResumeState state;
  std::vector<std::uint8_t> bytes;
  {
    std::lock_guard<std::mutex> lock(agent_mutex_);
    if (!agent_->initialized() && !force) return;
    if (saved_once_ && saved_version_ == map_version_ && !force) return;
    bytes = agent_->encoded_map();  // a copy: the disk is written without holding up SLAM
    state.map_version = map_version_;
    state.pose = agent_->pose();
    if (have_map_to_odom_) state.map_to_odom = to_pose2(last_map_to_odom_.transform);
  }
  state.map_crc32 = map::stored_crc(bytes);
  const std::string tbm = params_.autosave_prefix + ".tbm";
  try {
    map::write_file_atomic(tbm, bytes);
    write_resume_state(params_.autosave_prefix + ".resume.yaml", state);
  } catch (const std::exception& error) {
    ROS_ERROR_THROTTLE(10.0, "flock_slam: autosave to %s failed: %s", tbm.c_str(), error.what());
    return;
  }
  saved_once_ = true;
  saved_version_ = state.map_version;
  flock_slam::MapSaved saved;
  saved.header.stamp = ros::Time::now();
  saved.header.frame_id = params_.map_frame;
  saved.path = tbm;
  saved.map_version = state.map_version;
  saved.crc32 = state.map_crc32;
  saved.bytes = bytes.size();
  saved_pub_.publish(saved);
  ROS_DEBUG("flock_slam: map version %u saved to %s (%zu bytes)", state.map_version, tbm.c_str(), bytes.size());
}

void SlamNode::load(const std::string& prefix, bool must_exist) {
  const std::string tbm = prefix + ".tbm";
  if (::access(tbm.c_str(), F_OK) != 0) {
    if (must_exist) throw std::runtime_error("~load_map: no map file '" + tbm + "'");
    ROS_INFO("flock_slam: no saved map at %s yet: starting a new map", tbm.c_str());
    return;
  }
  const std::vector<std::uint8_t> bytes = map::read_file(tbm);
  ResumeState state;
  const std::string state_path = prefix + ".resume.yaml";
  if (::access(state_path.c_str(), F_OK) == 0) {
    state = read_resume_state(state_path);
    if (state.map_crc32 != map::stored_crc(bytes)) {
      ROS_WARN("flock_slam: %s was written with another version of %s (stopped between the two files): its pose is "
               "used all the same", state_path.c_str(), tbm.c_str());
    }
  } else {
    ROS_WARN("flock_slam: no %s: the robot is assumed at the map's origin", state_path.c_str());
  }
  try {
    agent_->resume(bytes, state.pose, state.map_to_odom);
  } catch (const std::exception& error) {
    throw std::runtime_error("cannot resume from '" + tbm + "': " + error.what());
  }
  map_version_ = state.map_version;
  saved_version_ = map_version_;
  saved_once_ = true;  // what is on disk is what we hold
  map_dirty_ = true;
  ROS_INFO("flock_slam: resumed from %s (map version %u, %zu bytes), pose %.3f %.3f %.3f%s", tbm.c_str(),
           state.map_version, bytes.size(), state.pose.x(), state.pose.y(), state.pose.theta(),
           state.map_to_odom ? ", odometry continues from the saved map -> odom" : "");
}

bool SlamNode::save_map(flock_slam::SaveMap::Request& request, flock_slam::SaveMap::Response& response) {
  if (request.prefix.empty()) {
    response.success = false;
    response.message = "an empty prefix: give e.g. /tmp/mymap (writes .yaml, .pgm, .tbm and .tum)";
    return true;
  }
  try {
    save(request.prefix);
    response.success = true;
    response.message = "saved " + request.prefix + ".yaml/.pgm/.tbm/.tum";
    ROS_INFO("flock_slam: %s", response.message.c_str());
  } catch (const std::exception& error) {
    response.success = false;
    response.message = error.what();
    ROS_ERROR("flock_slam: save_map failed: %s", error.what());
  }
  return true;
}

bool SlamNode::reset(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response) {
  std::lock_guard<std::mutex> lock(agent_mutex_);
  agent_->reset();
  if (layers_) layers_ = std::make_unique<flock::PeerLayers>(merge_config_);  // the new map has no peers yet
  if (flock_) flock_->map_reset();
  last_scan_.reset();
  if (recent_) recent_->clear();
  ++map_version_;
  path_.poses.clear();
  path_dirty_ = true;
  have_map_to_odom_ = false;
  map_dirty_ = true;
  response.success = true;
  response.message = "map and pose reset; the next scan starts a new map";
  ROS_INFO("flock_slam: %s", response.message.c_str());
  return true;
}

}  // namespace flock_slam::ros_bridge
