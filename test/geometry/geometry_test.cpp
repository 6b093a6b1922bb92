#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <utility>

#include "flock_slam/geometry/laser_scan.h"
#include "flock_slam/geometry/pose2.h"
#include "flock_slam/geometry/pose_timeline.h"
#include "flock_slam/geometry/time.h"

namespace flock_slam::geometry {
namespace {

void expect_pose_near(const Pose2& a, const Pose2& b, double tol = 1e-9) {
  EXPECT_NEAR(a.x(), b.x(), tol);
  EXPECT_NEAR(a.y(), b.y(), tol);
  EXPECT_NEAR(normalize_angle(a.theta() - b.theta()), 0.0, tol);
}

Pose2 random_pose(std::mt19937* rng) {
  std::uniform_real_distribution<double> xy(-10.0, 10.0);
  std::uniform_real_distribution<double> angle(-4.0, 4.0);
  return Pose2(xy(*rng), xy(*rng), angle(*rng));
}

TEST(NormalizeAngle, WrapsIntoHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(normalize_angle(0.5), 0.5);
  EXPECT_NEAR(normalize_angle(3 * M_PI), -M_PI, 1e-12);
  EXPECT_NEAR(normalize_angle(-3 * M_PI / 2), M_PI / 2, 1e-12);
  EXPECT_NEAR(normalize_angle(2 * M_PI + 0.1), 0.1, 1e-12);
  EXPECT_NEAR(normalize_angle(-0.1 - 20 * M_PI), -0.1, 1e-9);
  for (double a = -50.0; a < 50.0; a += 0.37) {
    const double n = normalize_angle(a);
    EXPECT_GE(n, -M_PI);
    EXPECT_LT(n, M_PI);
    EXPECT_NEAR(std::sin(n), std::sin(a), 1e-9);
    EXPECT_NEAR(std::cos(n), std::cos(a), 1e-9);
  }
}

TEST(Pose2, GroupLaws) {
  std::mt19937 rng(7);
  const Pose2 identity;
  for (int i = 0; i < 200; ++i) {
    const Pose2 a = random_pose(&rng), b = random_pose(&rng), c = random_pose(&rng);
    expect_pose_near((a * b) * c, a * (b * c));
    expect_pose_near(a * a.inverse(), identity);
    expect_pose_near(a.inverse() * a, identity);
    expect_pose_near(a * identity, a);
    expect_pose_near((a * b).inverse(), b.inverse() * a.inverse());
    expect_pose_near(a * a.between(b), b);
  }
}

TEST(Pose2, ComposeByHand) {
  const Pose2 a(1.0, 2.0, M_PI / 2);
  const Pose2 b(1.0, 0.0, M_PI / 2);
  expect_pose_near(a * b, Pose2(1.0, 3.0, M_PI));
  const Point2 p = a * Point2{0.0, 1.0};
  EXPECT_NEAR(p.x, 0.0, 1e-12);
  EXPECT_NEAR(p.y, 2.0, 1e-12);
}

TEST(Pose2, InterpolateTakesShortestTurn) {
  const Pose2 a(0.0, 0.0, 3.0);
  const Pose2 b(2.0, 4.0, -3.0);  // 0.28 rad away through +pi
  const Pose2 mid = interpolate(a, b, 0.5);
  EXPECT_NEAR(mid.x(), 1.0, 1e-12);
  EXPECT_NEAR(mid.y(), 2.0, 1e-12);
  EXPECT_NEAR(std::abs(mid.theta()), M_PI, 1e-9);
  expect_pose_near(interpolate(a, b, 0.0), a);
  expect_pose_near(interpolate(a, b, 1.0), b);
}

TEST(Pose2, YawFromQuaternion) {
  for (double yaw = -3.1; yaw < 3.1; yaw += 0.3) {
    EXPECT_NEAR(yaw_from_quaternion(0, 0, std::sin(yaw / 2), std::cos(yaw / 2)), yaw, 1e-12);
  }
}

TEST(Stamp, FormatAndParseAreExact) {
  EXPECT_EQ(format_stamp(976052857337530017LL), "976052857.337530017");
  EXPECT_EQ(format_stamp(5), "0.000000005");
  EXPECT_EQ(format_stamp(-1500000000LL), "-1.500000000");
  EXPECT_EQ(parse_stamp("976052857.337530017"), 976052857337530017LL);
  EXPECT_EQ(parse_stamp("976052905.167303"), 976052905167303000LL);
  EXPECT_EQ(parse_stamp("12"), 12000000000LL);
  EXPECT_EQ(parse_stamp("0.0000000015"), 2);  // tenth digit rounds
  EXPECT_EQ(parse_stamp("-1.5"), -1500000000LL);
  for (const char* bad : {"", ".", "abc", "1.2.3", "1e9", "12 "}) {
    EXPECT_THROW(parse_stamp(bad), std::invalid_argument) << bad;
  }
}

TEST(LaserScan, ClassifiesEveryKindOfReading) {
  const double kMin = 0.1, kMax = 30.0;
  EXPECT_EQ(classify_range(5.0f, kMin, kMax), BeamStatus::kValid);
  EXPECT_EQ(classify_range(0.1f, kMin, kMax), BeamStatus::kValid);
  EXPECT_EQ(classify_range(0.05f, kMin, kMax), BeamStatus::kTooClose);
  EXPECT_EQ(classify_range(30.0f, kMin, kMax), BeamStatus::kNoReturn);
  EXPECT_EQ(classify_range(81.9f, kMin, kMax), BeamStatus::kNoReturn);
  EXPECT_EQ(classify_range(std::numeric_limits<float>::infinity(), kMin, kMax), BeamStatus::kNoReturn);
  EXPECT_EQ(classify_range(-std::numeric_limits<float>::infinity(), kMin, kMax), BeamStatus::kInvalid);
  EXPECT_EQ(classify_range(std::numeric_limits<float>::quiet_NaN(), kMin, kMax), BeamStatus::kInvalid);
}

TEST(LaserScan, MakeScanKeepsAnglesAndMount) {
  const std::vector<float> ranges = {1.0f, std::nanf(""), 40.0f, 2.5f};
  const Pose2 mount(0.04, 0.0, 0.0);
  const LaserScan scan = make_scan(123, "laser", -M_PI / 2, M_PI / 3, 0.1, 30.0, ranges, mount);
  ASSERT_EQ(scan.beams.size(), 4u);
  EXPECT_NEAR(scan.beams[3].angle_rad, M_PI / 2, 1e-12);
  EXPECT_EQ(scan.beams[1].status, BeamStatus::kInvalid);
  EXPECT_EQ(scan.beams[2].status, BeamStatus::kNoReturn);
  EXPECT_EQ(scan.count(BeamStatus::kValid), 2u);
  EXPECT_DOUBLE_EQ(scan.beams[3].range_m, 2.5);
  EXPECT_DOUBLE_EQ(scan.mount.x(), 0.04);
  EXPECT_EQ(scan.stamp_ns, 123);
}

TEST(LaserScan, EmptyScanIsAllowed) {
  const LaserScan scan = make_scan(1, "laser", 0.0, 0.0, 0.1, 30.0, {}, Pose2());
  EXPECT_TRUE(scan.beams.empty());
}

TEST(LaserScan, LayoutCheckNamesEachDefect) {
  ScanLayout intel;  // the Freiburg logs' SICK: 180 beams over 180 degrees
  intel.frame_id = "laser";
  intel.angle_min_rad = -1.5707963705062866;
  intel.angle_max_rad = 1.5707966089248657;
  intel.angle_increment_rad = 0.017550798133015633;
  intel.range_min_m = 0.1;
  intel.range_max_m = 80.0;
  intel.beams = 180;
  std::string why;
  EXPECT_EQ(check_scan_layout(intel, &why), ScanDefect::kNone) << why;
  const auto with = [&](auto change) {
    ScanLayout layout = intel;
    change(&layout);
    why.clear();
    return check_scan_layout(layout, &why);
  };
  // One beam off the angles' count: drivers differ on angle_max; accepted.
  EXPECT_EQ(with([](ScanLayout* l) { l->beams = 181; }), ScanDefect::kNone);
  EXPECT_EQ(with([](ScanLayout* l) { l->beams = 179; }), ScanDefect::kNone);
  // The increment ten times too large: 19 beams' worth of angles for 180 ranges.
  EXPECT_EQ(with([](ScanLayout* l) { l->angle_increment_rad *= 10; }), ScanDefect::kBeamCount);
  EXPECT_NE(why.find("180 ranges"), std::string::npos) << why;
  EXPECT_NE(why.find("give 19 beams"), std::string::npos) << why;
  EXPECT_NE(why.find("'laser'"), std::string::npos) << why;
  EXPECT_EQ(with([](ScanLayout* l) { l->beams = 170; }), ScanDefect::kBeamCount);
  EXPECT_EQ(with([](ScanLayout* l) { l->angle_increment_rad = 0.0; }), ScanDefect::kAngleIncrement);
  EXPECT_EQ(with([](ScanLayout* l) { l->angle_increment_rad = std::nan(""); }), ScanDefect::kAngleIncrement);
  // Against the span's direction; a clockwise scanner (the span reversed too) is fine.
  EXPECT_EQ(with([](ScanLayout* l) { l->angle_increment_rad = -0.0175; }), ScanDefect::kAngleIncrement);
  EXPECT_EQ(with([](ScanLayout* l) {
              std::swap(l->angle_min_rad, l->angle_max_rad);
              l->angle_increment_rad = -l->angle_increment_rad;
            }),
            ScanDefect::kNone)
      << why;
  EXPECT_EQ(with([](ScanLayout* l) { l->angle_max_rad = INFINITY; }), ScanDefect::kAngles);
  EXPECT_EQ(with([](ScanLayout* l) { l->angle_min_rad = -4.0, l->angle_max_rad = 4.0; }), ScanDefect::kAngles);
  EXPECT_EQ(with([](ScanLayout* l) { l->range_max_m = 0.0; }), ScanDefect::kRangeLimits);
  EXPECT_NE(why.find("range limits"), std::string::npos) << why;
  EXPECT_EQ(with([](ScanLayout* l) { l->range_min_m = -1.0; }), ScanDefect::kRangeLimits);
  EXPECT_EQ(with([](ScanLayout* l) { l->frame_id.clear(); }), ScanDefect::kNoFrame);
  EXPECT_EQ(with([](ScanLayout* l) { l->beams = 0; }), ScanDefect::kNoBeams);
  // A single beam has no increment to check.
  EXPECT_EQ(with([](ScanLayout* l) { l->beams = 1, l->angle_increment_rad = 0.0, l->angle_max_rad = l->angle_min_rad; }),
            ScanDefect::kNone);
  // ... but a NaN there is still refused (make_scan would throw on it).
  EXPECT_EQ(with([](ScanLayout* l) { l->beams = 1, l->angle_increment_rad = std::nan(""); }), ScanDefect::kAngleIncrement);
}

TEST(LaserScan, DefectLogCountsPerKindWithTheFirstReason) {
  ScanDefectLog log;
  EXPECT_EQ(log.summary(), "");
  log.add(ScanDefect::kBeamCount, "first");
  log.add(ScanDefect::kBeamCount, "second");
  log.add(ScanDefect::kNoFrame, "empty");
  EXPECT_EQ(log.total(), 3u);
  EXPECT_EQ(log.counts().at("beam_count"), 2u);
  EXPECT_EQ(log.summary(), "2 beam_count (first: first); 1 no_frame (first: empty)");
}

TEST(LaserScan, InconsistentLimitsAreRejected) {
  const std::vector<float> ranges(10, 1.0f);
  EXPECT_THROW(make_scan(1, "laser", 0.0, 0.01, 5.0, 1.0, ranges, Pose2()), std::invalid_argument);
  EXPECT_THROW(make_scan(1, "laser", 0.0, 0.0, 0.1, 30.0, ranges, Pose2()), std::invalid_argument);
  EXPECT_THROW(make_scan(1, "laser", std::nan(""), 0.01, 0.1, 30.0, ranges, Pose2()),
               std::invalid_argument);
  EXPECT_THROW(make_scan(1, "laser", 0.0, 0.01, 0.1, std::numeric_limits<double>::infinity(), ranges,
                         Pose2()),
               std::invalid_argument);
}

TEST(PoseTimeline, InterpolatesAndBoundsExtrapolation) {
  PoseTimeline timeline;
  timeline.add(2000, Pose2(2.0, 0.0, 0.2));
  timeline.add(1000, Pose2(0.0, 0.0, 0.0));  // out of order on purpose
  timeline.add(3000, Pose2(2.0, 2.0, 0.2));
  timeline.add(3000, Pose2(2.0, 4.0, 0.2));  // same stamp: the later one wins
  EXPECT_EQ(timeline.size(), 3u);
  expect_pose_near(*timeline.at(1500, 0), Pose2(1.0, 0.0, 0.1));
  expect_pose_near(*timeline.at(2500, 0), Pose2(2.0, 2.0, 0.2));
  expect_pose_near(*timeline.at(3000, 0), Pose2(2.0, 4.0, 0.2));
  expect_pose_near(*timeline.at(900, 100), Pose2(0.0, 0.0, 0.0));
  EXPECT_FALSE(timeline.at(899, 100).has_value());
  EXPECT_FALSE(timeline.at(3101, 100).has_value());
  EXPECT_FALSE(PoseTimeline().at(0, 1000).has_value());
}

}  // namespace
}  // namespace flock_slam::geometry
