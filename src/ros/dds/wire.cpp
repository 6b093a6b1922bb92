#include "flock_slam/ros/dds/wire.h"

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>

#include "flock_slam/map/map_file.h"
#include "flock_slam/ros/map_msg.h"

namespace flock_slam::dds {

const char* to_string(Kind kind) {
  switch (kind) {
    case Kind::kRendezvous: return "rendezvous";
    case Kind::kExchange: return "exchange";
    case Kind::kMergeReport: return "merge report";
    case Kind::kPresence: return "presence";
  }
  return "?";
}

const char* to_string(Verdict verdict) {
  switch (verdict) {
    case Verdict::kAccepted: return "accepted";
    case Verdict::kTruncated: return "truncated";
    case Verdict::kOversized: return "oversized";
    case Verdict::kWrongVersion: return "wrong version";
    case Verdict::kCorrupted: return "corrupted";
    case Verdict::kUnknownKind: return "unknown kind";
  }
  return "?";
}

namespace {

const char* md5_of(Kind kind) {
  switch (kind) {
    case Kind::kRendezvous: return ros::message_traits::md5sum<flock_slam::Rendezvous>();
    case Kind::kExchange: return ros::message_traits::md5sum<flock_slam::FlockExchange>();
    case Kind::kMergeReport: return ros::message_traits::md5sum<flock_slam::MergeReport>();
    case Kind::kPresence: return ros::message_traits::md5sum<flock_slam::Presence>();
  }
  return "";
}

}  // namespace

template <typename M>
flock_dds::Envelope wrap(Kind kind, const M& message, const std::string& sender, const std::string& target,
                         std::uint64_t nonce, std::uint64_t seq) {
  flock_dds::Envelope e;
  e.magic(kWireMagic);
  e.version(kWireVersion);
  e.kind(static_cast<std::uint8_t>(kind));
  e.type_md5(ros::message_traits::md5sum<M>());
  e.sender(sender);
  e.target(target);
  e.link_nonce(nonce);
  e.seq(seq);
  std::vector<std::uint8_t> payload = serialize_ros(message);
  e.payload_size(static_cast<std::uint32_t>(payload.size()));
  e.crc32(map::crc32(payload.data(), payload.size()));
  e.payload(std::move(payload));
  return e;
}

template flock_dds::Envelope wrap(Kind, const flock_slam::Rendezvous&, const std::string&, const std::string&,
                                  std::uint64_t, std::uint64_t);
template flock_dds::Envelope wrap(Kind, const flock_slam::FlockExchange&, const std::string&, const std::string&,
                                  std::uint64_t, std::uint64_t);
template flock_dds::Envelope wrap(Kind, const flock_slam::MergeReport&, const std::string&, const std::string&,
                                  std::uint64_t, std::uint64_t);
template flock_dds::Envelope wrap(Kind, const flock_slam::Presence&, const std::string&, const std::string&,
                                  std::uint64_t, std::uint64_t);

Verdict check(const flock_dds::Envelope& e, const WireLimits& limits, std::string* why) {
  if (e.magic() != kWireMagic || e.version() != kWireVersion) {
    *why = e.magic() != kWireMagic ? "not a flock_slam envelope (magic " + std::to_string(e.magic()) + ")"
                                   : "wire version " + std::to_string(e.version()) + ", this build speaks " +
                                         std::to_string(kWireVersion);
    return Verdict::kWrongVersion;
  }
  if (e.kind() < static_cast<std::uint8_t>(Kind::kRendezvous) || e.kind() > static_cast<std::uint8_t>(Kind::kPresence)) {
    *why = "kind " + std::to_string(e.kind());
    return Verdict::kUnknownKind;
  }
  const char* expected = md5_of(static_cast<Kind>(e.kind()));
  if (e.type_md5() != expected) {
    *why = std::string("the ") + to_string(static_cast<Kind>(e.kind())) + " message definition differs (MD5 " +
           e.type_md5().substr(0, 64) + ", this build's " + expected + "): a robot built from another version";
    return Verdict::kWrongVersion;
  }
  if (e.payload_size() > limits.max_payload_bytes || e.payload().size() > limits.max_payload_bytes) {
    *why = std::to_string(std::max<std::size_t>(e.payload_size(), e.payload().size())) + " bytes, the limit is " +
           std::to_string(limits.max_payload_bytes);
    return Verdict::kOversized;
  }
  if (e.payload().size() != e.payload_size()) {
    *why = "declared " + std::to_string(e.payload_size()) + " bytes, carries " + std::to_string(e.payload().size());
    return Verdict::kTruncated;
  }
  if (map::crc32(e.payload().data(), e.payload().size()) != e.crc32()) {
    *why = "checksum mismatch";
    return Verdict::kCorrupted;
  }
  return Verdict::kAccepted;
}

Verdict accept(const flock_dds::Envelope& e, const WireLimits& limits, Decoded* out, std::string* why) {
  const Verdict verdict = check(e, limits, why);
  if (verdict != Verdict::kAccepted) return verdict;
  out->kind = static_cast<Kind>(e.kind());
  const std::uint8_t* data = e.payload().data();
  const std::size_t size = e.payload().size();
  try {
    switch (out->kind) {
      case Kind::kRendezvous: deserialize_ros(data, size, &out->rendezvous); break;
      case Kind::kExchange: deserialize_ros(data, size, &out->exchange); break;
      case Kind::kMergeReport: deserialize_ros(data, size, &out->report); break;
      case Kind::kPresence: deserialize_ros(data, size, &out->presence); break;
    }
  } catch (const std::exception& error) {
    *why = std::string("the payload does not decode as its kind (") + to_string(out->kind) + "): " + error.what();
    return Verdict::kCorrupted;
  }
  return Verdict::kAccepted;
}

std::vector<std::uint8_t> to_cdr(const flock_dds::Envelope& envelope) {
  std::vector<char> buffer(flock_dds::Envelope::getCdrSerializedSize(envelope) + 64);
  eprosima::fastcdr::FastBuffer fast(buffer.data(), buffer.size());
  eprosima::fastcdr::Cdr cdr(fast, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  cdr.serialize_encapsulation();
  envelope.serialize(cdr);
  return std::vector<std::uint8_t>(buffer.begin(), buffer.begin() + static_cast<std::ptrdiff_t>(cdr.getSerializedDataLength()));
}

Verdict receive_bytes(const std::uint8_t* data, std::size_t size, const WireLimits& limits, std::string* why) {
  flock_dds::Envelope envelope;
  try {
    if (size < 4) throw std::runtime_error("shorter than the encapsulation header");
    // The CDR encapsulation: byte 1 says the endianness (0 big, 1 little).
    eprosima::fastcdr::FastBuffer buffer(const_cast<char*>(reinterpret_cast<const char*>(data)), size);
    eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
    cdr.read_encapsulation();
    envelope.deserialize(cdr);
  } catch (const std::exception& error) {
    *why = std::string("not a CDR envelope: ") + error.what();
    return Verdict::kTruncated;
  }
  Decoded decoded;
  const Verdict verdict = accept(envelope, limits, &decoded, why);
  if (verdict != Verdict::kAccepted || decoded.kind != Kind::kExchange || decoded.exchange.map.data.empty()) {
    return verdict;
  }
  try {
    ros_bridge::MapMsgLimits map_limits;
    map_limits.resolution_m = decoded.exchange.map.resolution_m;  // the decoder alone: any cell size
    map_limits.max_bytes = limits.max_payload_bytes;
    (void)ros_bridge::from_map_msg(decoded.exchange.map, map_limits);
  } catch (const std::exception& error) {
    *why = std::string("bad map: ") + error.what();
    return Verdict::kCorrupted;
  }
  return Verdict::kAccepted;
}

}  // namespace flock_slam::dds
