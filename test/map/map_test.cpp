#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../test_util.h"
#include "flock_slam/map/cell.h"
#include "flock_slam/map/grid_map.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/map/scan_update.h"

namespace flock_slam::map {
namespace {

void expect_masses(const Masses& m, double o, double e, double u, double tol) {
  EXPECT_NEAR(m.occupied, o, tol);
  EXPECT_NEAR(m.empty, e, tol);
  EXPECT_NEAR(m.unknown, u, tol);
}

Masses random_masses(std::mt19937* rng) {
  std::uniform_real_distribution<double> d(0.0, 1.0);
  double a = d(*rng), b = d(*rng), c = d(*rng) + 0.05;
  const double s = a + b + c;
  return {a / s, b / s, c / s};
}

TEST(Tbm, ThesisTestVectors) {
  // method.md Table 3.1 and 3.2 (values given to two or three digits).
  expect_masses(combine({0.35, 0.25, 0.40}, {0.11, 0.31, 0.58}), 0.33, 0.40, 0.27, 0.005);
  expect_masses(combine({0.06, 0.90, 0.04}, {0.04, 0.90, 0.06}), 0.008, 0.99, 0.002, 0.0015);
}

TEST(Tbm, CombinationIsCommutativeAssociativeAndStaysADistribution) {
  std::mt19937 rng(3);
  for (int i = 0; i < 500; ++i) {
    const Masses a = random_masses(&rng), b = random_masses(&rng), c = random_masses(&rng);
    const Masses ab = combine(a, b), ba = combine(b, a);
    expect_masses(ab, ba.occupied, ba.empty, ba.unknown, 1e-12);
    const Masses left = combine(combine(a, b), c), right = combine(a, combine(b, c));
    expect_masses(left, right.occupied, right.empty, right.unknown, 1e-9);
    for (const Masses& m : {ab, left}) {
      EXPECT_GE(m.occupied, 0.0);
      EXPECT_GE(m.empty, 0.0);
      EXPECT_GE(m.unknown, 0.0);
      EXPECT_NEAR(m.occupied + m.empty + m.unknown, 1.0, 1e-9);
    }
  }
  // The vacuous mass function is the neutral element.
  const Masses a{0.2, 0.3, 0.5};
  expect_masses(combine(a, Masses{}), 0.2, 0.3, 0.5, 1e-12);
}

TEST(Tbm, Probability) {
  EXPECT_DOUBLE_EQ(Masses{}.probability(), 0.5);
  EXPECT_NEAR((Masses{0.3, 0.1, 0.6}).probability(), 0.3 + 0.6 * 0.75, 1e-12);
  EXPECT_NEAR((Masses{0.2, 0.8, 0.0}).probability(), 0.2, 1e-12);  // o/(o+e) without unknown
  EXPECT_NEAR(Masses::from_probability(0.95, 0.04).probability(), 0.95, 1e-12);
}

TEST(Tbm, AgreeingEvidenceReachesCertaintyAndAnOutlierBarelyMovesIt) {
  // method.md §2.1: DS combination reaches ~1 for agreeing evidence and
  // shrugs off an isolated miss, unlike the running mean.
  TbmCell tbm;
  BayesCell bayes;
  const Masses hit = Masses::from_probability(0.95, 0.5);
  for (int i = 0; i < 20; ++i) {
    tbm.observe(hit);
    bayes.observe(hit);
  }
  EXPECT_GT(tbm.masses().occupied, 0.99);
  EXPECT_NEAR(bayes.probability(), 0.95, 1e-3);
  const Masses miss = Masses::from_probability(0.01, 0.5);
  tbm.observe(miss);
  bayes.observe(miss);
  EXPECT_GT(tbm.probability(), 0.99);
  EXPECT_LT(bayes.probability(), 0.91);
}

TEST(Tbm, FixedPointCellStaysADistribution) {
  std::mt19937 rng(5);
  TbmCell cell;
  for (int i = 0; i < 2000; ++i) {
    cell.observe(random_masses(&rng));
    const Masses m = cell.masses();
    EXPECT_LE(m.occupied + m.empty, 1.0 + 1e-12);
    EXPECT_GE(m.unknown, 0.0);
  }
  EXPECT_EQ(sizeof(TbmCell), 6u);
  EXPECT_EQ(sizeof(BayesCell), 4u);
}

// The prepared combination (the scan update's free observation) is
// Dempster's rule: the same 16-bit cell as combine() to the last bit of
// storage, from any state; and the settled state it skips is one it leaves
// unchanged.
TEST(Tbm, PreparedObservationCombinesAsDempstersRule) {
  std::mt19937 rng(11);
  for (const Masses& obs : {Masses::from_probability(0.01, 0.003), Masses::from_probability(0.95, 0.04),
                            Masses{0.2, 0.5, 0.3}}) {
    const PreparedObservation prepared(obs);
    ASSERT_GE(prepared.settled_occupied, 0) << "repeated observation settles";
    for (int i = 0; i < 500; ++i) {
      TbmCell plain, fast;
      const Masses start = random_masses(&rng);
      plain.set(start);
      fast.set(start);
      for (int k = 0; k < 1 + i % 7; ++k) {
        plain.observe(obs);
        fast.observe(prepared);
      }
      EXPECT_LE(std::abs(plain.raw_occupied() - fast.raw_occupied()), 1);
      EXPECT_LE(std::abs(plain.raw_empty() - fast.raw_empty()), 1);
      EXPECT_LE(std::abs(plain.raw_probability() - fast.raw_probability()), 2);
    }
    TbmCell settled;
    settled.set_raw(static_cast<std::uint16_t>(prepared.settled_occupied),
                    static_cast<std::uint16_t>(prepared.settled_empty));
    TbmCell combined = settled;
    combined.observe(obs);
    EXPECT_EQ(combined.raw_occupied(), settled.raw_occupied());
    EXPECT_EQ(combined.raw_empty(), settled.raw_empty());
  }
}

// A cell on the prepared observation's chain from unknown takes its next
// state from the chain: bit for bit what the arithmetic gives, along the
// whole way to the settled state and in any mix with other observations
// (hits and blur knock a cell off the chain; the arithmetic takes over).
TEST(Tbm, PreparedChainIsTheArithmeticBitForBit) {
  std::mt19937 rng(5);
  for (const Masses& obs : {Masses::from_probability(0.01, 0.003), Masses::from_probability(0.01, 0.0015),
                            Masses{0.2, 0.5, 0.3}}) {
    const PreparedObservation prepared(obs);
    ASSERT_GE(prepared.chain.size(), 10u);
    ASSERT_EQ(prepared.chain_by_empty.size(), 65536u);
    TbmCell table, computed;
    for (std::size_t k = 0; k + 1 < prepared.chain.size() + 3; ++k) {
      table.observe(prepared);
      computed.observe_computed(prepared);
      ASSERT_EQ(table.raw_occupied(), computed.raw_occupied()) << k;
      ASSERT_EQ(table.raw_empty(), computed.raw_empty()) << k;
      ASSERT_EQ(table.raw_probability(), computed.raw_probability()) << k;
    }
    EXPECT_EQ(table.raw_occupied(), prepared.settled_occupied);
    EXPECT_EQ(table.raw_empty(), prepared.settled_empty);
    std::uniform_int_distribution<int> pick(0, 9);
    for (int run = 0; run < 200; ++run) {
      TbmCell a, b;
      for (int k = 0; k < 400; ++k) {
        const int what = pick(rng);
        if (what == 0) {  // a hit
          a.observe(Masses::from_probability(0.95, 0.04));
          b.observe(Masses::from_probability(0.95, 0.04));
        } else if (what == 1) {  // a state anywhere
          const Masses m = random_masses(&rng);
          a.set(m);
          b.set(m);
        } else {
          a.observe(prepared);
          b.observe_computed(prepared);
        }
        ASSERT_EQ(a.raw_occupied(), b.raw_occupied());
        ASSERT_EQ(a.raw_empty(), b.raw_empty());
        ASSERT_EQ(a.raw_probability(), b.raw_probability());
      }
    }
  }
}

TEST(Bayes, RunningMean) {
  BayesCell cell;
  EXPECT_FALSE(cell.known());
  EXPECT_DOUBLE_EQ(cell.probability(), 0.5);
  cell.observe({0.9, 0.1, 0.0});
  cell.observe({0.3, 0.7, 0.0});
  EXPECT_NEAR(cell.probability(), 0.6, 1e-4);
}

TEST(GridMap, GrowsInAllFourDirections) {
  GridMap<TbmCell> map(0.1);
  EXPECT_EQ(map.allocated_tiles(), 0u);
  EXPECT_FALSE(map.at(5, 5).known());
  const int far = 5000;  // 500 m away in each direction
  for (const auto& [x, y] : std::vector<std::pair<int, int>>{{0, 0}, {far, 0}, {-far, 0}, {0, far}, {0, -far}}) {
    map.mutable_at(x, y).observe({0.5, 0.1, 0.4});
  }
  EXPECT_EQ(map.allocated_tiles(), 5u);  // only the tiles written
  for (const auto& [x, y] : std::vector<std::pair<int, int>>{{0, 0}, {far, 0}, {-far, 0}, {0, far}, {0, -far}}) {
    EXPECT_TRUE(map.at(x, y).known()) << x << "," << y;
  }
  EXPECT_FALSE(map.at(far - 1, 0).known());
  const CellBounds b = map.bounds();
  EXPECT_LE(b.min_x, -far);
  EXPECT_GE(b.max_x, far);
  EXPECT_LE(b.min_y, -far);
  EXPECT_GE(b.max_y, far);
  // Untouched space costs one null pointer per tile of the directory.
  const std::size_t directory_tiles = static_cast<std::size_t>(b.width() / 32) * (b.height() / 32);
  EXPECT_LE(map.bytes(), 5 * sizeof(GridMap<TbmCell>::Tile) + 4 * directory_tiles * sizeof(void*));
  const CellIndex i = map.index({-0.05, 0.25});
  EXPECT_EQ(i.x, -1);
  EXPECT_EQ(i.y, 2);
}

geometry::LaserScan ring_scan(double radius, int beams, float no_return_every = 0) {
  std::vector<float> ranges(beams, static_cast<float>(radius));
  if (no_return_every > 0) {
    for (int i = 0; i < beams; i += static_cast<int>(no_return_every)) ranges[i] = INFINITY;
  }
  return geometry::make_scan(1, "laser", -M_PI, 2 * M_PI / beams, 0.1, 30.0, ranges, geometry::Pose2());
}

TEST(ScanUpdate, HitsAreOccupiedAndTheWayThereIsFree) {
  GridMap<TbmCell> map(0.05);
  ScanUpdateConfig config;
  config.no_return_free_m = 1.0;
  for (int i = 0; i < 10; ++i) add_scan(&map, ring_scan(2.02, 720, 10), geometry::Pose2(), config);
  int occupied = 0, samples = 0;
  for (double a = 0.05; a < 6.2; a += 0.1, ++samples) {
    const CellIndex hit = map.index({2.019 * std::cos(a), 2.019 * std::sin(a)});
    const CellIndex way = map.index({1.0 * std::cos(a), 1.0 * std::sin(a)});
    // Beams grazing a neighbour's hit cell may free it now and then.
    if (map.at(hit.x, hit.y).probability() > 0.65) ++occupied;
    EXPECT_LT(map.at(way.x, way.y).probability(), 0.2) << a;
    const CellIndex beyond = map.index({2.3 * std::cos(a), 2.3 * std::sin(a)});
    EXPECT_FALSE(map.at(beyond.x, beyond.y).known()) << a;
  }
  EXPECT_GE(occupied, samples * 9 / 10);
}

// A scan frees a cell once however many of its beams cross it: near the
// robot a dense scan's cells get what a sparse one's get, and far away
// (one beam a cell) nothing changes.
TEST(ScanUpdate, AScanFreesACellOnce) {
  ScanUpdateConfig once, each;
  once.free_once_per_scan = true;
  each.free_once_per_scan = false;
  GridMap<TbmCell> dense_once(0.05), sparse_once(0.05), dense_each(0.05);
  add_scan(&dense_once, ring_scan(3.0, 1440), geometry::Pose2(), once);
  add_scan(&sparse_once, ring_scan(3.0, 90), geometry::Pose2(), once);
  add_scan(&dense_each, ring_scan(3.0, 1440), geometry::Pose2(), each);
  const CellIndex near = dense_once.index({0.3, 0.02});
  // One free observation (a single beam would give the same).
  GridMap<TbmCell> single(0.05);
  TbmCell one;
  one.observe(Masses::from_probability(once.free_probability, once.free_quality));
  EXPECT_EQ(dense_once.at(near.x, near.y).raw_empty(), one.raw_empty());
  const CellIndex sparse_near = sparse_once.index({0.3, 0.0});
  EXPECT_EQ(sparse_once.at(sparse_near.x, sparse_near.y).raw_empty(), one.raw_empty());
  // Per beam, ~1440 * 0.05 / (2 pi 0.3) = 38 beams cross it: far more free mass.
  EXPECT_GT(dense_each.at(near.x, near.y).raw_empty(), 20 * one.raw_empty());
  // The walls are the same occupied ring either way.
  const CellIndex wall = dense_once.index({2.999, 0.0});
  EXPECT_GT(dense_once.at(wall.x, wall.y).probability(), 0.65);
  EXPECT_GT(dense_each.at(wall.x, wall.y).probability(), 0.65);
}

TEST(ScanUpdate, NoReturnBeamsDoNotInflateTheMap) {
  GridMap<TbmCell> map(0.05);
  ScanUpdateConfig config;
  config.no_return_free_m = 2.0;
  std::vector<float> ranges(360, INFINITY);
  add_scan(&map, geometry::make_scan(1, "laser", -M_PI, M_PI / 180, 0.1, 80.0, ranges, geometry::Pose2()),
           geometry::Pose2(), config);
  const CellBounds b = map.bounds();
  EXPECT_LE(b.width() * map.cell_size_m(), 2 * 2.0 + 2 * 32 * 0.05 + 0.1);  // within a tile of the 2 m disc
  EXPECT_LT(map.at(map.index({1.5, 0.0}).x, 0).probability(), 0.2);
}

class MapFile : public ::testing::Test {
 protected:
  void SetUp() override {
    for (int i = 0; i < 3; ++i) add_scan(&map_, ring_scan(3.0, 360), geometry::Pose2(0.3 * i, 0.0, 0.0), config_);
    path_ = flock_slam::testing::temp_dir() + "/m.tbm";
    save_map_file(path_, map_);
  }
  GridMap<TbmCell> map_{0.05};
  ScanUpdateConfig config_;
  std::string path_;
};

TEST_F(MapFile, RoundTripIsExact) {
  const GridMap<TbmCell> back = load_map_file<TbmCell>(path_);
  EXPECT_EQ(back.allocated_tiles(), map_.allocated_tiles());
  EXPECT_DOUBLE_EQ(back.cell_size_m(), 0.05);
  const CellBounds b = map_.bounds();
  for (int y = b.min_y; y <= b.max_y; ++y) {
    for (int x = b.min_x; x <= b.max_x; ++x) {
      ASSERT_EQ(back.at(x, y).raw_occupied(), map_.at(x, y).raw_occupied());
      ASSERT_EQ(back.at(x, y).raw_empty(), map_.at(x, y).raw_empty());
    }
  }
}

TEST_F(MapFile, EncodedSizeIsTheEncodingsSize) {
  EXPECT_EQ(encoded_size(map_), encode_map(map_).size());
  EXPECT_EQ(encoded_size(map_), flock_slam::testing::read_file(path_).size());
  GridMap<BayesCell> bayes(0.05);
  bayes.mutable_at(-40, 70).observe(Masses{0.9, 0.0, 0.1});
  EXPECT_EQ(encoded_size(bayes), encode_map(bayes).size());
}

TEST_F(MapFile, CorruptTruncatedOrForeignFilesAreRejected) {
  const std::string bytes = flock_slam::testing::read_file(path_);
  const std::string dir = flock_slam::testing::temp_dir();
  auto expect_error = [&](const std::string& content, const std::string& message) {
    const std::string path = dir + "/bad.tbm";
    flock_slam::testing::write_file(path, content);
    try {
      load_map_file<TbmCell>(path);
      ADD_FAILURE() << "accepted a bad file (" << message << ")";
    } catch (const std::runtime_error& error) {
      EXPECT_NE(std::string(error.what()).find(message), std::string::npos) << error.what();
    }
  };
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  expect_error(flipped, "checksum");
  expect_error(bytes.substr(0, bytes.size() - 100), "truncated");
  expect_error(bytes.substr(0, 5), "truncated");
  expect_error("definitely not a map file", "not a flock_slam map");
  std::string version = bytes;
  version[8] = 7;
  expect_error(version, "version 7");
  // A cell whose masses sum above 1, with the checksum made right again.
  std::string masses = bytes;
  const std::size_t cell = bytes.size() - 4 - 32 * 32 * 4;  // the last tile's first cell
  for (int i = 0; i < 4; ++i) masses[cell + i] = static_cast<char>(0xF0);
  const std::uint32_t crc = crc32(reinterpret_cast<const std::uint8_t*>(masses.data()), masses.size() - 4);
  for (int i = 0; i < 4; ++i) masses[masses.size() - 4 + i] = static_cast<char>(crc >> (8 * i));
  expect_error(masses, "masses sum above 1");
  EXPECT_THROW(load_map_file<BayesCell>(path_), std::runtime_error);  // tbm cells in the file
  EXPECT_THROW(load_map_file<TbmCell>(dir + "/missing.tbm"), std::runtime_error);
}

}  // namespace
}  // namespace flock_slam::map
