// The random source of the simulator and the Monte-Carlo matcher: a seeded
// 64-bit Mersenne Twister with its own uniform and Gaussian transforms, so
// that a seed gives the same numbers with any standard library
// (std::normal_distribution is not specified bit for bit).
#pragma once

#include <cstdint>
#include <random>

namespace flock_slam::common {

class Random {
 public:
  explicit Random(std::uint64_t seed) : engine_(seed) {}

  // Uniform in [0, 1), 53 random bits.
  double uniform() { return static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0); }

  // Standard normal by Box-Muller; the second value of each pair is kept.
  double gaussian();

  double gaussian(double std_dev) { return std_dev * gaussian(); }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace flock_slam::common
