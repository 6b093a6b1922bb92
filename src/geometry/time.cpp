#include "flock_slam/geometry/time.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace flock_slam::geometry {

StampNs from_seconds(double seconds) {
  return static_cast<StampNs>(std::llround(seconds * 1e9));
}

std::string format_stamp(StampNs stamp_ns) {
  const bool negative = stamp_ns < 0;
  const std::uint64_t magnitude =
      negative ? static_cast<std::uint64_t>(-(stamp_ns + 1)) + 1 : static_cast<std::uint64_t>(stamp_ns);
  char buffer[48];
  std::snprintf(buffer, sizeof(buffer), "%s%llu.%09llu", negative ? "-" : "",
                static_cast<unsigned long long>(magnitude / kNsPerSecond),
                static_cast<unsigned long long>(magnitude % kNsPerSecond));
  return buffer;
}

StampNs parse_stamp(const std::string& text) {
  std::size_t i = 0;
  bool negative = false;
  if (i < text.size() && (text[i] == '-' || text[i] == '+')) {
    negative = text[i] == '-';
    ++i;
  }
  std::int64_t seconds = 0;
  std::size_t integer_digits = 0;
  while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i]))) {
    if (seconds > 9000000000LL) throw std::invalid_argument("time stamp out of range: '" + text + "'");
    seconds = seconds * 10 + (text[i] - '0');
    ++i;
    ++integer_digits;
  }
  std::int64_t fraction_ns = 0;
  std::size_t fraction_digits = 0;
  if (i < text.size() && text[i] == '.') {
    ++i;
    std::int64_t scale = kNsPerSecond / 10;
    bool round_up = false;
    while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i]))) {
      if (fraction_digits < 9) {
        fraction_ns += (text[i] - '0') * scale;
        scale /= 10;
      } else if (fraction_digits == 9) {
        round_up = text[i] >= '5';
      }
      ++i;
      ++fraction_digits;
    }
    if (round_up) ++fraction_ns;
  }
  if (i != text.size() || integer_digits + fraction_digits == 0) {
    throw std::invalid_argument("not a time stamp: '" + text + "'");
  }
  const StampNs value = seconds * kNsPerSecond + fraction_ns;
  return negative ? -value : value;
}

}  // namespace flock_slam::geometry
