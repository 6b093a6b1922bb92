#include "flock_slam/ros/dds/fuzz_entry.h"

#include <vector>

#include "flock_slam/ros/dds/wire.h"
#include "flock_slam/map/map_file.h"

namespace flock_slam::dds {

bool fuzz_map_decoder(const std::uint8_t* data, std::size_t size, std::string* why) {
  if (size == 0) {
    *why = "empty input";
    return false;
  }
  const std::uint8_t door = data[0] % 3;
  const std::uint8_t* rest = data + 1;
  const std::size_t n = size - 1;
  WireLimits limits;
  limits.max_payload_bytes = std::size_t{16} << 20;
  try {
    if (door == 0) return receive_bytes(rest, n, limits, why) == Verdict::kAccepted;
    if (door == 1) {
      flock_dds::Envelope e;
      e.magic(kWireMagic);
      e.version(kWireVersion);
      e.kind(static_cast<std::uint8_t>(Kind::kExchange));
      e.type_md5(ros::message_traits::md5sum<flock_slam::FlockExchange>());
      e.sender("fuzz");
      e.payload(std::vector<std::uint8_t>(rest, rest + n));
      e.payload_size(static_cast<std::uint32_t>(n));
      e.crc32(map::crc32(rest, n));
      const std::vector<std::uint8_t> wire = to_cdr(e);
      return receive_bytes(wire.data(), wire.size(), limits, why) == Verdict::kAccepted;
    }
    map::GridMap<map::TbmCell> grid(0.05);
    map::decode_map(std::vector<std::uint8_t>(rest, rest + n), &grid);
    return true;
  } catch (const std::exception& error) {
    *why = error.what();
    return false;
  }
}

}  // namespace flock_slam::dds
