#include "flock_slam/ros/bag_file.h"

#include <bzlib.h>
#include <roslz4/lz4s.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <tuple>

namespace flock_slam::ros_bridge {
namespace {

// Record op codes of the format (ROS bag 2.0).
constexpr std::uint8_t kOpMessageData = 0x02;
constexpr std::uint8_t kOpBagHeader = 0x03;
constexpr std::uint8_t kOpIndexData = 0x04;
constexpr std::uint8_t kOpChunk = 0x05;
constexpr std::uint8_t kOpChunkInfo = 0x06;
constexpr std::uint8_t kOpConnection = 0x07;
constexpr const char kMagic[] = "#ROSBAG V2.0\n";
constexpr std::size_t kMagicSize = sizeof(kMagic) - 1;
// A record's header holds a few short fields; anything far larger is damage.
constexpr std::uint32_t kMaxHeaderBytes = 1u << 20;
constexpr std::uint32_t kMaxChunkBytes = 256u << 20;

std::uint32_t u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}
std::uint64_t u64(const std::uint8_t* p) { return u32(p) | static_cast<std::uint64_t>(u32(p + 4)) << 32; }
std::uint64_t time_ns(const std::uint8_t* p) {
  return static_cast<std::uint64_t>(u32(p)) * 1000000000ull + u32(p + 4);
}

// The fields of a record header (or a connection's header): name → value bytes.
using Fields = std::map<std::string, std::string>;

bool parse_fields(const std::uint8_t* p, std::size_t size, Fields* fields) {
  std::size_t at = 0;
  while (at < size) {
    if (size - at < 4) return false;
    const std::uint32_t length = u32(p + at);
    at += 4;
    if (length > size - at) return false;
    const char* field = reinterpret_cast<const char*>(p + at);
    const char* equals = static_cast<const char*>(std::memchr(field, '=', length));
    if (!equals) return false;
    (*fields)[std::string(field, equals)] = std::string(equals + 1, field + length);
    at += length;
  }
  return true;
}

}  // namespace

void BagFile::fail(const std::string& what) const { throw std::runtime_error("bag '" + path_ + "': " + what); }

namespace {

struct Record {
  Fields header;
  std::uint64_t data_position = 0;
  std::uint32_t data_size = 0;
  std::uint64_t end = 0;  // the next record's position
};

}  // namespace

BagFile::BagFile(const std::string& path) : path_(path) {
  file_.open(path, std::ios::binary);
  if (!file_) throw std::runtime_error("cannot open bag '" + path + "': " + std::strerror(errno));
  file_.seekg(0, std::ios::end);
  const std::streamoff end = file_.tellg();
  if (!file_ || end < 0) throw std::runtime_error("cannot read bag '" + path + "' (is it a regular file?)");
  file_size_ = static_cast<std::uint64_t>(end);
  const std::string cut =
      " (the recording was cut short or the file is damaged: `rosbag reindex " + path + "` recovers what it can)";
  const auto read_at = [&](std::uint64_t position, std::size_t size, std::uint8_t* out) {
    if (position + size > file_size_) fail("ends at byte " + std::to_string(file_size_) + " inside a record" + cut);
    file_.clear();
    file_.seekg(static_cast<std::streamoff>(position));
    file_.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(size));
    if (!file_) fail("read error at byte " + std::to_string(position));
  };
  const auto record_at = [&](std::uint64_t position, bool with_data, std::vector<std::uint8_t>* data) {
    Record r;
    std::uint8_t length[4];
    read_at(position, 4, length);
    const std::uint32_t header_size = u32(length);
    if (header_size > kMaxHeaderBytes) fail("damaged record at byte " + std::to_string(position) + cut);
    std::vector<std::uint8_t> header(header_size);
    read_at(position + 4, header_size, header.data());
    if (!parse_fields(header.data(), header.size(), &r.header)) {
      fail("damaged record header at byte " + std::to_string(position) + cut);
    }
    read_at(position + 4 + header_size, 4, length);
    r.data_position = position + 8 + header_size;
    r.data_size = u32(length);
    r.end = r.data_position + r.data_size;
    if (r.end > file_size_) fail("ends at byte " + std::to_string(file_size_) + " inside a record" + cut);
    if (with_data) {
      data->resize(r.data_size);
      read_at(r.data_position, r.data_size, data->data());
    }
    return r;
  };
  const auto field = [&](const Record& r, const char* name, std::size_t size) -> const std::uint8_t* {
    const auto it = r.header.find(name);
    if (it == r.header.end() || it->second.size() != size) {
      fail(std::string("a record lacks its '") + name + "' field" + cut);
    }
    return reinterpret_cast<const std::uint8_t*>(it->second.data());
  };
  const auto op = [&](const Record& r) { return *field(r, "op", 1); };

  char magic[kMagicSize];
  if (file_size_ < kMagicSize) fail("is not a ROS bag (too short)");
  file_.seekg(0);
  file_.read(magic, kMagicSize);
  if (!file_) fail("cannot be read");
  if (std::memcmp(magic, kMagic, kMagicSize) != 0) {
    if (std::memcmp(magic, "#ROSBAG V", 9) == 0) {
      fail("is a ROS bag of another format version (" + std::string(magic + 9, magic + kMagicSize - 1) +
           "); only 2.0 is read: `rosbag fix` converts old ones");
    }
    fail("is not a ROS bag (no '#ROSBAG V2.0' line)");
  }
  const Record header = record_at(kMagicSize, false, nullptr);
  if (op(header) != kOpBagHeader) fail("has no bag header record" + cut);
  const std::uint64_t index_position = u64(field(header, "index_pos", 8));
  const std::uint32_t connection_count = u32(field(header, "conn_count", 4));
  const std::uint32_t chunk_count = u32(field(header, "chunk_count", 4));
  if (index_position == 0 || index_position > file_size_) fail("has no index" + cut);

  std::uint64_t at = index_position;
  std::vector<std::uint8_t> data;
  for (std::uint32_t i = 0; i < connection_count; ++i) {
    const Record r = record_at(at, true, &data);
    if (op(r) != kOpConnection) fail("index: expected a connection record at byte " + std::to_string(at) + cut);
    BagConnection c;
    c.id = u32(field(r, "conn", 4));
    const auto topic = r.header.find("topic");
    if (topic == r.header.end()) fail("a connection record has no topic" + cut);
    c.topic = topic->second;
    Fields connection;
    if (!parse_fields(data.data(), data.size(), &connection)) fail("damaged connection header on " + c.topic + cut);
    c.type = connection["type"];
    c.md5sum = connection["md5sum"];
    connections_[c.id] = c;
    at = r.end;
  }
  for (std::uint32_t i = 0; i < chunk_count; ++i) {
    const Record r = record_at(at, true, &data);
    if (op(r) != kOpChunkInfo) fail("index: expected a chunk info record at byte " + std::to_string(at) + cut);
    Chunk chunk;
    chunk.position = u64(field(r, "chunk_pos", 8));
    chunk.start_ns = time_ns(field(r, "start_time", 8));
    const std::uint32_t count = u32(field(r, "count", 4));
    if (data.size() < static_cast<std::size_t>(count) * 8) fail("damaged chunk info record" + cut);
    for (std::uint32_t k = 0; k < count; ++k) chunk.counts[u32(&data[k * 8])] = u32(&data[k * 8 + 4]);
    if (chunk.position >= file_size_) fail("a chunk lies beyond the end of the file" + cut);
    chunks_.push_back(std::move(chunk));
    at = r.end;
  }
}

BagFile::~BagFile() = default;

std::map<std::string, std::size_t> BagFile::topic_counts() const {
  std::map<std::string, std::size_t> counts;
  for (const auto& [id, c] : connections_) counts[c.topic] += 0;
  for (const Chunk& chunk : chunks_) {
    for (const auto& [id, n] : chunk.counts) {
      const auto it = connections_.find(id);
      if (it != connections_.end()) counts[it->second.topic] += n;
    }
  }
  return counts;
}

std::map<std::string, std::string> BagFile::topic_types() const {
  std::map<std::string, std::string> types;
  for (const auto& [id, c] : connections_) types.emplace(c.topic, c.type);
  return types;
}

std::vector<BagEntry> BagFile::entries(const std::string& topic) {
  std::set<std::uint32_t> wanted;
  for (const auto& [id, c] : connections_) {
    if (c.topic == topic) wanted.insert(id);
  }
  std::vector<BagEntry> out;
  if (wanted.empty()) return out;
  const std::string cut = " (`rosbag reindex " + path_ + "` rebuilds the index)";
  std::vector<std::uint8_t> buffer;
  const auto read_at = [&](std::uint64_t position, std::size_t size) {
    if (position + size > file_size_) fail("an index record runs past the end of the file" + cut);
    buffer.resize(size);
    file_.clear();
    file_.seekg(static_cast<std::streamoff>(position));
    file_.read(reinterpret_cast<char*>(buffer.data()), static_cast<std::streamsize>(size));
    if (!file_) fail("read error at byte " + std::to_string(position));
  };
  // Skips one record at `position`; its header fields and data when asked.
  const auto next_record = [&](std::uint64_t position, Fields* fields, std::vector<std::uint8_t>* data) {
    read_at(position, 4);
    const std::uint32_t header_size = u32(buffer.data());
    if (header_size > kMaxHeaderBytes) fail("damaged record at byte " + std::to_string(position) + cut);
    read_at(position + 4, header_size + 4);
    const std::uint32_t data_size = u32(buffer.data() + header_size);
    if (fields && !parse_fields(buffer.data(), header_size, fields)) {
      fail("damaged record header at byte " + std::to_string(position) + cut);
    }
    const std::uint64_t data_position = position + 8 + header_size;
    if (data) {
      read_at(data_position, data_size);
      data->swap(buffer);
    }
    return data_position + data_size;
  };
  std::vector<std::uint8_t> data;
  for (std::uint32_t k = 0; k < chunks_.size(); ++k) {
    const Chunk& chunk = chunks_[k];
    bool any = false;
    for (std::uint32_t id : wanted) any = any || chunk.counts.count(id) > 0;
    if (!any) continue;
    // A chunk record is followed by one index record per connection in it.
    std::uint64_t at = next_record(chunk.position, nullptr, nullptr);
    for (std::size_t i = 0; i < chunk.counts.size(); ++i) {
      Fields fields;
      at = next_record(at, &fields, &data);
      const auto op = fields.find("op");
      const auto conn = fields.find("conn");
      const auto count = fields.find("count");
      if (op == fields.end() || op->second.size() != 1 || static_cast<std::uint8_t>(op->second[0]) != kOpIndexData ||
          conn == fields.end() || conn->second.size() != 4 || count == fields.end() || count->second.size() != 4) {
        fail("expected an index record after the chunk at byte " + std::to_string(chunk.position) + cut);
      }
      const std::uint32_t id = u32(reinterpret_cast<const std::uint8_t*>(conn->second.data()));
      const std::uint32_t n = u32(reinterpret_cast<const std::uint8_t*>(count->second.data()));
      if (data.size() < static_cast<std::size_t>(n) * 12) fail("damaged index record" + cut);
      if (!wanted.count(id)) continue;
      for (std::uint32_t m = 0; m < n; ++m) {
        out.push_back({time_ns(&data[m * 12]), k, u32(&data[m * 12 + 8]), id});
      }
    }
  }
  std::sort(out.begin(), out.end(), [](const BagEntry& a, const BagEntry& b) {
    return std::tie(a.time_ns, a.chunk, a.offset) < std::tie(b.time_ns, b.chunk, b.offset);
  });
  return out;
}

void BagFile::load_chunk(std::uint32_t index) {
  if (loaded_chunk_ == static_cast<std::int64_t>(index)) return;
  loaded_chunk_ = -1;
  const std::uint64_t position = chunks_.at(index).position;
  const std::string damaged = "the chunk at byte " + std::to_string(position);
  std::uint8_t length[4];
  file_.clear();
  file_.seekg(static_cast<std::streamoff>(position));
  file_.read(reinterpret_cast<char*>(length), 4);
  if (!file_) fail(damaged + " cannot be read");
  const std::uint32_t header_size = u32(length);
  if (header_size > kMaxHeaderBytes || position + 8 + header_size > file_size_) fail(damaged + " is damaged");
  std::vector<std::uint8_t> header(header_size);
  file_.read(reinterpret_cast<char*>(header.data()), header_size);
  file_.read(reinterpret_cast<char*>(length), 4);
  Fields fields;
  if (!file_ || !parse_fields(header.data(), header.size(), &fields)) fail(damaged + " is damaged");
  const std::uint32_t data_size = u32(length);
  if (position + 8 + header_size + data_size > file_size_) fail(damaged + " runs past the end of the file");
  const auto size_field = fields.find("size");
  if (size_field == fields.end() || size_field->second.size() != 4) fail(damaged + " has no size");
  const std::uint32_t size = u32(reinterpret_cast<const std::uint8_t*>(size_field->second.data()));
  // rosbag writes chunks of about 768 kB; a size far beyond is damage, not a
  // reason to allocate gigabytes.
  if (size > kMaxChunkBytes) fail(damaged + ": it claims " + std::to_string(size) + " bytes");
  const std::string compression = fields.count("compression") ? fields["compression"] : "none";
  if (compression == "none") {
    if (data_size != size) fail(damaged + ": its size disagrees with its data");
    chunk_data_.resize(size);
    file_.read(reinterpret_cast<char*>(chunk_data_.data()), size);
    if (!file_) fail(damaged + " cannot be read");
  } else {
    std::vector<std::uint8_t> packed(data_size);
    file_.read(reinterpret_cast<char*>(packed.data()), data_size);
    if (!file_) fail(damaged + " cannot be read");
    chunk_data_.resize(size);
    if (compression == "bz2") {
      unsigned int out = size;
      // small = 1: bzip2's low-memory decoder (about 2.5 bytes a block byte
      // instead of 4.5); the bags here are a few MB, the time is not felt.
      const int rc = BZ2_bzBuffToBuffDecompress(reinterpret_cast<char*>(chunk_data_.data()), &out,
                                                reinterpret_cast<char*>(packed.data()), data_size, 1, 0);
      if (rc != BZ_OK || out != size) fail(damaged + ": bz2 data is damaged (code " + std::to_string(rc) + ")");
    } else if (compression == "lz4") {
      unsigned int out = size;
      const int rc = roslz4_buffToBuffDecompress(reinterpret_cast<char*>(packed.data()), data_size,
                                                 reinterpret_cast<char*>(chunk_data_.data()), &out);
      if (rc != ROSLZ4_OK || out != size) fail(damaged + ": lz4 data is damaged (code " + std::to_string(rc) + ")");
    } else {
      fail(damaged + " uses an unknown compression '" + compression + "'");
    }
  }
  loaded_chunk_ = index;
}

std::uint8_t* BagFile::message_data(const BagEntry& entry, std::uint32_t* size) {
  load_chunk(entry.chunk);
  const std::string damaged = "the message at offset " + std::to_string(entry.offset) + " of chunk " +
                              std::to_string(entry.chunk) + " is damaged";
  const std::size_t n = chunk_data_.size();
  std::size_t at = entry.offset;
  if (at + 4 > n) fail(damaged);
  const std::uint32_t header_size = u32(&chunk_data_[at]);
  if (header_size > n - at - 4 || n - at - 4 - header_size < 4) fail(damaged);
  Fields fields;
  if (!parse_fields(&chunk_data_[at + 4], header_size, &fields)) fail(damaged);
  const auto op = fields.find("op");
  if (op == fields.end() || op->second.size() != 1 || static_cast<std::uint8_t>(op->second[0]) != kOpMessageData) {
    fail(damaged + " (not a message record)");
  }
  at += 4 + header_size;
  *size = u32(&chunk_data_[at]);
  at += 4;
  if (*size > n - at) fail(damaged + " (runs past its chunk)");
  return &chunk_data_[at];
}

}  // namespace flock_slam::ros_bridge
