#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "../sim_scan.h"
#include "../test_util.h"
#include "flock_slam/common/random.h"
#include "flock_slam/filter/correlation_filter.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/sim/simulator.h"
#include "flock_slam/sim/world.h"

namespace flock_slam::filter {
namespace {

using geometry::Pose2;

TEST(Pearson, HandComputedValues) {
  EXPECT_NEAR(pearson({1, 2, 3, 4}, {2, 4, 6, 8}), 1.0, 1e-12);
  EXPECT_NEAR(pearson({1, 2, 3, 4}, {4, 3, 2, 1}), -1.0, 1e-12);
  EXPECT_NEAR(pearson({1, 2, 3}, {1, 3, 2}), 0.5, 1e-12);
  EXPECT_NEAR(pearson({1, 2, 3, 4, 5}, {2, 1, 4, 3, 5}), 0.8, 1e-12);
  EXPECT_DOUBLE_EQ(pearson({2, 2, 2}, {2, 2, 2}), 1.0);  // constant and equal
  EXPECT_DOUBLE_EQ(pearson({2, 2, 2}, {1, 2, 3}), 0.0);
  EXPECT_THROW(pearson({1, 2}, {1, 2, 3}), std::invalid_argument);
}

geometry::LaserScan hand_scan() {
  // Four beams over 90 degrees: ranges 1, 2, 3, 3.5 m; limits [0.1, 4).
  return geometry::make_scan(1, "laser", -M_PI / 4, M_PI / 6, 0.1, 4.0, {1.0f, 2.0f, 3.0f, 3.5f}, Pose2());
}

TEST(Histogram, EachKindOnAHandMadeScan) {
  const geometry::LaserScan scan = hand_scan();
  EXPECT_EQ(make_histogram(scan, HistogramKind::kRangeCount, 2, 0.0), (std::vector<double>{1, 3}));
  EXPECT_EQ(make_histogram(scan, HistogramKind::kRangeMedian, 2, 0.0), (std::vector<double>{1, 3}));
  const auto mean = make_histogram(scan, HistogramKind::kAngleMean, 2, 0.0);
  EXPECT_NEAR(mean[0], 1.5, 1e-6);
  EXPECT_NEAR(mean[1], 3.25, 1e-6);
  const auto variance = make_histogram(scan, HistogramKind::kAngleVariance, 2, 0.0);
  EXPECT_NEAR(variance[0], 0.25, 1e-6);
  EXPECT_NEAR(variance[1], 0.0625, 1e-6);
  EXPECT_EQ(make_histogram(scan, HistogramKind::kRangeCount, 4, 0.0), (std::vector<double>{0, 1, 1, 2}));
  EXPECT_THROW(histogram_kind_from_string("angle_median"), std::invalid_argument);
  EXPECT_EQ(histogram_kind_from_string("range_median"), HistogramKind::kRangeMedian);
}

// A long empty corridor, 2 m wide, as a map: walls at y = 0 and y = 2.
io::MapImage corridor_image() { return flock_slam::testing::walled_rectangle(600, 40); }

class OfficeScans : public ::testing::Test {
 protected:
  geometry::LaserScan scan_at(const Pose2& pose) {
    return flock_slam::testing::simulated_scan(world_, lidar_, pose, &random_);
  }
  geometry::LaserScan corridor_scan(const Pose2& pose) {
    return flock_slam::testing::simulated_scan(corridor_world_, lidar_, pose, &random_);
  }
  std::vector<std::string> rules_over_one_view(FilterConfig config, double travel_m, double turn_rad);
  sim::World world_ = sim::World::load(flock_slam::testing::source_dir() + "/bags/worlds/office.yaml");
  sim::World corridor_world_{corridor_image()};
  sim::LidarConfig lidar_;
  common::Random random_{3};
  const Pose2 room_{8.0, 2.8, 2.0};       // inside a room of the office
  const Pose2 corridor_{10.0, 1.0, 0.0};  // in the long corridor, looking along it
};

TEST(BeamStride, ReadsAboutMaxBeamsOfAScan) {
  EXPECT_EQ(beam_stride(1040, 256), 4u);  // the simulated lidar: 260 beams read, 1 degree apart
  EXPECT_EQ(beam_stride(1024, 256), 4u);
  EXPECT_EQ(beam_stride(361, 256), 1u);   // a Freiburg log's SICK: every beam
  EXPECT_EQ(beam_stride(100, 512), 1u);
  EXPECT_EQ(beam_stride(1040, 0), 1u);    // 0: every beam, as the thesis
  EXPECT_EQ(beam_stride(0, 256), 1u);
}

TEST_F(OfficeScans, AStridedHistogramIsTheHistogramOfTheThinnedScan) {
  const geometry::LaserScan full = scan_at(room_);
  ASSERT_EQ(full.beams.size(), 1040u);
  const std::size_t stride = beam_stride(full.beams.size(), kDefaultMaxBeams);
  geometry::LaserScan thinned = full;
  thinned.beams.clear();
  for (std::size_t i = 0; i < full.beams.size(); i += stride) thinned.beams.push_back(full.beams[i]);
  std::vector<double> strided;
  for (const HistogramKind kind : {HistogramKind::kRangeCount, HistogramKind::kRangeMedian}) {
    make_histogram(full, kind, 30, 0.0, &strided, stride);
    EXPECT_EQ(strided, make_histogram(thinned, kind, 30, 0.0)) << to_string(kind);
  }
  // An odd number of beams read (every third of 1040: 347), for the two
  // interleaved tallies' last beam.
  geometry::LaserScan thirds = full;
  thirds.beams.clear();
  for (std::size_t i = 0; i < full.beams.size(); i += 3) thirds.beams.push_back(full.beams[i]);
  ASSERT_EQ(thirds.beams.size() % 2, 1u);
  make_histogram(full, HistogramKind::kRangeCount, 30, 0.0, &strided, 3);
  EXPECT_EQ(strided, make_histogram(thirds, HistogramKind::kRangeCount, 30, 0.0));
  // Range counts from a quarter of the beams are about a quarter of the
  // counts and correlate with the full histogram as two scans of one view do.
  make_histogram(full, HistogramKind::kRangeCount, 30, 0.0, &strided, stride);
  EXPECT_GT(pearson(strided, make_histogram(full, HistogramKind::kRangeCount, 30, 0.0)), 0.99);
  // Angle bins: the default stride keeps the shape; a stride wider than a
  // quarter of a bin is narrowed to it, so no bin that has returns is left
  // without any.
  for (const HistogramKind kind : {HistogramKind::kAngleMean, HistogramKind::kAngleVariance}) {
    const std::vector<double> every = make_histogram(full, kind, 30, 0.0);
    make_histogram(full, kind, 30, 0.0, &strided, stride);
    EXPECT_GT(pearson(strided, every), 0.9) << to_string(kind);
    make_histogram(full, kind, 30, 0.0, &strided, 1000);
    std::vector<double> widest;
    make_histogram(full, kind, 30, 0.0, &widest, full.beams.size() / (4 * 30));
    EXPECT_EQ(strided, widest) << to_string(kind);
    for (int b = 0; b < 30; ++b) {
      if (kind == HistogramKind::kAngleMean && every[b] > 0.0) {
        EXPECT_GT(strided[b], 0.0) << "bin " << b;
      }
    }
  }
  EXPECT_THROW(make_histogram(full, HistogramKind::kRangeCount, 30, 0.0, &strided, 0), std::invalid_argument);
}

TEST_F(OfficeScans, IdenticalScansAreDroppedAndAMovedOrTurnedOneIsKept) {
  FilterConfig config;
  config.window = 3;
  CorrelationFilter filter(config);
  ASSERT_LT(std::abs(corridor_score(scan_at(room_), config.corridor.range_accuracy_m)), config.corridor.threshold);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(filter.decide(scan_at(room_)).rule, "window filling");
  const Decision same = filter.decide(scan_at(room_));
  EXPECT_FALSE(same.keep) << same.rule;
  EXPECT_EQ(same.rule, "correlated");
  EXPECT_GT(same.min_pair, 0.99);
  EXPECT_LE(same.common, same.min_pair);
  const Decision turned = filter.decide(scan_at(Pose2(room_.x(), room_.y(), room_.theta() + 0.35)));
  EXPECT_TRUE(turned.keep);
  EXPECT_EQ(turned.rule, "uncorrelated");
  EXPECT_LT(turned.min_pair, config.p_pair);
  const Decision moved = filter.decide(scan_at(room_ * Pose2(1.0, 0.3, 0.0)));
  EXPECT_TRUE(moved.keep) << moved.rule << " " << moved.min_pair;
}

// The window keeps max(window, max_window) histograms, lending the storage
// of the one that leaves to the next scan's: over many kept scans each
// decision must be the one against the last `window` kept scans' histograms,
// as a plain list of every kept histogram gives it; reset() empties it; a
// moved-from filter starts again empty.
TEST_F(OfficeScans, TheWindowHoldsTheLastKeptScans) {
  FilterConfig config;
  config.window = 3;
  config.max_window = 4;
  config.corridor.enabled = false;
  config.p_pair = 0.98;
  CorrelationFilter filter(config);
  std::vector<geometry::LaserScan> scans;
  for (int i = 0; i < 40; ++i) {  // pairs of one view, then a step on: some dropped, most kept
    const Pose2 pose(room_.x() + 0.05 * (i / 2), room_.y(), room_.theta() + 0.04 * (i / 2));
    scans.push_back(scan_at(pose));
  }
  const auto check = [&](CorrelationFilter& f) {
    std::vector<CentredHistogram> kept;
    int dropped = 0, compared = 0;
    for (const geometry::LaserScan& scan : scans) {
      std::vector<double> values;
      make_histogram(scan, config.kind, config.bins, config.max_range_m, &values,
                     beam_stride(scan.beams.size(), config.max_beams));
      const CentredHistogram h(values);
      const Decision d = f.decide(scan);
      if (kept.size() >= 3) {
        double min_pair = 1.0;
        for (std::size_t k = 0; k < 3; ++k) min_pair = std::min(min_pair, pearson(h, kept[kept.size() - 1 - k]));
        EXPECT_EQ(d.min_pair, min_pair) << "scan " << compared;
        ++compared;
      }
      if (d.keep) kept.push_back(h); else ++dropped;
    }
    EXPECT_GT(compared, 30);
    EXPECT_GT(dropped, 3);
    EXPECT_GT(kept.size(), 10u);  // more kept than the window's 4: histograms left it
  };
  check(filter);
  filter.reset();
  check(filter);
  CorrelationFilter moved = std::move(filter);
  check(moved);
  check(filter);  // NOLINT: moved from, and usable again
}

TEST_F(OfficeScans, ACorridorScanIsNeverDropped) {
  for (const int max_beams : {kDefaultMaxBeams, 0}) {  // a quarter of the beams read, and all of them
    SCOPED_TRACE("max_beams " + std::to_string(max_beams));
    FilterConfig config;
    config.window = 2;
    config.max_beams = max_beams;
    CorrelationFilter filter(config);
    const geometry::LaserScan first = corridor_scan(corridor_);
    EXPECT_GT(std::abs(corridor_score(first, config.corridor.range_accuracy_m, max_beams)), config.corridor.threshold);
    for (int i = 0; i < 20; ++i) {
      const Decision d = filter.decide(corridor_scan(corridor_));
      EXPECT_TRUE(d.keep);
      EXPECT_EQ(d.rule, i < config.window ? "window filling" : "corridor");
    }
    config.corridor.enabled = false;  // without the detector the same scans go
    CorrelationFilter plain(config);
    int dropped = 0;
    for (int i = 0; i < 20; ++i) dropped += plain.decide(corridor_scan(corridor_)).keep ? 0 : 1;
    EXPECT_GT(dropped, 10);
  }
  FilterConfig bad;
  bad.max_beams = -1;
  EXPECT_THROW(CorrelationFilter{bad}, std::invalid_argument);
}

TEST_F(OfficeScans, WidthTestFlagsACorridorAndNotTheOpenRoom) {
  double along = 0.0;
  // The 2 m corridor (1.9 m between its wall cells), looking along it.
  const geometry::LaserScan corridor = corridor_scan(Pose2(10.0, 1.0, 0.1));
  EXPECT_NEAR(corridor_width(corridor, &along), 1.9, 0.1);  // between the wall cells
  EXPECT_GT(along, 10.0);
  CorridorConfig config;
  config.threshold = 1.0;  // the score alone never flags
  EXPECT_FALSE(check_corridor(corridor, config).corridor) << "the width test is off by default";
  config.max_width_m = 2.5;
  const CorridorVerdict v = check_corridor(corridor, config);
  EXPECT_TRUE(v.corridor);
  EXPECT_STREQ(v.by, "width");
  // In the 8 x 8 m inner room of the office, clear of its table: no
  // narrow pair of opposite walls.
  const CorridorVerdict room = check_corridor(scan_at(Pose2(7.0, 12.5, 0.3)), config);
  EXPECT_FALSE(room.corridor) << room.width_m << " m wide, " << room.along_m << " m along";
  // No beams, no pair.
  geometry::LaserScan empty;
  EXPECT_TRUE(std::isinf(corridor_width(empty, &along)));
}

TEST_F(OfficeScans, DropLimitAndThresholds) {
  FilterConfig config;
  config.window = 2;
  config.max_consecutive_drops = 3;
  CorrelationFilter filter(config);
  std::vector<std::string> rules;
  for (int i = 0; i < 8; ++i) rules.push_back(filter.decide(scan_at(room_)).rule);
  EXPECT_EQ(rules, (std::vector<std::string>{"window filling", "window filling", "correlated", "correlated",
                                             "correlated", "drop limit", "correlated", "correlated"}));
  // P_common is the product of the pairs over the window: the same scans are
  // dropped just below the reached value and kept just above it.
  const std::vector<geometry::LaserScan> scans = {scan_at(room_), scan_at(room_),
                                                  scan_at(Pose2(room_.x(), room_.y(), room_.theta() + 0.01))};
  auto third = [&](const FilterConfig& c) {
    CorrelationFilter f(c);
    f.decide(scans[0]);
    f.decide(scans[1]);
    return f.decide(scans[2]);
  };
  config.max_consecutive_drops = 100;
  config.p_pair = config.p_common = 0.0;
  const Decision reached = third(config);
  ASSERT_FALSE(reached.keep);
  EXPECT_LE(reached.common, reached.min_pair);
  EXPECT_LT(reached.min_pair, 1.0);
  config.p_pair = reached.min_pair - 1e-9;
  config.p_common = reached.common - 1e-9;
  EXPECT_FALSE(third(config).keep);
  config.p_common = reached.common + 1e-9;
  EXPECT_EQ(third(config).rule, "uncorrelated");
  config.p_common = 0.0;
  config.p_pair = reached.min_pair + 1e-9;
  EXPECT_EQ(third(config).rule, "uncorrelated");
}

// Seven scans of one view while odometry reports `travel_m` and turns of
// `turn_rad`, alternately left and right, per scan: the rule for each.
std::vector<std::string> OfficeScans::rules_over_one_view(FilterConfig config, double travel_m, double turn_rad) {
  config.window = 2;
  config.max_consecutive_drops = 100;
  CorrelationFilter filter(config);
  std::vector<std::string> rules;
  for (int i = 0; i < 7; ++i) rules.push_back(filter.decide(scan_at(room_), travel_m, i % 2 ? turn_rad : -turn_rad).rule);
  return rules;
}

std::vector<std::string> third_drop_kept_by(const std::string& rule) {
  return {"window filling", "window filling", "correlated", "correlated", rule, "correlated", "correlated"};
}

bool never(const std::vector<std::string>& rules, const std::string& rule) {
  return std::find(rules.begin(), rules.end(), rule) == rules.end();
}

TEST_F(OfficeScans, TravelLimitKeepsAScanOnceOdometryMovedFarEnough) {
  FilterConfig config;
  config.max_travel_m = 0.25;
  // 0.1 m per scan: the third drop would put 0.3 m between kept scans.
  EXPECT_EQ(rules_over_one_view(config, 0.1, 0.0), third_drop_kept_by("travel limit"));
  EXPECT_TRUE(never(rules_over_one_view(config, 0.0, 1.0), "travel limit"));  // turning is not travel
  config.max_travel_m = 0.0;  // off: travel never keeps a scan
  EXPECT_TRUE(never(rules_over_one_view(config, 0.1, 0.0), "travel limit"));
  config.max_travel_m = -1.0;
  EXPECT_THROW(CorrelationFilter{config}, std::invalid_argument);
}

TEST_F(OfficeScans, TurnLimitKeepsAScanOnceOdometryTurnedFarEnough) {
  FilterConfig config;
  config.max_turn_rad = 0.25;
  // 0.1 rad per scan, left and right: magnitudes add up to 0.3 rad at the third drop.
  EXPECT_EQ(rules_over_one_view(config, 0.0, 0.1), third_drop_kept_by("turn limit"));
  EXPECT_TRUE(never(rules_over_one_view(config, 1.0, 0.0), "turn limit"));  // travel is not turning
  config.max_turn_rad = 0.0;
  EXPECT_TRUE(never(rules_over_one_view(config, 0.0, 0.1), "turn limit"));
  config.max_turn_rad = -0.1;
  EXPECT_THROW(CorrelationFilter{config}, std::invalid_argument);
}

TEST(WindowSize, FollowsTheTravelPerScan) {
  FilterConfig config;
  config.window = 0;
  CorrelationFilter filter(config);
  EXPECT_EQ(filter.window_size(), config.max_window);  // travel not known yet
  const geometry::LaserScan scan = hand_scan();
  filter.decide(scan, 0.022);
  EXPECT_EQ(filter.window_size(), 5);  // thesis §4.3: 0.022 m/scan -> k = 5
  CorrelationFilter slow(config);
  slow.decide(scan, 0.017);
  EXPECT_EQ(slow.window_size(), 9);  // 0.017 m/scan -> k = 9
  CorrelationFilter still(config);
  still.decide(scan, 0.001);
  EXPECT_EQ(still.window_size(), config.max_window);  // bounded
  config.window = 7;
  EXPECT_EQ(CorrelationFilter(config).window_size(), 7);
  config.bins = 1;
  EXPECT_THROW(CorrelationFilter{config}, std::invalid_argument);
}

TEST(CorrelationFilter, BadInputPassesThroughWithItsReason) {
  CorrelationFilter filter{FilterConfig()};
  const geometry::LaserScan empty = geometry::make_scan(1, "laser", 0, 0, 0.1, 30, {}, Pose2());
  const geometry::LaserScan no_returns =
      geometry::make_scan(2, "laser", -1, 0.01, 0.1, 30, std::vector<float>(100, INFINITY), Pose2());
  const geometry::LaserScan nans = geometry::make_scan(3, "laser", -1, 0.01, 0.1, 30, std::vector<float>(100, NAN), Pose2());
  for (const auto* scan : {&empty, &no_returns, &nans}) {
    const Decision d = filter.decide(*scan);
    EXPECT_TRUE(d.keep);
    EXPECT_NE(d.rule.find("too few valid returns"), std::string::npos);
  }
  EXPECT_EQ(corridor_score(empty, 0.03), 0.0);
  EXPECT_EQ(make_histogram(empty, HistogramKind::kAngleMean, 10, 0.0), std::vector<double>(10, 0.0));
}

}  // namespace
}  // namespace flock_slam::filter
