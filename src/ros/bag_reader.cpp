#include "flock_slam/ros/bag_reader.h"

#include <nav_msgs/Odometry.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2_msgs/TFMessage.h>

#include <cmath>
#include <set>
#include <stdexcept>

#include "flock_slam/ros/conversions.h"

namespace flock_slam::ros_bridge {
namespace {

constexpr const char* kScanType = "sensor_msgs/LaserScan";
constexpr const char* kOdomType = "nav_msgs/Odometry";

std::string list_of(const std::map<std::string, std::string>& types, const std::string& type) {
  std::string list;
  for (const auto& [topic, t] : types) {
    if (type.empty() || t == type) list += (list.empty() ? "" : ", ") + topic;
  }
  return list.empty() ? "none" : list;
}

std::string only_topic_of_type(const std::map<std::string, std::string>& types, const std::string& type,
                               const std::string& path, const char* option) {
  std::vector<std::string> found;
  for (const auto& [topic, t] : types) {
    if (t == type) found.push_back(topic);
  }
  if (found.size() == 1) return found.front();
  if (found.empty()) {
    throw std::runtime_error("bag '" + path + "' has no " + type + " topic (topics: " +
                             list_of(types, "") + ")");
  }
  throw std::runtime_error("bag '" + path + "' has several " + type + " topics (" +
                           list_of(types, type) + "): choose one with " + option);
}

}  // namespace

BagReader::BagReader(const std::string& path, const BagReaderOptions& options)
    : path_(path),
      max_extrapolation_ns_(geometry::from_seconds(options.max_extrapolation_s)),
      tf_topic_(options.tf_topic),
      tf_static_topic_(options.tf_static_topic) {
  bag_ = std::make_unique<BagFile>(path);
  topic_types_ = bag_->topic_types();
  topic_counts_ = bag_->topic_counts();
  if (options.scan_topic.empty()) {
    scan_topic_ = only_topic_of_type(topic_types_, kScanType, path, "--scan-topic");
  } else {
    scan_topic_ = options.scan_topic;
    const auto it = topic_types_.find(scan_topic_);
    if (it == topic_types_.end() || it->second != kScanType) {
      throw std::runtime_error("bag '" + path + "' has no LaserScan topic '" + scan_topic_ +
                               "' (LaserScan topics: " + list_of(topic_types_, kScanType) + ")");
    }
  }
  scan_messages_ = topic_counts_[scan_topic_];
  if (scan_messages_ == 0) throw std::runtime_error("bag '" + path + "': topic " + scan_topic_ + " is empty");
  resolve_frames(options);
  load_odometry(options);
  scan_entries_ = bag_->entries(scan_topic_);
}

BagReader::~BagReader() = default;

BagReaderOptions bag_options(const slam::SlamConfig& config) {
  BagReaderOptions options;
  options.scan_topic = config.input.scan_topic;
  options.odom_source = !config.use_odometry ? "none" : config.input.odom_source.empty() ? "auto" : config.input.odom_source;
  options.odom_topic = config.input.odom_topic;
  options.odom_frame = config.input.odom_frame;
  options.base_frame = config.input.base_frame;
  return options;
}

// tf2's frame names: a leading '/' (tf1's bags) is not part of the name.
std::string BagReader::frame_id(const std::string& name) {
  return !name.empty() && name[0] == '/' ? name.substr(1) : name;
}

void BagReader::resolve_frames(const BagReaderOptions& options) {
  {
    // The laser's frame: the first scan that names one (an empty frame_id is
    // refused scan by scan, in next()).
    const std::vector<BagEntry> scans = bag_->entries(scan_topic_);
    bool decoded = false;
    for (std::size_t i = 0; i < scans.size() && i < 100 && laser_frame_.empty(); ++i) {
      const auto scan = bag_->read<sensor_msgs::LaserScan>(scans[i]);
      decoded = decoded || scan.has_value();
      if (scan) laser_frame_ = frame_id(scan->header.frame_id);
    }
    if (!decoded) throw std::runtime_error("bag '" + path_ + "': cannot decode " + scan_topic_);
    if (laser_frame_.empty()) {
      throw std::runtime_error("bag '" + path_ + "': the first scans on " + scan_topic_ +
                               " have an empty frame_id: where the laser sits cannot be known");
    }
  }
  std::map<std::string, StaticLink>& statics = statics_;
  for (const BagEntry& m : bag_->entries(tf_static_topic_)) {
    const auto msg = bag_->read<tf2_msgs::TFMessage>(m);
    if (!msg) continue;
    for (const auto& t : msg->transforms) {
      statics[frame_id(t.child_frame_id)] = {frame_id(t.header.frame_id), to_pose2(t.transform)};
    }
  }
  // Bags from before /tf_static (ROS diamondback, the MIT Stata sequences)
  // carry the fixed joints on /tf, resent by robot_state_publisher: a
  // transform that never changes over the bag's first 30 s counts as static.
  if (!statics.count(laser_frame_) && topic_types_.count(tf_topic_)) {
    struct Seen {
      StaticLink first;
      bool constant = true;
    };
    std::map<std::string, Seen> seen;
    const std::vector<BagEntry> tf = bag_->entries(tf_topic_);
    const std::uint64_t until = tf.empty() ? 0 : tf.front().time_ns + 30000000000ull;
    for (const BagEntry& m : tf) {
      if (m.time_ns > until) break;
      const auto msg = bag_->read<tf2_msgs::TFMessage>(m);
      if (!msg) continue;
      for (const auto& t : msg->transforms) {
        const StaticLink now{frame_id(t.header.frame_id), to_pose2(t.transform)};
        const auto [it, added] = seen.emplace(frame_id(t.child_frame_id), Seen{now, true});
        if (!added && (it->second.first.parent != now.parent ||
                       it->second.first.pose.between(now.pose).translation_norm() > 1e-6 ||
                       std::abs(it->second.first.pose.between(now.pose).theta()) > 1e-6)) {
          it->second.constant = false;
        }
      }
    }
    for (const auto& [child, s] : seen) {
      if (s.constant) statics.emplace(child, s.first);
    }
  }
  base_frame_ = frame_id(options.base_frame);
  if (base_frame_.empty()) {
    const auto it = statics.find(laser_frame_);
    base_frame_ = it == statics.end() ? laser_frame_ : it->second.parent;
  }
  const std::optional<geometry::Pose2> mount = mount_of(laser_frame_);
  if (!mount) {
    throw std::runtime_error("bag '" + path_ + "': no static transform chain from base frame '" + base_frame_ +
                             "' to laser frame '" + laser_frame_ + "' in " + tf_static_topic_ + " (or fixed in " +
                             tf_topic_ + ")");
  }
  mount_ = *mount;
}

// base → laser through the static tree (several hops allowed).
std::optional<geometry::Pose2> BagReader::mount_of(const std::string& laser_frame) {
  const auto cached = mounts_.find(laser_frame);
  if (cached != mounts_.end()) return cached->second;
  std::optional<geometry::Pose2> laser_in_base = geometry::Pose2();
  std::string frame = laser_frame;
  std::set<std::string> visited;
  while (frame != base_frame_) {
    const auto it = statics_.find(frame);
    if (it == statics_.end() || !visited.insert(frame).second) {
      laser_in_base.reset();
      break;
    }
    laser_in_base = it->second.pose * *laser_in_base;
    frame = it->second.parent;
  }
  mounts_[laser_frame] = laser_in_base;
  return laser_in_base;
}

void BagReader::load_odometry(const BagReaderOptions& options) {
  static const std::set<std::string> kSources = {"auto", "tf", "odom_topic", "none"};
  if (!kSources.count(options.odom_source)) {
    throw std::runtime_error("odom_source '" + options.odom_source +
                             "' is not one of: auto, tf, odom_topic, none");
  }
  odom_source_ = options.odom_source;
  if (odom_source_ == "none") return;
  odom_frame_ = frame_id(options.odom_frame);

  geometry::PoseTimeline from_tf;
  std::string tf_parent;
  if (odom_source_ != "odom_topic" && topic_types_.count(tf_topic_)) {
    for (const BagEntry& m : bag_->entries(tf_topic_)) {
      const auto msg = bag_->read<tf2_msgs::TFMessage>(m);
      if (!msg) continue;
      for (const auto& t : msg->transforms) {
        if (frame_id(t.child_frame_id) != base_frame_) continue;
        const std::string parent = frame_id(t.header.frame_id);
        if (!odom_frame_.empty() && parent != odom_frame_) continue;
        if (tf_parent.empty()) tf_parent = parent;
        if (parent != tf_parent) {
          throw std::runtime_error("bag '" + path_ + "': '" + base_frame_ + "' has two parents in " +
                                   tf_topic_ + " ('" + tf_parent + "', '" + parent +
                                   "'): choose one with --odom-frame");
        }
        from_tf.add(to_stamp(t.header.stamp), to_pose2(t.transform));
      }
    }
  }
  if (!from_tf.empty()) {
    odom_source_ = "tf";
    odom_frame_ = tf_parent;
    odometry_ = from_tf;
  } else if (odom_source_ == "tf") {
    throw std::runtime_error("bag '" + path_ + "': no transform to '" + base_frame_ + "' in " + tf_topic_ +
                             (odom_frame_.empty() ? std::string() : " from '" + odom_frame_ + "'"));
  } else {
    std::string topic = options.odom_topic;
    if (topic.empty()) {
      try {
        topic = only_topic_of_type(topic_types_, kOdomType, path_, "--odom-topic");
      } catch (const std::runtime_error& error) {
        throw std::runtime_error(std::string(error.what()) + "; no odometry in " + tf_topic_ +
                                 " either (use --odom-source none to run without odometry)");
      }
    } else if (!topic_types_.count(topic) || topic_types_[topic] != kOdomType) {
      throw std::runtime_error("bag '" + path_ + "' has no Odometry topic '" + topic +
                               "' (Odometry topics: " + list_of(topic_types_, kOdomType) + ")");
    }
    for (const BagEntry& m : bag_->entries(topic)) {
      const auto msg = bag_->read<nav_msgs::Odometry>(m);
      if (!msg) continue;
      if (odom_frame_.empty()) odom_frame_ = frame_id(msg->header.frame_id);
      odometry_.add(to_stamp(msg->header.stamp), to_pose2(msg->pose.pose));
    }
    odom_source_ = "odom_topic";
    if (odometry_.empty()) throw std::runtime_error("bag '" + path_ + "': odometry topic " + topic + " is empty");
  }
  stats_.odom_samples = odometry_.size();
}

std::optional<ScanRecord> BagReader::next() {
  while (next_scan_ < scan_entries_.size()) {
    const auto msg = bag_->read<sensor_msgs::LaserScan>(scan_entries_[next_scan_]);
    ++next_scan_;
    if (!msg) continue;
    ++stats_.scans_read;
    // One layout check for every entry point; a scan in another frame than
    // the first is placed by that frame's own mount.
    std::string why;
    geometry::ScanDefect defect = check_scan(*msg, &why);
    std::optional<geometry::Pose2> mount;
    if (defect == geometry::ScanDefect::kNone) {
      const std::string frame = frame_id(msg->header.frame_id);
      mount = frame == laser_frame_ ? std::optional<geometry::Pose2>(mount_) : mount_of(frame);
      if (!mount) {
        defect = geometry::ScanDefect::kUnknownFrame;
        why = "scan in '" + frame + "': no static transform chain from base frame '" + base_frame_ + "' to it";
      }
    }
    if (defect != geometry::ScanDefect::kNone) {
      ++stats_.scans_malformed;
      stats_.refused.add(defect, why);
      continue;
    }
    ScanRecord record;
    record.scan = from_msg(*msg, *mount);  // cannot throw: the check covers make_scan's preconditions
    if (odom_source_ != "none") {
      const auto pose = odometry_.at(record.scan.stamp_ns, max_extrapolation_ns_);
      if (!pose) {
        ++stats_.scans_without_odom;
        continue;
      }
      record.has_odom = true;
      record.odom_pose = *pose;
    }
    return record;
  }
  return std::nullopt;
}

}  // namespace flock_slam::ros_bridge
