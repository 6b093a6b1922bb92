// Occupancy cell models: the Transferable Belief Model cell (method.md §2.1)
// and the Bayes running-mean cell (thesis eq. 3.5) it is compared with. A
// grid (map/grid_map.h) is templated on the cell type; a string in the SLAM
// config chooses one (slam/agent.h).
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

namespace flock_slam::map {

// A mass function over {occupied, free}: occupied, free (empty) and unknown
// masses; the empty set's (conflict) mass is normalised away, so
// occupied + empty + unknown = 1.
struct Masses {
  double occupied = 0.0;
  double empty = 0.0;
  double unknown = 1.0;

  // Observation masses from a point probability p and a quality q:
  // (p·q, (1−p)·q, 1−q) as in the original vinySLAM configuration.
  static Masses from_probability(double p, double quality) {
    return {p * quality, (1.0 - p) * quality, 1.0 - quality};
  }
  // Classical occupancy probability, eq. 3.6: o + u·o/(o+e); 0.5 when
  // nothing is known.
  double probability() const {
    const double known = occupied + empty;
    return known > 0.0 ? occupied + unknown * occupied / known : 0.5;
  }
};

// Dempster's rule of combination with conflict normalisation (eq. 3.2–3.4).
// When the two are in total conflict (K = 1) the first is returned.
Masses combine(const Masses& a, const Masses& b);

// An observation made ready to be combined with many cells (the scan
// update's free observation is the same for every cell a scan's beams
// cross): eq. 3.2-3.4 with b fixed are o' = (o(b_o + b_u) + u b_o) / N and
// e' = (e(b_e + b_u) + u b_e) / N with N = 1 - o b_e - e b_o.
struct PreparedObservation {
  Masses masses;
  double keep_occupied = 1.0;  // b_o + b_u
  double keep_empty = 1.0;     // b_e + b_u
  // The TBM cell's raw state that combining with this observation leaves
  // unchanged (a cell saturated by it), found by iterating from the empty
  // cell; -1 when the fixed-point iteration does not settle.
  std::int32_t settled_occupied = -1;
  std::int32_t settled_empty = -1;
  // The TBM cell's states on the way there from unknown (a cell that has
  // only ever had this observation: free space): chain[i + 1] is what
  // combining chain[i] gives, each state as the arithmetic leaves it.
  // chain_by_empty[e] is 1 + the position of the chain's state with empty
  // mass e, when exactly one state that has a successor has it (0: none, or
  // not one), so that a cell on the way takes its next state from the table.
  struct State {
    std::uint16_t occupied = 0;
    std::uint16_t empty = 0;
    std::uint16_t probability = 32768;
  };
  std::vector<State> chain;
  std::vector<std::uint16_t> chain_by_empty;

  explicit PreparedObservation(const Masses& m);
};

// TBM cell: 6 bytes, masses as 16-bit fixed point (unknown = 1 − o − e)
// and the occupancy probability they imply, kept up to date for the scorer.
class TbmCell {
  friend struct PreparedObservation;

 public:
  static constexpr const char* kName = "tbm";

  Masses masses() const {
    Masses m;
    m.occupied = occupied_ * kScale;
    m.empty = empty_ * kScale;
    m.unknown = std::max(0.0, 1.0 - m.occupied - m.empty);
    return m;
  }
  void set(const Masses& m);
  void observe(const Masses& observation) { set(combine(masses(), observation)); }
  // The same combination (to rounding in the last bit of a double, far
  // below the 16-bit storage), without recomputing the cell when it is
  // already saturated by the observation.
  // A cell on the observation's chain from unknown (free space seen before
  // only as free) takes its next state from the chain: the same bits as the
  // arithmetic, which made the chain.
  void observe(const PreparedObservation& observation) {
    if (occupied_ == observation.settled_occupied && empty_ == observation.settled_empty) return;
    if (!observation.chain_by_empty.empty()) {
      const std::uint16_t at = observation.chain_by_empty[empty_];
      if (at != 0 && observation.chain[at - 1u].occupied == occupied_) {
        const PreparedObservation::State& next = observation.chain[at];
        occupied_ = next.occupied;
        empty_ = next.empty;
        probability_ = next.probability;
        return;
      }
    }
    combine_prepared(observation);
  }
  // The same combination worked out, never from the chain (for tests).
  void observe_computed(const PreparedObservation& observation) {
    if (occupied_ == observation.settled_occupied && empty_ == observation.settled_empty) return;
    combine_prepared(observation);
  }
  double probability() const { return probability_ * kScale; }
  // The occupancy probability in 16-bit fixed point (65535 = 1), for the scorer.
  std::uint16_t raw_probability() const { return probability_; }
  bool known() const { return occupied_ != 0 || empty_ != 0; }

  std::uint16_t raw_occupied() const { return occupied_; }
  std::uint16_t raw_empty() const { return empty_; }
  // Whether a stored pair is a mass function (occupied + free <= 1).
  static bool raw_valid(std::uint16_t occupied, std::uint16_t empty) {
    return static_cast<std::uint32_t>(occupied) + empty <= 65535u;
  }
  void set_raw(std::uint16_t occupied, std::uint16_t empty) {
    occupied_ = occupied;
    empty_ = empty;
    update_probability();
  }

 private:
  void update_probability();
  void combine_prepared(const PreparedObservation& observation);

  static constexpr double kScale = 1.0 / 65535.0;
  std::uint16_t occupied_ = 0;
  std::uint16_t empty_ = 0;
  std::uint16_t probability_ = 32768;  // 0.5: nothing known
};

// Bayes running mean of point occupancies (eq. 3.5): p_n = p_{n-1} + (p − p_{n-1})/n,
// with the observation's p = its masses' probability. 4 bytes: p as 16-bit
// fixed point and a saturating 16-bit count.
class BayesCell {
 public:
  static constexpr const char* kName = "bayes";

  void observe(const Masses& observation);
  void observe(const PreparedObservation& observation) { observe(observation.masses); }
  double probability() const { return count_ == 0 ? 0.5 : probability_ * kScale; }
  std::uint16_t raw_probability() const { return probability_; }  // 32768 until observed
  bool known() const { return count_ != 0; }
  Masses masses() const;

  std::uint16_t raw_occupied() const { return probability_; }
  std::uint16_t raw_empty() const { return count_; }
  static bool raw_valid(std::uint16_t, std::uint16_t) { return true; }  // any probability, any count
  void set_raw(std::uint16_t probability, std::uint16_t count) {
    probability_ = count == 0 ? 32768 : probability;
    count_ = count;
  }

 private:
  static constexpr double kScale = 1.0 / 65535.0;
  std::uint16_t probability_ = 32768;  // 0.5 until observed
  std::uint16_t count_ = 0;
};

}  // namespace flock_slam::map
