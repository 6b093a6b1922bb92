// The map-decoder fuzz target's corpus (test/corpus/map_decoder/: seeds
// from flock_fuzz_corpus, and any input a fuzzing run found worth keeping)
// through the same entry the fuzzer calls: nothing crashes, and each seed
// named accept_* or reject_* gets that verdict.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "flock_slam/ros/dds/fuzz_entry.h"

namespace {

TEST(FuzzCorpus, EverySeedGetsItsVerdictAndNothingCrashes) {
  const std::filesystem::path dir = std::filesystem::path(FLOCK_SOURCE_DIR) / "test/corpus/map_decoder";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  int files = 0, accepted = 0, rejected = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(entry.path(), std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::string why;
    const bool ok = flock_slam::dds::fuzz_map_decoder(bytes.data(), bytes.size(), &why);
    const std::string name = entry.path().filename().string();
    ++files;
    if (name.rfind("accept_", 0) == 0) {
      EXPECT_TRUE(ok) << name << ": " << why;
      ++accepted;
    } else if (name.rfind("reject_", 0) == 0) {
      EXPECT_FALSE(ok) << name << " was accepted";
      ++rejected;
    }
  }
  EXPECT_GE(accepted, 4);
  EXPECT_GE(rejected, 10);
  EXPECT_GE(files, accepted + rejected);
}

TEST(FuzzCorpus, EveryPrefixOfAGoodEnvelopeIsRejectedCleanly) {
  const std::filesystem::path path = std::filesystem::path(FLOCK_SOURCE_DIR) / "test/corpus/map_decoder/accept_envelope_exchange";
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 100u);
  for (std::size_t n = 0; n < bytes.size(); n += 1 + n / 64) {
    std::string why;
    EXPECT_FALSE(flock_slam::dds::fuzz_map_decoder(bytes.data(), n, &why)) << n << " bytes accepted";
  }
}

}  // namespace
