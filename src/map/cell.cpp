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

PreparedObservation::PreparedObservation(const Masses& m)
    : masses(m), keep_occupied(m.occupied + m.unknown), keep_empty(m.empty + m.unknown) {
  // Repeated observation drives a cell to a raw state it no longer leaves:
  // found once here, so that the scan update can skip such cells (the
  // cells near the robot, crossed by every scan's beams).
  TbmCell cell;
  constexpr int kMaxIterations = 1 << 16;
  chain.push_back({cell.occupied_, cell.empty_, cell.probability_});
  for (int i = 0; i < kMaxIterations; ++i) {
    const std::uint16_t o = cell.raw_occupied(), e = cell.raw_empty();
    cell.combine_prepared(*this);
    if (cell.raw_occupied() == o && cell.raw_empty() == e) {
      settled_occupied = o;
      settled_empty = e;
      break;
    }
    chain.push_back({cell.occupied_, cell.empty_, cell.probability_});
  }
  // Every state but the last has its successor on the chain; index those by
  // their empty mass, where it names one state alone.
  constexpr std::uint16_t kShared = 0xFFFF;
  if (chain.size() < 2 || chain.size() >= kShared) {
    chain.clear();
    return;
  }
  chain_by_empty.assign(65536, 0);
  for (std::size_t i = 0; i + 1 < chain.size(); ++i) {
    std::uint16_t& at = chain_by_empty[chain[i].empty];
    at = at == 0 ? static_cast<std::uint16_t>(i + 1) : kShared;
  }
  for (std::uint16_t& at : chain_by_empty) {
    if (at == kShared) at = 0;
  }
}

void TbmCell::combine_prepared(const PreparedObservation& b) {
  const double o = occupied_ * kScale, e = empty_ * kScale;
  const double u = std::max(0.0, 1.0 - o - e);
  const double normaliser = 1.0 - (o * b.masses.empty + e * b.masses.occupied);
  if (normaliser <= 1e-12) return;  // total conflict: the cell stays (as combine())
  const double inverse = 1.0 / normaliser;
  const std::uint16_t occupied = to_fixed((o * b.keep_occupied + u * b.masses.occupied) * inverse);
  const std::uint16_t empty = std::min<std::uint16_t>(to_fixed((e * b.keep_empty + u * b.masses.empty) * inverse),
                                                      static_cast<std::uint16_t>(65535 - occupied));
  if (occupied == occupied_ && empty == empty_) return;
  occupied_ = occupied;
  empty_ = empty;
  update_probability();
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
