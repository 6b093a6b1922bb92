// One input of the map-decoder fuzz target (bench/fuzz/map_decoder_fuzz.cpp,
// `make fuzz`) and of its corpus test: the first byte picks the door, the
// rest is what comes through it.
//   0: raw bytes off the DDS wire (a CDR envelope): receive_bytes()
//   1: a payload, wrapped here in an envelope with a right checksum, so the
//      ROS decoding of a FlockExchange and the map decoder are reached
//   2: a .tbm map file's bytes: map::decode_map()
// Returns whether the input was accepted; never throws for any input.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace flock_slam::dds {

bool fuzz_map_decoder(const std::uint8_t* data, std::size_t size, std::string* why);

}  // namespace flock_slam::dds
