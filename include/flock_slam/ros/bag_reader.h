// Reads a ROS 1 bag as a stream of laser scans, each with the odometry pose
// (odom → base_link) interpolated at the scan's stamp and the laser's mount
// (base_link → laser, from /tf_static). Used by the offline tools, which run
// without a roscore. Topics and frames are found in the bag when not given.
// The bag is read by the project's own reader (ros/bag_file.h), not rosbag's.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/ros/bag_file.h"
#include "flock_slam/geometry/pose_timeline.h"
#include "flock_slam/slam/config.h"
#include "flock_slam/slam/scan_source.h"

namespace flock_slam::ros_bridge {

struct BagReaderOptions {
  std::string scan_topic;           // "" = the bag's only sensor_msgs/LaserScan topic
  std::string odom_source = "auto";  // auto | tf | odom_topic | none
  std::string odom_topic;           // "" = the bag's only nav_msgs/Odometry topic
  std::string tf_topic = "/tf";
  std::string tf_static_topic = "/tf_static";
  std::string odom_frame;  // "" = the parent of base_frame in the odometry data
  std::string base_frame;  // "" = the parent of the laser frame in /tf_static
  double max_extrapolation_s = 0.1;  // how far a scan may lie outside the odometry span
};

// What a SLAM config's input: block says of its dataset (and no odometry
// when it runs without): the options every reader of a config's bags starts from.
BagReaderOptions bag_options(const slam::SlamConfig& config);

using slam::ScanRecord;

struct BagReaderStats {
  std::size_t scans_read = 0;
  std::size_t scans_without_odom = 0;  // outside the odometry span: skipped
  std::size_t scans_malformed = 0;     // refused by the layout check (or an unknown frame): skipped
  geometry::ScanDefectLog refused;     // the same, per kind, with the first reason of each
  std::size_t odom_samples = 0;
};

class BagReader : public slam::ScanSource {
 public:
  // Throws std::runtime_error with a clear message: missing or unreadable
  // file, no scan topic or a wrong one (listing the ones present), no
  // odometry where it is required, an unknown frame.
  BagReader(const std::string& path, const BagReaderOptions& options);
  ~BagReader() override;

  // The next usable scan in stamp order, or nullopt at the end.
  std::optional<ScanRecord> next() override;

  std::size_t scan_messages() const { return scan_messages_; }
  const BagReaderStats& stats() const { return stats_; }
  const std::string& scan_topic() const { return scan_topic_; }
  const std::string& laser_frame() const { return laser_frame_; }
  const std::string& base_frame() const { return base_frame_; }
  const std::string& odom_frame() const { return odom_frame_; }
  const std::string& odom_source() const { return odom_source_; }
  const geometry::Pose2& mount() const { return mount_; }
  const geometry::PoseTimeline& odometry() const { return odometry_; }
  // Message count per topic, from the bag's index.
  const std::map<std::string, std::size_t>& topic_counts() const { return topic_counts_; }

 private:
  static std::string frame_id(const std::string& name);
  void resolve_frames(const BagReaderOptions& options);
  void load_odometry(const BagReaderOptions& options);
  // base → `frame` through the static tree, cached; nullopt when no chain.
  std::optional<geometry::Pose2> mount_of(const std::string& frame);

  struct StaticLink {
    std::string parent;
    geometry::Pose2 pose;
  };
  std::map<std::string, StaticLink> statics_;
  std::map<std::string, std::optional<geometry::Pose2>> mounts_;

  std::string path_;
  std::unique_ptr<BagFile> bag_;
  std::vector<BagEntry> scan_entries_;
  std::size_t next_scan_ = 0;
  std::map<std::string, std::size_t> topic_counts_;
  std::map<std::string, std::string> topic_types_;
  std::string scan_topic_;
  std::string laser_frame_;
  std::string base_frame_;
  std::string odom_frame_;
  std::string odom_source_;
  geometry::Pose2 mount_;
  geometry::PoseTimeline odometry_;
  geometry::StampNs max_extrapolation_ns_ = 0;
  std::size_t scan_messages_ = 0;
  BagReaderStats stats_;
  std::string tf_topic_;
  std::string tf_static_topic_;
};

}  // namespace flock_slam::ros_bridge
