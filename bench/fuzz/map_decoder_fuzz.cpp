// libFuzzer target for the receiving side of the flock: DDS envelopes, the
// ROS decoding of their payloads and the TBM map decoder
// (dds/fuzz_entry.h). Built and run by `make fuzz` (clang, ASan + UBSan).
#include <cstddef>
#include <cstdint>
#include <string>

#include "flock_slam/ros/dds/fuzz_entry.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string why;
  (void)flock_slam::dds::fuzz_map_decoder(data, size, &why);
  return 0;
}
