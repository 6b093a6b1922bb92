#include <gtest/gtest.h>

#include <rosbag/bag.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2_msgs/TFMessage.h>

#include <cmath>

#include "../test_util.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/ros/bag_reader.h"
#include "flock_slam/ros/sim_bag_writer.h"
#include "flock_slam/sim/scenario.h"
#include "flock_slam/sim/simulator.h"

namespace flock_slam::ros_bridge {
namespace {

using flock_slam::testing::datasets_dir;
using flock_slam::testing::exists;
using flock_slam::testing::source_dir;
using flock_slam::testing::temp_dir;
using flock_slam::testing::write_file;

struct FreiburgLog {
  const char* name;
  std::size_t scans;
  std::size_t beams;
  std::size_t odometry;
  double mount_x_m;
};

// The counts documented in ../shared/datasets/README.md.
const FreiburgLog kLogs[] = {
    {"intel", 13631, 180, 26915, 0.0},
    {"aces", 7374, 180, 7375, 0.0},
    {"fr079", 4934, 360, 8951, 0.04},
    {"mit-csail", 1988, 361, 1988, 0.0},
};

TEST(BagReader, FreiburgLogsYieldTheDocumentedCounts) {
  const std::string folder = datasets_dir() + "/freiburg";
  if (!exists(folder + "/intel.sort.bag")) {
    GTEST_SKIP() << "Freiburg logs not found in " << folder << " (set FLOCK_DATASETS to run this test)";
  }
  for (const FreiburgLog& log : kLogs) {
    SCOPED_TRACE(log.name);
    BagReader reader(folder + "/" + log.name + ".sort.bag", BagReaderOptions());
    EXPECT_EQ(reader.scan_topic(), "/scan");
    EXPECT_EQ(reader.scan_messages(), log.scans);
    EXPECT_EQ(reader.topic_counts().at("/odom"), log.odometry);
    EXPECT_EQ(reader.topic_counts().at("/tf"), log.odometry);
    EXPECT_EQ(reader.laser_frame(), "laser");
    EXPECT_EQ(reader.base_frame(), "base_link");
    EXPECT_EQ(reader.odom_frame(), "odom");
    EXPECT_EQ(reader.odom_source(), "tf");
    EXPECT_NEAR(reader.mount().x(), log.mount_x_m, 1e-9);
    std::size_t yielded = 0, no_return = 0, beams = 0;
    geometry::StampNs previous = 0;
    while (const auto record = reader.next()) {
      ASSERT_EQ(record->scan.beams.size(), log.beams);
      EXPECT_TRUE(record->has_odom);
      EXPECT_GE(record->scan.stamp_ns, previous);
      previous = record->scan.stamp_ns;
      no_return += record->scan.count(geometry::BeamStatus::kNoReturn);
      beams += record->scan.beams.size();
      ++yielded;
    }
    // Every scan lies within (or within 0.1 s of) the odometry span.
    EXPECT_EQ(yielded, log.scans);
    EXPECT_EQ(reader.stats().scans_without_odom + reader.stats().scans_malformed, 0u);
    // Readings at 80 m or more are "no return", and every log has some.
    EXPECT_GT(no_return, 0u);
    EXPECT_LT(no_return, beams / 2);
  }
}

TEST(BagReader, OdometryFromTheBagOdomTopicAgreesWithTf) {
  const std::string bag = datasets_dir() + "/freiburg/mit-csail.sort.bag";
  if (!exists(bag)) GTEST_SKIP() << "Freiburg logs not found (" << bag << ")";
  BagReaderOptions tf_options;
  tf_options.odom_source = "tf";
  BagReaderOptions topic_options;
  topic_options.odom_source = "odom_topic";
  BagReader from_tf(bag, tf_options), from_topic(bag, topic_options);
  EXPECT_EQ(from_topic.odom_source(), "odom_topic");
  int compared = 0;
  while (const auto a = from_tf.next()) {
    const auto b = from_topic.next();
    ASSERT_TRUE(b.has_value());
    EXPECT_NEAR(a->odom_pose.x(), b->odom_pose.x(), 1e-6);
    EXPECT_NEAR(a->odom_pose.y(), b->odom_pose.y(), 1e-6);
    ++compared;
  }
  EXPECT_EQ(compared, 1988);
}

// A short simulated bag whose scan stamps coincide with odometry samples,
// so the reader must return the simulator's odometry exactly.
class SimulatedBag : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = temp_dir();
    write_file(dir_ + "/s.yaml",
               "world: " + source_dir() + "/bags/worlds/office.yaml\nduration_s: 8\n"
               "lidar: {beams: 100, rate_hz: 10, mount: [0.2, 0.05, 10]}\n"
               "odometry: {rate_hz: 50, scale_error: 0.05, heading_bias_rad_per_m: 0.02}\n"
               "robots:\n"
               "  - {name: robot1, start: [8, 5, 0], route: [[15, 5], [15, 9]]}\n"
               "  - {name: robot2, start: [5, 14, -90], route: [[5, 8]]}\n");
    scenario_ = sim::load_scenario(dir_ + "/s.yaml");
    SimBagWriter writer(dir_ + "/s.bag", scenario_, true);
    result_ = sim::simulate(scenario_, sim::World::load(scenario_.world_yaml), &writer);
  }
  std::string dir_;
  sim::Scenario scenario_;
  sim::SimulationResult result_;
};

TEST_F(SimulatedBag, ReaderReturnsTheSimulatedOdometryAndMount) {
  EXPECT_THROW(BagReader(dir_ + "/s.bag", BagReaderOptions()), std::runtime_error);  // two scan topics
  for (int r = 0; r < 2; ++r) {
    const std::string name = "robot" + std::to_string(r + 1);
    BagReaderOptions options;
    options.scan_topic = "/" + name + "/scan";
    BagReader reader(dir_ + "/s.bag", options);
    EXPECT_EQ(reader.laser_frame(), name + "/laser");
    EXPECT_EQ(reader.base_frame(), name + "/base_link");
    EXPECT_EQ(reader.odom_frame(), name + "/odom");
    EXPECT_NEAR(reader.mount().x(), 0.2, 1e-9);
    EXPECT_NEAR(reader.mount().y(), 0.05, 1e-9);
    EXPECT_NEAR(reader.mount().theta(), 10 * M_PI / 180, 1e-6);
    const auto& odometry = result_.robots[r].odometry;
    std::size_t i = 0;
    while (const auto record = reader.next()) {
      ASSERT_LT(i, odometry.size());
      EXPECT_EQ(record->scan.stamp_ns, odometry[i].stamp_ns);
      EXPECT_NEAR(record->odom_pose.x(), odometry[i].pose.x(), 1e-9);
      EXPECT_NEAR(record->odom_pose.y(), odometry[i].pose.y(), 1e-9);
      EXPECT_NEAR(std::sin(record->odom_pose.theta() - odometry[i].pose.theta()), 0.0, 1e-9);
      EXPECT_EQ(record->scan.beams.size(), 100u);
      ++i;
    }
    EXPECT_EQ(i, odometry.size());
  }
}

TEST_F(SimulatedBag, BadTopicsAndFramesAreNamed) {
  BagReaderOptions options;
  options.scan_topic = "/scan";
  try {
    BagReader(dir_ + "/s.bag", options);
    ADD_FAILURE() << "a missing topic was accepted";
  } catch (const std::runtime_error& error) {
    const std::string what = error.what();
    EXPECT_NE(what.find("/robot1/scan"), std::string::npos) << what;  // lists what is there
    EXPECT_NE(what.find("/robot2/scan"), std::string::npos) << what;
  }
  options.scan_topic = "/robot1/odom";  // exists, but is not a LaserScan
  EXPECT_THROW(BagReader(dir_ + "/s.bag", options), std::runtime_error);
  options.scan_topic = "/robot1/scan";
  options.base_frame = "no_such_frame";
  EXPECT_THROW(BagReader(dir_ + "/s.bag", options), std::runtime_error);
  options.base_frame.clear();
  options.odom_source = "wheels";
  EXPECT_THROW(BagReader(dir_ + "/s.bag", options), std::runtime_error);
  options.odom_source = "none";
  BagReader without_odom(dir_ + "/s.bag", options);
  const auto record = without_odom.next();
  ASSERT_TRUE(record.has_value());
  EXPECT_FALSE(record->has_odom);
}

TEST(BagReader, MissingFileAndEmptyBagAreClearErrors) {
  const std::string dir = temp_dir();
  try {
    BagReader(dir + "/missing.bag", BagReaderOptions());
    ADD_FAILURE() << "a missing bag was accepted";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("cannot open bag"), std::string::npos);
  }
  {
    rosbag::Bag empty;
    empty.open(dir + "/empty.bag", rosbag::bagmode::Write);
    empty.close();
  }
  try {
    BagReader(dir + "/empty.bag", BagReaderOptions());
    ADD_FAILURE() << "an empty bag was accepted";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("no sensor_msgs/LaserScan topic"), std::string::npos)
        << error.what();
  }
  write_file(dir + "/garbage.bag", "this is not a bag");
  EXPECT_THROW(BagReader(dir + "/garbage.bag", BagReaderOptions()), std::runtime_error);
}

TEST(BagReader, ScanWithoutOdometryIsAnError) {
  const std::string dir = temp_dir();
  {
    rosbag::Bag bag;
    bag.open(dir + "/scan_only.bag", rosbag::bagmode::Write);
    sensor_msgs::LaserScan scan;
    scan.header.frame_id = "laser";
    scan.header.stamp = ros::Time(10, 0);
    scan.range_min = 0.1f;
    scan.range_max = 10.0f;
    scan.angle_increment = 0.1f;
    scan.ranges = {1.0f, 2.0f};
    bag.write("/scan", scan.header.stamp, scan);
    bag.close();
  }
  EXPECT_THROW(BagReader(dir + "/scan_only.bag", BagReaderOptions()), std::runtime_error);
  BagReaderOptions options;
  options.odom_source = "none";
  BagReader reader(dir + "/scan_only.bag", options);
  EXPECT_EQ(reader.base_frame(), "laser");  // no mount known: the laser is the base
  ASSERT_TRUE(reader.next().has_value());
  EXPECT_FALSE(reader.next().has_value());
}

// A bag as 2011's ROS wrote them (the MIT Stata sequences): no /tf_static,
// the fixed joints resent on /tf with tf1's leading '/', two laser topics.
TEST(BagReader, FixedJointsOnTfAndLeadingSlashesAsInOldBags) {
  const std::string dir = temp_dir();
  {
    rosbag::Bag bag;
    bag.open(dir + "/old.bag", rosbag::bagmode::Write);
    for (int i = 0; i < 40; ++i) {
      const ros::Time t(1295878707, 0);
      const ros::Time stamp = t + ros::Duration(0.05 * i);
      tf2_msgs::TFMessage tf;
      geometry_msgs::TransformStamped odom, link, laser;
      odom.header.stamp = link.header.stamp = laser.header.stamp = stamp;
      odom.header.frame_id = "/odom_combined";
      odom.child_frame_id = "/base_footprint";
      odom.transform.translation.x = 0.01 * i;  // moving
      odom.transform.rotation.w = 1.0;
      link.header.frame_id = "/base_footprint";
      link.child_frame_id = "/base_link";
      link.transform.translation.z = 0.05;
      link.transform.rotation.w = 1.0;
      laser.header.frame_id = "/base_link";
      laser.child_frame_id = "/base_laser_link";
      laser.transform.translation.x = 0.275;
      laser.transform.rotation.w = 1.0;
      tf.transforms = {odom, link, laser};
      bag.write("/tf", stamp, tf);
      for (const char* topic : {"/base_scan", "/tilt_scan"}) {
        sensor_msgs::LaserScan scan;
        scan.header.frame_id = std::string(topic) == "/base_scan" ? "/base_laser_link" : "/laser_tilt_link";
        scan.header.stamp = stamp;
        scan.range_min = 0.1f;
        scan.range_max = 30.0f;
        scan.angle_increment = 0.1f;
        scan.ranges = {1.0f, 2.0f};
        bag.write(topic, stamp, scan);
      }
    }
    bag.close();
  }
  // Two LaserScan topics: the reader asks which.
  EXPECT_THROW(BagReader(dir + "/old.bag", BagReaderOptions()), std::runtime_error);
  BagReaderOptions options;
  options.scan_topic = "/base_scan";
  options.odom_frame = "odom_combined";  // as config/mit_stata.yaml names it, without the slash
  options.base_frame = "base_footprint";
  BagReader reader(dir + "/old.bag", options);
  EXPECT_EQ(reader.base_frame(), "base_footprint");
  EXPECT_NEAR(reader.mount().x(), 0.275, 1e-9);  // two fixed hops on /tf
  int scans = 0;
  double last_x = -1.0;
  while (const auto record = reader.next()) {
    ASSERT_TRUE(record->has_odom);
    last_x = record->odom_pose.x();
    ++scans;
  }
  EXPECT_EQ(scans, 40);
  EXPECT_NEAR(last_x, 0.39, 1e-6);
}

TEST(BagReader, EveryScanIsCheckedAndPlacedByItsOwnFrame) {
  const std::string dir = temp_dir();
  {
    rosbag::Bag bag;
    bag.open(dir + "/frames.bag", rosbag::bagmode::Write);
    const ros::Time t0(1000, 0);
    tf2_msgs::TFMessage statics;
    for (const auto& [frame, x] : {std::pair<const char*, double>{"laser_front", 0.2}, {"laser_back", -0.3}}) {
      geometry_msgs::TransformStamped mount;
      mount.header.stamp = t0;
      mount.header.frame_id = "base_link";
      mount.child_frame_id = frame;
      mount.transform.translation.x = x;
      mount.transform.rotation.w = 1.0;
      statics.transforms.push_back(mount);
    }
    bag.write("/tf_static", t0, statics);
    for (int i = 0; i < 60; ++i) {
      const ros::Time stamp = t0 + ros::Duration(0.1 * i);
      tf2_msgs::TFMessage tf;
      geometry_msgs::TransformStamped odom;
      odom.header.stamp = stamp;
      odom.header.frame_id = "odom";
      odom.child_frame_id = "base_link";
      odom.transform.translation.x = 0.01 * i;
      odom.transform.rotation.w = 1.0;
      tf.transforms = {odom};
      bag.write("/tf", stamp, tf);
      if (i == 0 || i == 59) continue;  // scans inside the odometry's span
      sensor_msgs::LaserScan scan;
      scan.header.stamp = stamp;
      scan.header.frame_id = i < 30 ? "laser_front" : "laser_back";
      scan.angle_min = -1.0f;
      scan.angle_max = 1.0f;
      scan.angle_increment = 0.1f;  // 21 beams
      scan.range_min = 0.1f;
      scan.range_max = 30.0f;
      scan.ranges.assign(21, 2.0f);
      if (i % 10 == 5) scan.angle_increment *= 10;  // 3 beams' worth of angles
      if (i % 10 == 7) scan.header.frame_id.clear();
      if (i == 40) scan.header.frame_id = "laser_unknown";
      if (i == 41) scan.range_max = 0.0f;
      bag.write("/scan", stamp, scan);
    }
    bag.close();
  }
  BagReader reader(dir + "/frames.bag", BagReaderOptions());
  EXPECT_EQ(reader.laser_frame(), "laser_front");
  int front = 0, back = 0;
  while (const auto record = reader.next()) {
    ASSERT_EQ(record->scan.beams.size(), 21u);
    if (record->scan.frame_id == "laser_front") {
      EXPECT_NEAR(record->scan.mount.x(), 0.2, 1e-6);
      ++front;
    } else {
      EXPECT_EQ(record->scan.frame_id, "laser_back");
      EXPECT_NEAR(record->scan.mount.x(), -0.3, 1e-6);  // its own mount, not the first scan's
      ++back;
    }
  }
  const BagReaderStats& stats = reader.stats();
  EXPECT_EQ(stats.scans_read, 58u);
  EXPECT_EQ(stats.refused.counts().at("beam_count"), 6u);  // i = 5, 15, ..., 55
  EXPECT_EQ(stats.refused.counts().at("no_frame"), 6u);    // i = 7, 17, ..., 57
  EXPECT_EQ(stats.refused.counts().at("unknown_frame"), 1u);
  EXPECT_EQ(stats.refused.counts().at("range_limits"), 1u);
  EXPECT_EQ(stats.scans_malformed, 14u);
  EXPECT_EQ(front + back, 58 - 14);
  EXPECT_GT(front, 0);
  EXPECT_GT(back, 0);
  EXPECT_NE(stats.refused.summary().find("has 21 ranges, but its angles"), std::string::npos) << stats.refused.summary();
}

}  // namespace
}  // namespace flock_slam::ros_bridge
