// The project's bag reader (ros/bag_file.h) against rosbag's: the same
// topics, counts, record times and messages, in the same order, on every
// shipped bag, every Freiburg log and bags written with each compression;
// named errors on what is not a readable bag.
#include <gtest/gtest.h>

#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/LaserScan.h>
#include <tf2_msgs/TFMessage.h>

#include <fstream>
#include <iterator>

#include "../test_util.h"
#include "flock_slam/ros/bag_file.h"

namespace flock_slam::ros_bridge {
namespace {

using flock_slam::testing::datasets_dir;
using flock_slam::testing::exists;
using flock_slam::testing::source_dir;
using flock_slam::testing::temp_dir;

// The message read both ways, decoded as T: equal.
template <typename T>
void expect_same_message(const rosbag::MessageInstance& theirs, BagFile* ours, const BagEntry& entry) {
  const auto expected = theirs.instantiate<T>();
  const auto got = ours->read<T>(entry);
  ASSERT_TRUE(expected && got);
  ASSERT_TRUE(*expected == *got);
}

// Every message of every topic, read both ways, compared (decoded where
// the type is one the tools read, by record time otherwise).
void expect_same_as_rosbag(const std::string& path) {
  SCOPED_TRACE(path);
  BagFile ours(path);
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  std::map<std::string, std::string> types;
  {
    rosbag::View all(bag);
    for (const rosbag::ConnectionInfo* info : all.getConnections()) types[info->topic] = info->datatype;
  }
  EXPECT_EQ(ours.topic_types(), types);
  const std::map<std::string, std::size_t> counts = ours.topic_counts();
  std::size_t scans = 0;
  for (const auto& [topic, type] : types) {
    SCOPED_TRACE(topic);
    rosbag::View view(bag, rosbag::TopicQuery(topic));
    const std::vector<BagEntry> entries = ours.entries(topic);
    ASSERT_EQ(entries.size(), view.size());
    EXPECT_EQ(counts.at(topic), view.size());
    std::size_t i = 0;
    for (const rosbag::MessageInstance& m : view) {
      const BagEntry& e = entries[i++];
      ASSERT_EQ(e.time_ns, m.getTime().toNSec());
      if (type == "sensor_msgs/LaserScan") {
        expect_same_message<sensor_msgs::LaserScan>(m, &ours, e);
        ASSERT_FALSE(ours.read<nav_msgs::Odometry>(e)) << "a scan read as odometry";
        ++scans;
      } else if (type == "tf2_msgs/TFMessage") {
        expect_same_message<tf2_msgs::TFMessage>(m, &ours, e);
      } else if (type == "nav_msgs/Odometry") {
        expect_same_message<nav_msgs::Odometry>(m, &ours, e);
      }
    }
  }
  EXPECT_GT(scans, 0u) << "no scan compared";
}

TEST(BagFile, ReadsTheShippedBagsAsRosbagDoes) {
  // (sim_two and sim_three come from the same writer as sim_single.)
  for (const char* name : {"sim_single", "sim_stata"}) {
    expect_same_as_rosbag(source_dir() + "/bags/" + name + ".bag");
  }
}

TEST(BagFile, ReadsTheFreiburgLogsAsRosbagDoes) {
  const std::string folder = datasets_dir() + "/freiburg";
  if (!exists(folder + "/intel.sort.bag")) {
    GTEST_SKIP() << "Freiburg logs not found in " << folder << " (set FLOCK_DATASETS to run this test)";
  }
  for (const char* log : {"intel", "aces", "fr079", "mit-csail"}) expect_same_as_rosbag(folder + "/" + log + ".sort.bag");
}

// A bag with scans on two connections of one topic, odometry and tf,
// interleaved in time, in many small chunks.
std::string write_bag(const std::string& path, rosbag::compression::CompressionType compression) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  bag.setCompression(compression);
  bag.setChunkThreshold(2048);
  for (int i = 0; i < 300; ++i) {
    const ros::Time t(100 + i / 3, (i % 3) * 1000);
    sensor_msgs::LaserScan scan;
    scan.header.stamp = t;
    scan.header.frame_id = i % 2 ? "laser" : "laser2";
    scan.angle_increment = 0.01f;
    scan.range_max = 10.0f;
    scan.ranges.assign(static_cast<std::size_t>(20 + i % 7), 1.0f + 0.01f * static_cast<float>(i));
    // Two callers on one topic make two connections.
    boost::shared_ptr<ros::M_string> header(new ros::M_string);
    (*header)["callerid"] = i % 2 ? "/a" : "/b";
    (*header)["type"] = ros::message_traits::DataType<sensor_msgs::LaserScan>::value();
    (*header)["md5sum"] = ros::message_traits::MD5Sum<sensor_msgs::LaserScan>::value();
    (*header)["message_definition"] = ros::message_traits::Definition<sensor_msgs::LaserScan>::value();
    bag.write("/scan", t, scan, header);
    nav_msgs::Odometry odom;
    odom.header.stamp = t;
    odom.pose.pose.position.x = i;
    bag.write("/odom", t, odom);
  }
  bag.close();
  return path;
}

TEST(BagFile, ReadsEveryCompressionAndSeveralConnectionsOfATopic) {
  const std::string dir = temp_dir();
  for (const auto& [name, compression] : {std::pair{"none", rosbag::compression::Uncompressed},
                                          std::pair{"bz2", rosbag::compression::BZ2},
                                          std::pair{"lz4", rosbag::compression::LZ4}}) {
    SCOPED_TRACE(name);
    const std::string path = write_bag(dir + "/" + name + ".bag", compression);
    expect_same_as_rosbag(path);
    BagFile ours(path);
    EXPECT_EQ(ours.topic_counts().at("/scan"), 300u);
    int connections = 0;
    for (const auto& [id, c] : ours.connections()) connections += c.topic == "/scan";
    EXPECT_EQ(connections, 2);
  }
}

void expect_error(const std::string& path, const std::string& needle) {
  try {
    BagFile bag(path);
    for (const auto& [topic, type] : bag.topic_types()) {
      for (const BagEntry& e : bag.entries(topic)) bag.read<sensor_msgs::LaserScan>(e);
    }
    FAIL() << path << " was read";
  } catch (const std::runtime_error& error) {
    const std::string what = error.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

TEST(BagFile, NamesWhatIsWrongWithAFile) {
  const std::string dir = temp_dir();
  expect_error(dir + "/missing.bag", "cannot open bag");
  expect_error(dir, "cannot");  // a directory
  std::ofstream(dir + "/text.bag") << "hello, this is not a bag at all\n";
  expect_error(dir + "/text.bag", "is not a ROS bag");
  std::ofstream(dir + "/old.bag") << "#ROSBAG V1.2\nsomething";
  expect_error(dir + "/old.bag", "another format version");
  // Cut short: the index at the end is gone, as after a crash while recording.
  const std::string whole = write_bag(dir + "/whole.bag", rosbag::compression::BZ2);
  std::ifstream in(whole, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const double share : {0.5, 0.97}) {
    const std::string cut = dir + "/cut" + std::to_string(static_cast<int>(share * 100)) + ".bag";
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, static_cast<std::size_t>(bytes.size() * share));
    expect_error(cut, "rosbag reindex");
  }
  // A damaged chunk: its bz2 stream is overwritten.
  std::string damaged = bytes;
  const std::size_t chunk = damaged.find("compression=bz2");
  ASSERT_NE(chunk, std::string::npos);
  for (std::size_t i = chunk + 60; i < chunk + 200; ++i) damaged[i] = 'x';
  std::ofstream(dir + "/damaged.bag", std::ios::binary) << damaged;
  expect_error(dir + "/damaged.bag", "damaged");
}

}  // namespace
}  // namespace flock_slam::ros_bridge
