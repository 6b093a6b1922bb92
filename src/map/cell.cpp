#include "flock_slam/map/cell.h"

#include <cmath>

namespace flock_slam::map {
namespace {

std::uint16_t to_fixed(double value) {
  return static_cast<std::uint16_t>(std::clamp(value, 0.0, 1.0) * 65535.0 + 0.5);
}

}  // namespace

Masses combine(const Masses& a, const Masses& b) {
  const double conflict = a.occupied * b.empty + a.empty * b.occupied;
  const double normaliser = 1.0 - conflict;
  if (normaliser <= 1e-12) return a;
  Masses m;
  m.occupied = (a.occupied * b.occupied + a.occupied * b.unknown + a.unknown * b.occupied) / normaliser;
  m.empty = (a.empty * b.empty + a.empty * b.unknown + a.unknown * b.empty) / normaliser;
  m.unknown = a.unknown * b.unknown / normaliser;
  return m;
}

void TbmCell::set(const Masses& m) {
  occupied_ = to_fixed(m.occupied);
  // Rounding must not push o + e above 1.
  empty_ = std::min<std::uint16_t>(to_fixed(m.empty), static_cast<std::uint16_t>(65535 - occupied_));
  update_probability();
}

void TbmCell::update_probability() {
  probability_ = known() ? to_fixed(masses().probability()) : 32768;
}

void BayesCell::observe(const Masses& observation) {
  const double p = observation.probability();
  const double current = count_ == 0 ? 0.0 : probability_ * kScale;
  if (count_ < 65535) ++count_;
  probability_ = to_fixed(current + (p - current) / count_);
}

Masses BayesCell::masses() const {
  if (count_ == 0) return {};
  const double p = probability();
  return {p, 1.0 - p, 0.0};
}

}  // namespace flock_slam::map
