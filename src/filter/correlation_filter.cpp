#include "flock_slam/filter/correlation_filter.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

namespace flock_slam::filter {
namespace {

using geometry::Beam;
using geometry::BeamStatus;

bool valid(const Beam& beam) { return beam.status == BeamStatus::kValid; }

}  // namespace

HistogramKind histogram_kind_from_string(const std::string& name) {
  if (name == "range_count") return HistogramKind::kRangeCount;
  if (name == "range_median") return HistogramKind::kRangeMedian;
  if (name == "angle_mean") return HistogramKind::kAngleMean;
  if (name == "angle_variance") return HistogramKind::kAngleVariance;
  throw std::invalid_argument("unknown histogram kind '" + name +
                              "' (valid: range_count, range_median, angle_mean, angle_variance)");
}

const char* to_string(HistogramKind kind) {
  switch (kind) {
    case HistogramKind::kRangeCount: return "range_count";
    case HistogramKind::kRangeMedian: return "range_median";
    case HistogramKind::kAngleMean: return "angle_mean";
    case HistogramKind::kAngleVariance: return "angle_variance";
  }
  return "?";
}

std::vector<double> make_histogram(const geometry::LaserScan& scan, HistogramKind kind, int bins, double max_range_m) {
  std::vector<double> histogram;
  make_histogram(scan, kind, bins, max_range_m, &histogram);
  return histogram;
}

std::size_t beam_stride(std::size_t beams, int max_beams) {
  if (max_beams <= 0) return 1;
  return std::max<std::size_t>(1, beams / static_cast<std::size_t>(max_beams));
}

void make_histogram(const geometry::LaserScan& scan, HistogramKind kind, int bins, double max_range_m,
                    std::vector<double>* out, std::size_t stride) {
  if (bins < 2) throw std::invalid_argument("a histogram needs at least 2 bins");
  if (stride < 1) throw std::invalid_argument("a histogram's beam stride must be >= 1");
  out->assign(static_cast<std::size_t>(bins), 0.0);
  double* histogram = out->data();
  const double max_range = max_range_m > 0.0 ? max_range_m : scan.range_max_m;
  const std::size_t n = scan.beams.size();
  if (n == 0) return;
  const double bins_per_metre = bins / max_range;
  if (kind == HistogramKind::kRangeCount) {
    // Two interleaved tallies: neighbouring beams mostly share a bin, and one
    // tally would make each increment wait for the previous one. On the
    // stack for the usual few dozen bins.
    constexpr int kStackBins = 128;
    int stack_tally[2 * kStackBins];
    std::vector<int> heap_tally;
    int* tally = stack_tally;
    if (bins > kStackBins) {
      heap_tally.assign(2 * static_cast<std::size_t>(bins), 0);
      tally = heap_tally.data();
    } else {
      std::fill(stack_tally, stack_tally + 2 * bins, 0);
    }
    const Beam* beams = scan.beams.data();
    const auto count = [&](const Beam& beam, int* into) {
      if (!valid(beam) || beam.range_m >= max_range) return;
      ++into[2 * static_cast<unsigned>(std::min(bins - 1, static_cast<int>(beam.range_m * bins_per_metre)))];
    };
    std::size_t i = 0;
    for (; i + stride < n; i += 2 * stride) {  // alternate beams into the two tallies
      count(beams[i], tally);
      count(beams[i + stride], tally + 1);
    }
    if (i < n) count(beams[i], tally);
    for (int b = 0; b < bins; ++b) histogram[b] = tally[2 * b] + tally[2 * b + 1];
    return;
  }
  if (kind == HistogramKind::kRangeMedian) {
    std::vector<std::vector<double>> ranges(bins);
    for (std::size_t i = 0; i < n; i += stride) {
      const Beam& beam = scan.beams[i];
      if (!valid(beam) || beam.range_m >= max_range) continue;
      ranges[std::min(bins - 1, static_cast<int>(beam.range_m * bins_per_metre))].push_back(beam.range_m);
    }
    for (int b = 0; b < bins; ++b) {
      std::vector<double>& r = ranges[b];
      if (r.empty()) continue;
      std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
      histogram[b] = r[r.size() / 2];
    }
    return;
  }
  // Angle bins: beam i falls in bin floor(i·bins / n), i.e. bin b holds
  // beams ceil(b·n/bins) .. ceil((b+1)·n/bins) − 1; of those, the multiples
  // of the stride, narrowed so that a bin keeps at least 4 beams (a mean or
  // a variance of fewer says little).
  const auto first_beam = [&](int b) { return (static_cast<std::size_t>(b) * n + bins - 1) / bins; };
  stride = std::min(stride, std::max<std::size_t>(1, n / (4 * static_cast<std::size_t>(bins))));
  for (int b = 0; b < bins; ++b) {
    const std::size_t first = (first_beam(b) + stride - 1) / stride * stride;
    const std::size_t last = first_beam(b + 1);
    double sum = 0.0, sum_sq = 0.0;
    int count = 0;
    for (std::size_t i = first; i < last; i += stride) {
      const Beam& beam = scan.beams[i];
      if (!valid(beam)) continue;
      sum += beam.range_m;
      sum_sq += beam.range_m * beam.range_m;
      ++count;
    }
    if (count == 0) continue;
    const double mean = sum / count;
    histogram[b] = kind == HistogramKind::kAngleMean ? mean : std::max(0.0, sum_sq / count - mean * mean);
  }
}

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("pearson: vectors of different sizes");
  const std::size_t n = a.size();
  if (n == 0) return 0.0;
  double mean_a = 0.0, mean_b = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    mean_a += a[i];
    mean_b += b[i];
  }
  mean_a /= n;
  mean_b /= n;
  double cov = 0.0, var_a = 0.0, var_b = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double da = a[i] - mean_a, db = b[i] - mean_b;
    cov += da * db;
    var_a += da * da;
    var_b += db * db;
  }
  if (var_a <= 0.0 || var_b <= 0.0) return a == b ? 1.0 : 0.0;
  return cov / std::sqrt(var_a * var_b);
}

CentredHistogram::CentredHistogram(std::vector<double> histogram) : values(std::move(histogram)) { centre(); }

void CentredHistogram::centre() {
  // The same operations in the same order as pearson(): the same bits.
  const std::size_t n = values.size();
  double mean = 0.0;
  for (std::size_t i = 0; i < n; ++i) mean += values[i];
  if (n > 0) mean /= n;
  deviations.resize(n);
  sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    deviations[i] = values[i] - mean;
    sum_sq += deviations[i] * deviations[i];
  }
}

double pearson(const CentredHistogram& a, const CentredHistogram& b) {
  if (a.values.size() != b.values.size()) throw std::invalid_argument("pearson: vectors of different sizes");
  if (a.values.empty()) return 0.0;
  double cov = 0.0;
  for (std::size_t i = 0; i < a.deviations.size(); ++i) cov += a.deviations[i] * b.deviations[i];
  if (a.sum_sq <= 0.0 || b.sum_sq <= 0.0) return a.values == b.values ? 1.0 : 0.0;
  return cov / std::sqrt(a.sum_sq * b.sum_sq);
}

const std::uint16_t* CorridorTable::beams_for(double increment_rad, double range_accuracy_m) {
  if (increment_rad != increment_rad_ || range_accuracy_m != range_accuracy_m_) {
    increment_rad_ = increment_rad;
    range_accuracy_m_ = range_accuracy_m;
    beams_.resize(kSteps + 1);
    for (int b = 0; b <= kSteps; ++b) {
      const double r = b * kStep_m;
      const double alpha = std::acos(r / (r + 2.0 * range_accuracy_m));
      beams_[b] = static_cast<std::uint16_t>(std::clamp(std::ceil(alpha / increment_rad - 1e-9), 1.0, 65535.0));
    }
  }
  return beams_.data();
}

double corridor_score(const geometry::LaserScan& scan, double range_accuracy_m, int max_beams) {
  CorridorTable table;
  return corridor_score(scan, range_accuracy_m, &table, max_beams);
}

double corridor_score(const geometry::LaserScan& scan, double range_accuracy_m, CorridorTable* corridor_table,
                      int max_beams) {
  const std::size_t n = scan.beams.size();
  if (n < 8) return 0.0;
  const double increment = std::abs(scan.beams[1].angle_rad - scan.beams[0].angle_rad);
  if (!(increment > 0.0)) return 0.0;
  // eq. 4.9: r_next is k beams on, the smallest k with k·increment >= α(r),
  // cos α = r / (r + 2Δ). k comes from a table over 1 cm range steps, each
  // entry taken at the step's lower end where α is largest, so the spacing
  // is never less than α (CorridorTable: kept while the geometry stays).
  constexpr double kStep = CorridorTable::kStep_m;
  constexpr int kSteps = CorridorTable::kSteps;
  const std::uint16_t* table = corridor_table->beams_for(increment, range_accuracy_m);
  // Quarters 1 and 3 (the even ones counting from 0) add, 2 and 4 subtract:
  // one loop per quarter, no branch on the sign.
  const std::size_t bounds[5] = {0, n / 4, n / 2, 3 * n / 4, n};
  const Beam* beams = scan.beams.data();
  // A sign from every stride-th beam (max_beams of them); r_next is still
  // the first valid beam at least α on, among all beams.
  const std::size_t stride = beam_stride(n, max_beams);
  int total = 0;
  int points = 0;
  for (int quarter = 0; quarter < 4; ++quarter) {
    int sum = 0, count = 0;
    const std::size_t end = bounds[quarter + 1];
    for (std::size_t i = bounds[quarter]; i < end; i += stride) {
      const Beam& beam = beams[i];
      if (!valid(beam)) continue;
      const double r = beam.range_m;
      const int step = static_cast<int>(r * (1.0 / kStep));
      for (std::size_t j = i + table[step < kSteps ? step : kSteps]; j < n; ++j) {
        if (!valid(beams[j])) continue;
        const double other = beams[j].range_m;
        sum += (r > other) - (r < other);
        ++count;
        break;
      }
    }
    total += quarter % 2 == 0 ? sum : -sum;
    points += count;
  }
  return points > 0 ? static_cast<double>(total) / points : 0.0;
}

double corridor_width(const geometry::LaserScan& scan, double* along_m) {
  *along_m = 0.0;
  const std::size_t n = scan.beams.size();
  if (n < 8) return std::numeric_limits<double>::infinity();
  const double increment = (scan.beams[n - 1].angle_rad - scan.beams[0].angle_rad) / static_cast<double>(n - 1);
  if (!(increment > 0.0)) return std::numeric_limits<double>::infinity();
  const auto half_turn = static_cast<std::size_t>(std::lround(M_PI / increment));
  if (half_turn >= n) return std::numeric_limits<double>::infinity();
  double best = std::numeric_limits<double>::infinity();
  std::size_t best_i = 0;
  for (std::size_t i = 0; i + half_turn < n; ++i) {
    const Beam& a = scan.beams[i];
    const Beam& b = scan.beams[i + half_turn];
    if (!valid(a) || !valid(b)) continue;
    const double w = a.range_m + b.range_m;
    if (w < best) {
      best = w;
      best_i = i;
    }
  }
  if (!std::isfinite(best)) return best;
  // The corridor's axis is a quarter turn from the pair, on either side.
  const auto quarter = static_cast<long>(half_turn / 2);
  const auto spread = static_cast<long>(std::lround((10.0 * M_PI / 180.0) / increment));
  for (const long centre : {static_cast<long>(best_i) + quarter, static_cast<long>(best_i) - quarter + static_cast<long>(half_turn)}) {
    for (long j = centre - spread; j <= centre + spread; ++j) {
      if (j < 0 || j >= static_cast<long>(n)) continue;
      const Beam& beam = scan.beams[static_cast<std::size_t>(j)];
      const double r = valid(beam) ? beam.range_m : beam.status == BeamStatus::kNoReturn ? scan.range_max_m : 0.0;
      *along_m = std::max(*along_m, r);
    }
  }
  return best;
}

CorridorVerdict check_corridor(const geometry::LaserScan& scan, const CorridorConfig& config, CorridorTable* table,
                               int max_beams) {
  CorridorVerdict v;
  v.score = table ? corridor_score(scan, config.range_accuracy_m, table, max_beams)
                  : corridor_score(scan, config.range_accuracy_m, max_beams);
  if (std::abs(v.score) > config.threshold) {
    v.corridor = true;
    v.by = "score";
  }
  if (config.max_width_m > 0.0) {
    v.width_m = corridor_width(scan, &v.along_m);
    if (!v.corridor && v.width_m < config.max_width_m && v.along_m >= config.min_length_m) {
      v.corridor = true;
      v.by = "width";
    }
  }
  return v;
}

CorrelationFilter::CorrelationFilter(const FilterConfig& config) : config_(config) {
  if (config_.bins < 2) throw std::invalid_argument("filter: bins must be >= 2");
  if (config_.window < 0) throw std::invalid_argument("filter: window must be >= 0 (0 = automatic)");
  if (config_.max_window < 1) throw std::invalid_argument("filter: max_window must be >= 1");
  if (!(config_.p_pair >= -1.0 && config_.p_pair <= 1.0) || !(config_.p_common >= -1.0 && config_.p_common <= 1.0)) {
    throw std::invalid_argument("filter: p_pair and p_common must be in [-1, 1]");
  }
  if (config_.max_consecutive_drops < 0) throw std::invalid_argument("filter: max_consecutive_drops must be >= 0");
  if (!(config_.max_travel_m >= 0.0)) throw std::invalid_argument("filter: max_travel_m must be >= 0 (0 = off)");
  if (!(config_.max_turn_rad >= 0.0)) throw std::invalid_argument("filter: max_turn_rad must be >= 0 (0 = off)");
  if (config_.max_beams < 0) throw std::invalid_argument("filter: max_beams must be >= 0 (0 = every beam)");
}

void CorrelationFilter::reset() {
  window_.clear();
  consecutive_drops_ = 0;
  travel_since_kept_m_ = 0.0;
  turn_since_kept_rad_ = 0.0;
  travel_per_scan_m_ = -1.0;
}

int CorrelationFilter::window_size() const {
  if (config_.window > 0) return config_.window;
  if (travel_per_scan_m_ <= 0.0) return config_.max_window;
  // §4.3: k = 27 / v², v the travel per scan in centimetres.
  const double v_cm = travel_per_scan_m_ * 100.0;
  // The thesis rounds down: 0.022 m/scan gives k = 5, 0.017 m/scan k = 9.
  return std::clamp(static_cast<int>(std::floor(27.0 / (v_cm * v_cm))), 1, config_.max_window);
}

Decision CorrelationFilter::decide(const geometry::LaserScan& scan, double travel_m, double turn_rad) {
  Decision decision;
  if (std::isfinite(turn_rad)) turn_since_kept_rad_ += std::abs(turn_rad);
  if (travel_m >= 0.0) {
    travel_since_kept_m_ += travel_m;
    const double a = config_.travel_smoothing;
    travel_per_scan_m_ = travel_per_scan_m_ < 0.0 ? travel_m : (1.0 - a) * travel_per_scan_m_ + a * travel_m;
  }
  decision.window = window_size();
  int valid_returns = 0;
  for (const Beam& beam : scan.beams) {
    if (valid(beam) && ++valid_returns == 2) break;
  }
  if (valid_returns < 2) {
    decision.rule = "too few valid returns: passed through unfiltered";
    return decision;
  }
  make_histogram(scan, config_.kind, config_.bins, config_.max_range_m, &scratch_.values,
                 beam_stride(scan.beams.size(), config_.max_beams));
  scratch_.centre();
  const auto accept = [&](const char* rule) {
    decision.keep = true;
    decision.rule = rule;
    consecutive_drops_ = 0;
    travel_since_kept_m_ = 0.0;
    turn_since_kept_rad_ = 0.0;
    window_.push_back(std::move(scratch_));
    while (static_cast<int>(window_.size()) > std::max(decision.window, config_.max_window)) {
      scratch_ = std::move(window_.front());  // its storage for the next scan's histogram
      window_.pop_front();
    }
    return decision;
  };
  if (static_cast<int>(window_.size()) < decision.window) return accept("window filling");
  decision.min_pair = 1.0;
  decision.common = 1.0;
  for (int k = 0; k < decision.window; ++k) {
    const double p = pearson(scratch_, window_[window_.size() - 1 - k]);
    decision.min_pair = std::min(decision.min_pair, p);
    decision.common *= p;
  }
  if (decision.min_pair < config_.p_pair || decision.common < config_.p_common) return accept("uncorrelated");
  // Only a scan about to be dropped needs the corridor detector: a corridor
  // scan is never dropped.
  if (config_.corridor.enabled) {
    const CorridorVerdict corridor = check_corridor(scan, config_.corridor, &corridor_table_, config_.max_beams);
    decision.corridor = corridor.score;
    if (corridor.corridor) return accept(corridor.by[0] == 's' ? "corridor" : "corridor (width)");
  }
  if (consecutive_drops_ >= config_.max_consecutive_drops) return accept("drop limit");
  if (config_.max_travel_m > 0.0 && travel_since_kept_m_ > config_.max_travel_m) return accept("travel limit");
  if (config_.max_turn_rad > 0.0 && turn_since_kept_rad_ > config_.max_turn_rad) return accept("turn limit");
  ++consecutive_drops_;
  decision.keep = false;
  decision.rule = "correlated";
  return decision;
}

}  // namespace flock_slam::filter
