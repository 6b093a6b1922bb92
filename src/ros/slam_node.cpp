#include "flock_slam/ros/slam_node.h"

#include <nav_msgs/MapMetaData.h>
#include <tf2/exceptions.h>

#include <stdexcept>

#include "flock_slam/io/map_image.h"
#include "flock_slam/ros/conversions.h"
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
  pnh.param("config_file", p.config_file, p.config_file);
  pnh.param("scan_topic", p.scan_topic, p.scan_topic);
  pnh.param("map_frame", p.map_frame, p.map_frame);
  pnh.param("odom_frame", p.odom_frame, p.odom_frame);
  pnh.param("base_frame", p.base_frame, p.base_frame);
  pnh.param("map_publish_period_s", p.map_publish_period_s, p.map_publish_period_s);
  pnh.param("transform_timeout_s", p.transform_timeout_s, p.transform_timeout_s);
  pnh.param("tf_publish_period_s", p.tf_publish_period_s, p.tf_publish_period_s);
  pnh.param("queue_size", p.queue_size, p.queue_size);
  pnh.param("save_prefix_on_shutdown", p.save_prefix_on_shutdown, p.save_prefix_on_shutdown);
  if (!(p.map_publish_period_s > 0.0)) throw std::runtime_error("~map_publish_period_s must be positive");
  if (!(p.transform_timeout_s >= 0.0)) throw std::runtime_error("~transform_timeout_s must be >= 0");
  if (!(p.tf_publish_period_s > 0.0)) throw std::runtime_error("~tf_publish_period_s must be positive");
  if (p.queue_size < 1) throw std::runtime_error("~queue_size must be >= 1");
  if (p.map_frame.empty() || p.odom_frame.empty() || p.base_frame.empty()) {
    throw std::runtime_error("~map_frame, ~odom_frame and ~base_frame must not be empty");
  }
  return p;
}

SlamNode::SlamNode(ros::NodeHandle nh, ros::NodeHandle private_nh)
    : nh_(nh), private_nh_(private_nh), params_(read_params(private_nh)), tf_listener_(tf_buffer_) {
  slam::SlamConfig config = params_.config_file.empty() ? slam::SlamConfig() : slam::load_slam_config(params_.config_file);
  int seed = -1;
  private_nh_.param("seed", seed, seed);
  if (seed >= 0) config.seed = static_cast<std::uint64_t>(seed);
  agent_ = slam::make_agent(config);
  // Everything that can throw comes before the worker thread starts.
  FlockNodeParams flock_params = read_flock_params(private_nh_, params_.map_frame);
  if (!flock_params.agent_id.empty()) {
    if (!agent_->tbm_map()) throw std::runtime_error("~agent_id is set: the flock needs cell_model: tbm");
    flock_ = std::make_unique<MultiAgentHandler>(nh_, private_nh_, flock_params, this, config.cell_size_m);
  }
  map_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("map", 1, true);
  metadata_pub_ = nh_.advertise<nav_msgs::MapMetaData>("map_metadata", 1, true);
  pose_pub_ = private_nh_.advertise<geometry_msgs::PoseStamped>("pose", 10);
  path_pub_ = private_nh_.advertise<nav_msgs::Path>("path", 1, true);
  save_srv_ = private_nh_.advertiseService("save_map", &SlamNode::save_map, this);
  reset_srv_ = private_nh_.advertiseService("reset", &SlamNode::reset, this);
  path_.header.frame_id = params_.map_frame;
  worker_ = std::thread(&SlamNode::work, this);
  scan_sub_ = nh_.subscribe(params_.scan_topic, 100, &SlamNode::on_scan, this);
  map_timer_ = nh_.createTimer(ros::Duration(params_.map_publish_period_s), &SlamNode::publish_map, this);
  tf_timer_ = nh_.createTimer(ros::Duration(params_.tf_publish_period_s), &SlamNode::publish_tf, this);
  ROS_INFO("flock_slam: %s cells of %.3f m, scans on %s, frames %s -> %s -> %s, config %s", config.cell_model.c_str(),
           config.cell_size_m, scan_sub_.getTopic().c_str(), params_.map_frame.c_str(), params_.odom_frame.c_str(),
           params_.base_frame.c_str(), params_.config_file.empty() ? "(built-in defaults)" : params_.config_file.c_str());
}

SlamNode::~SlamNode() {
  flock_.reset();
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    stopping_ = true;
  }
  queue_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
  if (!params_.save_prefix_on_shutdown.empty()) {
    try {
      save(params_.save_prefix_on_shutdown);
    } catch (const std::exception& error) {
      ROS_ERROR("flock_slam: could not save the map on shutdown: %s", error.what());
    }
  }
  ROS_INFO("flock_slam: %zu scans processed, %zu dropped because processing fell behind", processed_, dropped_);
}

void SlamNode::on_scan(const sensor_msgs::LaserScan::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  queue_.push_back(msg);
  if (static_cast<int>(queue_.size()) > params_.queue_size) {
    queue_.pop_front();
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
      queue_cv_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      msg = queue_.front();
      queue_.pop_front();
    }
    try {
      process(msg);
    } catch (const std::exception& error) {
      ROS_ERROR_THROTTLE(1.0, "flock_slam: scan at %.3f not processed: %s", msg->header.stamp.toSec(), error.what());
    }
  }
}

// Waits in wall time: tf2's own timeout counts ROS time, which under
// use_sim_time stops with the bag, and the last scan would wait for ever.
bool SlamNode::wait_for_transform(const std::string& target, const std::string& source, const ros::Time& stamp,
                                  std::string* error) {
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(params_.transform_timeout_s);
  while (!tf_buffer_.canTransform(target, source, stamp, error)) {
    if (!ros::ok() || ros::WallTime::now() >= deadline) return false;
    ros::WallDuration(0.005).sleep();
  }
  return true;
}

void SlamNode::process(const sensor_msgs::LaserScan::ConstPtr& scan_msg) {
  const sensor_msgs::LaserScan& msg = *scan_msg;
  if (!mount_) {
    std::string error;
    if (!wait_for_transform(params_.base_frame, msg.header.frame_id, ros::Time(0), &error)) {
      ROS_WARN_THROTTLE(2.0, "flock_slam: no transform from '%s' to the scan's frame '%s' (%s): scan skipped",
                        params_.base_frame.c_str(), msg.header.frame_id.c_str(), error.c_str());
      return;
    }
    mount_ = std::make_unique<geometry::Pose2>(
        to_pose2(tf_buffer_.lookupTransform(params_.base_frame, msg.header.frame_id, ros::Time(0)).transform));
  }
  std::optional<geometry::Pose2> odom;
  if (agent_->config().use_odometry) {
    std::string error;
    if (!wait_for_transform(params_.odom_frame, params_.base_frame, msg.header.stamp, &error)) {
      ROS_WARN_THROTTLE(2.0, "flock_slam: no odometry %s -> %s at the scan's stamp %.3f (%s): scan skipped",
                        params_.odom_frame.c_str(), params_.base_frame.c_str(), msg.header.stamp.toSec(), error.c_str());
      return;
    }
    odom = to_pose2(tf_buffer_.lookupTransform(params_.odom_frame, params_.base_frame, msg.header.stamp).transform);
  }
  geometry::LaserScan scan;
  try {
    scan = from_msg(msg, *mount_);
  } catch (const std::invalid_argument& error) {
    ROS_WARN_THROTTLE(2.0, "flock_slam: malformed scan skipped: %s", error.what());
    return;
  }
  slam::StepResult step;
  geometry::Pose2 map_to_odom;
  {
    std::lock_guard<std::mutex> lock(agent_mutex_);
    step = agent_->process(scan, odom);
    map_to_odom = agent_->map_to_odom();
    if (step.map_updated) map_dirty_ = true, ++map_version_;
  }
  if (!step.reason.empty() && step.status != slam::StepStatus::kFiltered) {
    ROS_WARN_THROTTLE(1.0, "flock_slam: scan at %.3f: %s", msg.header.stamp.toSec(), step.reason.c_str());
  }
  if (step.status == slam::StepStatus::kSkipped) return;
  ++processed_;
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
    path_.header.stamp = msg.header.stamp;
    path_.poses.push_back(pose);
    path_dirty_ = true;
  }
  tf_broadcaster_.sendTransform(t);
  pose_pub_.publish(pose);
}

bool SlamNode::snapshot(Snapshot* out) {
  std::lock_guard<std::mutex> lock(agent_mutex_);
  const flock::TbmGrid* map = agent_->tbm_map();
  if (!last_scan_ || !mount_ || !map || map->bounds().empty()) return false;
  out->map.emplace(flock::copy_map(*map));
  out->scan_msg = *last_scan_;
  out->mount = *mount_;
  out->pose = last_pose_;
  out->map_version = map_version_;
  return true;
}

void SlamNode::change_map(const std::function<void(flock::TbmGrid*)>& change) {
  std::lock_guard<std::mutex> lock(agent_mutex_);
  change(agent_->tbm_map());
  map_dirty_ = true;
  ++map_version_;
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
    tf_broadcaster_.sendTransform(t);
  }
}

void SlamNode::publish_map(const ros::TimerEvent&) {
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
  std::lock_guard<std::mutex> lock(agent_mutex_);
  io::write_map_image(prefix + ".yaml", prefix + ".pgm", agent_->occupancy_image());
  agent_->save_map(prefix + ".tbm");
}

bool SlamNode::save_map(flock_slam::SaveMap::Request& request, flock_slam::SaveMap::Response& response) {
  if (request.prefix.empty()) {
    response.success = false;
    response.message = "an empty prefix: give e.g. /tmp/mymap (writes .yaml, .pgm and .tbm)";
    return true;
  }
  try {
    save(request.prefix);
    response.success = true;
    response.message = "saved " + request.prefix + ".yaml/.pgm/.tbm";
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
  last_scan_.reset();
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
