// The correlation scan filter (method.md §3, thesis chapter 4): drops a scan
// when its histogram correlates strongly (Pearson) with every scan in a
// window of recently accepted ones, unless the corridor detector says it is a
// corridor scan (the hardest for the matcher: never dropped). Sits in front
// of the matcher in the per-agent loop (slam::ScanFilterHook) or alone in
// scan_filter_node. Every decision carries the rule and the numbers behind it.
#pragma once

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "flock_slam/geometry/laser_scan.h"

namespace flock_slam::filter {

// The four histogram kinds of §4.1.
enum class HistogramKind {
  kRangeCount,     // points per range bin
  kRangeMedian,    // median range per range bin
  kAngleMean,      // mean range per angle bin
  kAngleVariance,  // range variance per angle bin
};

// Throws std::invalid_argument listing the valid names.
HistogramKind histogram_kind_from_string(const std::string& name);
const char* to_string(HistogramKind kind);

// Only valid returns count; `max_range_m` bounds the range bins (<= 0: the
// scan's range_max). Empty bins hold 0.
std::vector<double> make_histogram(const geometry::LaserScan& scan, HistogramKind kind, int bins, double max_range_m);
// The same into `histogram` (resized to `bins`), reusing its storage, from
// every stride-th beam only (angle bins: narrowed to n / (4 bins), so that
// a bin keeps at least 4 beams).
void make_histogram(const geometry::LaserScan& scan, HistogramKind kind, int bins, double max_range_m,
                    std::vector<double>* histogram, std::size_t stride = 1);

// How many beams apart the decision reads a scan of `beams` beams so that it
// reads about `max_beams` of them: floor(beams / max_beams), at least 1;
// max_beams <= 0: 1 (every beam).
std::size_t beam_stride(std::size_t beams, int max_beams);
// The filter's default: 256 beams read of a scan. A 1040-beam scan
// (0.26° apart) is read 1° apart; a Freiburg log's 361 beams are all read.
constexpr int kDefaultMaxBeams = 256;

// Pearson correlation (eq. 4.2). Two constant vectors correlate 1 when equal
// and 0 otherwise; vectors of different sizes throw std::invalid_argument.
double pearson(const std::vector<double>& a, const std::vector<double>& b);

// A histogram with what pearson() works out of it alone (its deviations from
// its mean and their sum of squares), so that a window of k histograms costs
// k dot products per scan instead of k means and deviations again.
struct CentredHistogram {
  std::vector<double> values;
  std::vector<double> deviations;
  double sum_sq = 0.0;
  CentredHistogram() = default;
  explicit CentredHistogram(std::vector<double> histogram);
  // Works deviations and sum_sq out of `values` again, in place.
  void centre();
};
// pearson(a.values, b.values), to the last bit.
double pearson(const CentredHistogram& a, const CentredHistogram& b);

struct CorridorConfig {
  bool enabled = true;
  double range_accuracy_m = 0.03;  // Δ, the lidar's maximum range error (eq. 4.9)
  double threshold = 0.5;          // |score| above this: a corridor
  // The width test, ORed with the score (> 0 enables it): walls closer than
  // this on two opposite sides, and open space beyond min_length_m along.
  double max_width_m = 0.0;
  double min_length_m = 3.0;
};

// The width test: over every pair of beams half a turn apart (angle φ and
// φ − π, both valid), the narrowest r(φ) + r(φ − π); `along_m` gets the
// longest range within ±10° of the axis across that pair (no return counts
// as open: range_max). Returns the width, or +inf when the field of view
// holds no such pair.
double corridor_width(const geometry::LaserScan& scan, double* along_m);

struct CorridorVerdict {
  double score = 0.0;  // corridor_score
  double width_m = 0.0;
  double along_m = 0.0;
  bool corridor = false;
  const char* by = "";  // "score" | "width"
};
// What corridor_score works out once per scan geometry: for each 1 cm range
// step up to 80 m, how many beams on r_next lies. The filter keeps one and
// rebuilds it only when the angular increment or the range accuracy changes.
class CorridorTable {
 public:
  const std::uint16_t* beams_for(double increment_rad, double range_accuracy_m);
  static constexpr double kStep_m = 0.01;
  static constexpr int kSteps = 8000;

 private:
  double increment_rad_ = -1.0, range_accuracy_m_ = -1.0;
  std::vector<std::uint16_t> beams_;
};
CorridorVerdict check_corridor(const geometry::LaserScan& scan, const CorridorConfig& config,
                               CorridorTable* table = nullptr,  // null: a table of its own
                               int max_beams = kDefaultMaxBeams);

// The corridor score of §4.4 in [-1, 1]: over the four angular quarters,
// sign(r_i − r_next) added in quarters 1 and 3 and subtracted in 2 and 4,
// divided by the number of points; r_next is the first beam at least α away,
// cos α = r / (r + 2Δ), so that sensor noise cannot flip the sign. The signs
// come from every beam_stride(n, max_beams)-th beam.
double corridor_score(const geometry::LaserScan& scan, double range_accuracy_m, int max_beams = kDefaultMaxBeams);

double corridor_score(const geometry::LaserScan& scan, double range_accuracy_m, CorridorTable* table,
                      int max_beams = kDefaultMaxBeams);

struct FilterConfig {
  HistogramKind kind = HistogramKind::kAngleMean;
  int bins = 30;
  int window = 5;               // k; 0 = automatic from the travel per scan (k = 27 / v², v in cm)
  int max_window = 30;          // bound on the automatic k
  double p_pair = 0.96;         // every pair must correlate at least this much ...
  double p_common = 0.8;        // ... and their product at least this much to drop
  int max_consecutive_drops = 10;
  // > 0: keep a scan once odometry has moved this far since the last kept
  // one, however well it correlates (at 5 Hz a straight corridor looks the
  // same scan after scan while the robot covers metres).
  double max_travel_m = 0.0;
  // > 0: the same for the heading: keep a scan once odometry has turned this
  // many radians (summed |Δθ|) since the last kept one.
  double max_turn_rad = 0.0;
  double max_range_m = 0.0;     // range bins up to this (<= 0: the scan's range_max)
  // The automatic window follows the travel per scan, smoothed: each scan's
  // travel enters the moving average with this weight.
  double travel_smoothing = 0.1;
  // > 0: a scan of more beams is read at every beam_stride(n, max_beams)-th
  // beam, for its histogram and its corridor signs; 0: every beam, as the
  // thesis does.
  int max_beams = kDefaultMaxBeams;
  CorridorConfig corridor;
};

struct Decision {
  bool keep = true;
  std::string rule;        // why: "window filling", "corridor", "uncorrelated", "correlated", ...
  double min_pair = 0.0;   // the smallest P_pair against the window
  double common = 0.0;     // P_common = Π P_pair
  double corridor = 0.0;   // the corridor score (worked out only for scans that would be dropped)
  int window = 0;          // the window size used
};

class CorrelationFilter {
 public:
  // Throws std::invalid_argument on an inconsistent configuration.
  explicit CorrelationFilter(const FilterConfig& config);

  // `travel_m` is how far the robot moved since the previous scan (for the
  // automatic window); negative when unknown. `turn_rad` is how far it
  // turned since the previous scan (its magnitude counts; 0 when unknown).
  Decision decide(const geometry::LaserScan& scan, double travel_m = -1.0, double turn_rad = 0.0);

  void reset();
  const FilterConfig& config() const { return config_; }
  int window_size() const;

 private:
  FilterConfig config_;
  CorridorTable corridor_table_;
  // The accepted histograms, newest last. The one that leaves the window
  // lends its storage to the next scan's (scratch_), so a decision does not
  // allocate its histogram.
  std::deque<CentredHistogram> window_;
  CentredHistogram scratch_;  // the scan being decided
  int consecutive_drops_ = 0;
  double travel_since_kept_m_ = 0.0;
  double turn_since_kept_rad_ = 0.0;
  double travel_per_scan_m_ = -1.0;  // running mean
};

}  // namespace flock_slam::filter
