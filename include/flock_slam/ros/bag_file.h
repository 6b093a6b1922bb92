// A reader of ROS 1 bag files (format 2.0) for the offline tools: the
// connections and the index, and any topic's messages in record-time order,
// one chunk decompressed at a time (none, bz2, lz4). It replaces rosbag's
// reader on the offline path because that one pulls roscpp, rosconsole,
// log4cxx, rospack and Python into the process and keeps an index entry of
// every message of every topic: about 13 MB of libraries and 4–10 MB of heap
// on a Freiburg log, a third of the memory budget (docs/loop_closure.md).
// It keeps only what a read asks for: the index of the topics being read.
// Messages are decoded with the ROS message headers (roscpp_serialization),
// so a message reads exactly as rosbag's instantiate<T>() reads it.
#pragma once

#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <ros/message_traits.h>
#include <ros/serialization.h>

namespace flock_slam::ros_bridge {

struct BagConnection {
  std::uint32_t id = 0;
  std::string topic;
  std::string type;    // e.g. sensor_msgs/LaserScan
  std::string md5sum;
};

// One message of a BagFile: where it is, and its record time.
struct BagEntry {
  std::uint64_t time_ns = 0;
  std::uint32_t chunk = 0;   // index into the bag's chunks
  std::uint32_t offset = 0;  // in the decompressed chunk
  std::uint32_t connection = 0;
};

class BagFile {
 public:
  // Reads the header and the index. Throws std::runtime_error naming the
  // file and the fault: missing, not a bag, another format version, not
  // indexed or cut short (with what to do: rosbag reindex).
  explicit BagFile(const std::string& path);
  ~BagFile();

  const std::string& path() const { return path_; }
  const std::map<std::uint32_t, BagConnection>& connections() const { return connections_; }
  // Messages per topic, from the index.
  std::map<std::string, std::size_t> topic_counts() const;
  // topic → type (a topic's first connection's).
  std::map<std::string, std::string> topic_types() const;

  // The messages of `topic`, ordered by record time (ties in file order).
  std::vector<BagEntry> entries(const std::string& topic);

  // The message at `entry` as a T; nullopt when its connection's type or
  // md5sum is not T's (as rosbag's instantiate<T>() gives null). Throws
  // std::runtime_error on a damaged record.
  template <typename T>
  std::optional<T> read(const BagEntry& entry) {
    const BagConnection& c = connections_.at(entry.connection);
    if (c.type != ros::message_traits::DataType<T>::value()) return std::nullopt;
    const std::string md5 = ros::message_traits::MD5Sum<T>::value();
    if (c.md5sum != "*" && md5 != "*" && c.md5sum != md5) return std::nullopt;
    std::uint32_t size = 0;
    std::uint8_t* data = message_data(entry, &size);
    T message;
    ros::serialization::IStream stream(data, size);
    try {
      ros::serialization::deserialize(stream, message);
    } catch (const std::exception& error) {
      throw std::runtime_error("bag '" + path_ + "': cannot decode a " + c.type + " message on " + c.topic +
                               ": " + error.what());
    }
    return message;
  }

 private:
  struct Chunk {
    std::uint64_t position = 0;  // of the chunk record
    std::uint64_t start_ns = 0;
    std::map<std::uint32_t, std::uint32_t> counts;  // connection → messages
  };

  std::uint8_t* message_data(const BagEntry& entry, std::uint32_t* size);
  void load_chunk(std::uint32_t chunk);
  [[noreturn]] void fail(const std::string& what) const;

  std::string path_;
  std::ifstream file_;
  std::uint64_t file_size_ = 0;
  std::map<std::uint32_t, BagConnection> connections_;
  std::vector<Chunk> chunks_;
  // The decompressed chunk last read.
  std::int64_t loaded_chunk_ = -1;
  std::vector<std::uint8_t> chunk_data_;
};

}  // namespace flock_slam::ros_bridge
