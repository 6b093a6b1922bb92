// Writes the seed corpus of the map-decoder fuzz target into a directory
// (test/corpus/map_decoder/ is made with it: `make fuzz-corpus`). Names say
// what the decoder must do with each: accept_* or reject_*.
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "flock_slam/ros/dds/wire.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/ros/map_msg.h"

namespace {

using namespace flock_slam;

std::vector<std::uint8_t> cdr(const flock_dds::Envelope& e) { return dds::to_cdr(e); }

void write(const std::string& dir, const std::string& name, std::uint8_t door, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(dir + "/" + name, std::ios::binary);
  out.put(static_cast<char>(door));
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: flock_fuzz_corpus DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  map::GridMap<map::TbmCell> grid(0.05);
  for (int t = 0; t < 2; ++t) {  // two tiles with a wall and free space
    auto& tile = grid.mutable_tile(t, -t);
    for (int i = 0; i < map::GridMap<map::TbmCell>::kTileSize; ++i) {
      tile.cells[static_cast<std::size_t>(i)].set_raw(60000, 1000);
      tile.cells[static_cast<std::size_t>(i + 64)].set_raw(500, 50000);
    }
  }
  const std::vector<std::uint8_t> tbm = map::encode_map(grid);
  FlockExchange offer;
  offer.kind = FlockExchange::OFFER;
  offer.from_agent = "robot1";
  offer.to_agent = "robot2";
  offer.session = 3;
  offer.scan.scan.ranges = {1.0f, 2.0f, 3.0f};
  offer.map = ros_bridge::to_map_msg(grid, "robot1", 17, "robot1/map", ros::Time(100, 0));
  offer.conflict_boxes = {0, 0, 4, 4};
  offer.recent_points = {0.5f, -1.25f, 3.0f, 2.0f};
  const flock_dds::Envelope good = dds::wrap(dds::Kind::kExchange, offer, "robot1", "robot2", 1, 1);
  write(dir, "accept_envelope_exchange", 0, cdr(good));
  write(dir, "accept_payload_exchange", 1, dds::serialize_ros(offer));
  write(dir, "accept_tbm", 2, tbm);
  Rendezvous rendezvous;
  rendezvous.agent_a = "robot1";
  rendezvous.agent_b = "robot2";
  rendezvous.source = "command";
  write(dir, "accept_envelope_rendezvous", 0, cdr(dds::wrap(dds::Kind::kRendezvous, rendezvous, "robot1", "", 1, 2)));

  std::vector<std::uint8_t> wire = cdr(good);
  write(dir, "reject_envelope_cut", 0, std::vector<std::uint8_t>(wire.begin(), wire.begin() + static_cast<std::ptrdiff_t>(wire.size() / 2)));
  wire[wire.size() - 100] ^= 0x40;
  write(dir, "reject_envelope_bitflip", 0, wire);
  flock_dds::Envelope e = good;
  e.version(9);
  write(dir, "reject_envelope_version", 0, cdr(e));
  e = good;
  e.type_md5("0123456789abcdef0123456789abcdef");
  write(dir, "reject_envelope_definition", 0, cdr(e));
  std::vector<std::uint8_t> payload = dds::serialize_ros(offer);
  write(dir, "reject_payload_cut", 1, std::vector<std::uint8_t>(payload.begin(), payload.end() - 7));
  std::vector<std::uint8_t> longer = payload;
  longer.push_back(0);
  write(dir, "reject_payload_trailing", 1, longer);
  // Where the map's data lies in the payload (its length is the 4 bytes before it).
  const std::size_t data_at = static_cast<std::size_t>(
      std::search(payload.begin(), payload.end(), offer.map.data.begin(), offer.map.data.end()) - payload.begin());
  if (data_at < 4 || data_at + offer.map.data.size() > payload.size()) return 1;
  std::vector<std::uint8_t> hostile = payload;
  const std::size_t at = data_at - 4;
  hostile[at] = hostile[at + 1] = hostile[at + 2] = hostile[at + 3] = 0xFF;
  write(dir, "reject_payload_huge_array", 1, hostile);
  std::vector<std::uint8_t> bad_map = payload;
  bad_map[data_at + offer.map.data.size() - 100] ^= 0x01;  // a cell of the map: its checksum fails
  write(dir, "reject_payload_map_checksum", 1, bad_map);
  write(dir, "reject_tbm_cut", 2, std::vector<std::uint8_t>(tbm.begin(), tbm.begin() + 30));
  std::vector<std::uint8_t> masses = tbm;
  masses[masses.size() - 4 - 100] = 0xFF;  // cell masses above 1, checksum redone
  masses[masses.size() - 4 - 99] = 0xFF;
  masses[masses.size() - 4 - 98] = 0xFF;
  masses[masses.size() - 4 - 97] = 0xFF;
  const std::uint32_t crc = map::crc32(masses.data(), masses.size() - 4);
  for (int i = 0; i < 4; ++i) masses[masses.size() - 4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(crc >> (8 * i));
  write(dir, "reject_tbm_masses", 2, masses);
  map::GridMap<map::TbmCell> far(0.05);  // two tiles 2^20 tiles apart: a directory no robot can hold
  far.mutable_tile(0, 0).cells[0].set_raw(60000, 0);
  std::vector<std::uint8_t> far_tbm = map::encode_map(far);
  {
    // A second copy of the tile record, moved far away, and the counts and checksum redone.
    const std::size_t tile_bytes = 8 + static_cast<std::size_t>(map::GridMap<map::TbmCell>::kTileSize) *
                                           map::GridMap<map::TbmCell>::kTileSize * 4;
    std::vector<std::uint8_t> record(far_tbm.end() - 4 - static_cast<std::ptrdiff_t>(tile_bytes), far_tbm.end() - 4);
    const std::int32_t big = 1 << 20;
    for (int i = 0; i < 4; ++i) record[static_cast<std::size_t>(i)] = record[static_cast<std::size_t>(4 + i)] = static_cast<std::uint8_t>(big >> (8 * i));
    far_tbm.insert(far_tbm.end() - 4, record.begin(), record.end());
    const std::size_t count_at = far_tbm.size() - 4 - 2 * tile_bytes - 4;
    far_tbm[count_at] = 2;
    const std::uint32_t far_crc = map::crc32(far_tbm.data(), far_tbm.size() - 4);
    for (int i = 0; i < 4; ++i) far_tbm[far_tbm.size() - 4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(far_crc >> (8 * i));
  }
  write(dir, "reject_tbm_far_tiles", 2, far_tbm);
  write(dir, "reject_empty", 0, {});
  std::printf("flock_fuzz_corpus: seeds written to %s\n", dir.c_str());
  return 0;
}
