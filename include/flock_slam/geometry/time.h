// Time stamps of the core: signed nanoseconds since the epoch of the data
// source (ROS time for bags). Integers, so stamps survive a round trip through
// files exactly and compare without tolerance where the data allows it.
#pragma once

#include <cstdint>
#include <string>

namespace flock_slam::geometry {

using StampNs = std::int64_t;

constexpr StampNs kNsPerSecond = 1000000000LL;

inline double to_seconds(StampNs stamp_ns) { return static_cast<double>(stamp_ns) * 1e-9; }

// Rounds to the nearest nanosecond.
StampNs from_seconds(double seconds);

// "sec.nnnnnnnnn", exact (no floating point on the way).
std::string format_stamp(StampNs stamp_ns);

// Parses a decimal "sec[.fraction]" string exactly (up to 9 fractional
// digits, further digits rounded). Throws std::invalid_argument on garbage.
StampNs parse_stamp(const std::string& text);

}  // namespace flock_slam::geometry
