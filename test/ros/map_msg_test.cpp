// flock_slam/TbmMap: a grid survives the trip, and every kind of bad map a
// peer could send is rejected with its reason before anything is applied.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <vector>

#include "flock_slam/map/map_file.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/ros/conversions.h"
#include "flock_slam/ros/flock_messages.h"
#include "flock_slam/ros/map_msg.h"

namespace flock_slam::ros_bridge {
namespace {

using map::GridMap;
using map::TbmCell;

GridMap<TbmCell> sample_map() {
  GridMap<TbmCell> grid(0.05);
  std::vector<float> ranges(360);
  for (std::size_t i = 0; i < ranges.size(); ++i) ranges[i] = 2.0f + 1.5f * std::sin(i * 0.05f);
  map::add_scan(&grid, geometry::make_scan(1, "laser", -M_PI, M_PI / 180, 0.1, 30.0, ranges, geometry::Pose2()),
                geometry::Pose2(0.3, -0.2, 0.4), map::ScanUpdateConfig());
  return grid;
}

// Recomputes both checksums after a change to the payload, so that only the
// check under test can catch it.
void reseal(flock_slam::TbmMap* msg) {
  const std::size_t body = msg->data.size() - 4;
  const std::uint32_t crc = map::crc32(msg->data.data(), body);
  for (int i = 0; i < 4; ++i) msg->data[body + i] = static_cast<std::uint8_t>(crc >> (8 * i));
  msg->checksum = crc;
}

// `decode` must throw std::runtime_error naming `reason`; returns its text.
std::string rejection(const std::function<void()>& decode, const std::string& reason) {
  try {
    decode();
    ADD_FAILURE() << "accepted data that should fail with: " << reason;
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find(reason), std::string::npos) << error.what();
    return error.what();
  }
  return "";
}

void expect_rejected(const std::function<void(flock_slam::TbmMap*)>& spoil, const std::string& reason) {
  flock_slam::TbmMap msg = to_map_msg(sample_map(), "robot2", 7, "robot2/map", ros::Time(5, 0));
  spoil(&msg);
  const std::string what = rejection([&] { from_map_msg(msg, MapMsgLimits()); }, reason);
  if (!what.empty()) {
    EXPECT_NE(what.find("robot2"), std::string::npos) << "names the sender: " << what;
  }
}

TEST(TbmMapMsg, RoundTripKeepsEveryCell) {
  const GridMap<TbmCell> grid = sample_map();
  const flock_slam::TbmMap msg = to_map_msg(grid, "robot1", 3, "robot1/map", ros::Time(12, 5));
  EXPECT_EQ(msg.agent_id, "robot1");
  EXPECT_EQ(msg.map_version, 3u);
  EXPECT_EQ(msg.cell_model, "tbm");
  EXPECT_EQ(msg.header.frame_id, "robot1/map");
  const GridMap<TbmCell> back = from_map_msg(msg, MapMsgLimits());
  const map::CellBounds b = grid.bounds();
  ASSERT_FALSE(b.empty());
  EXPECT_EQ(msg.width_cells, static_cast<std::uint32_t>(b.width()));
  int known = 0;
  for (int y = b.min_y; y <= b.max_y; ++y) {
    for (int x = b.min_x; x <= b.max_x; ++x) {
      ASSERT_EQ(grid.at(x, y).raw_occupied(), back.at(x, y).raw_occupied());
      ASSERT_EQ(grid.at(x, y).raw_empty(), back.at(x, y).raw_empty());
      known += grid.at(x, y).known() ? 1 : 0;
    }
  }
  EXPECT_GT(known, 1000);
}

TEST(TbmMapMsg, BadMapsAreRejectedWithTheirReason) {
  expect_rejected([](flock_slam::TbmMap* m) { m->resolution_m = 0.1; }, "resolution");
  expect_rejected([](flock_slam::TbmMap* m) { m->resolution_m = NAN; }, "resolution");
  expect_rejected([](flock_slam::TbmMap* m) { m->data[m->data.size() / 2] ^= 0x40; }, "checksum mismatch");
  expect_rejected([](flock_slam::TbmMap* m) { m->checksum ^= 1; }, "checksum mismatch");
  expect_rejected([](flock_slam::TbmMap* m) { m->width_cells = m->height_cells = 1000000; }, "over the limit");
  expect_rejected([](flock_slam::TbmMap* m) { m->data.resize(5); }, "truncated");
  expect_rejected(
      [](flock_slam::TbmMap* m) {
        m->data.resize(m->data.size() - 100);
        reseal(m);
      },
      "truncated");
  expect_rejected([](flock_slam::TbmMap* m) { m->format_version = 99; }, "format version");
  expect_rejected([](flock_slam::TbmMap* m) { m->cell_model = "bayes"; }, "cell model");
  expect_rejected([](flock_slam::TbmMap* m) { m->min_x_cell += 1; }, "declared bounds");
  expect_rejected(
      [](flock_slam::TbmMap* m) {
        // The first cell of the last tile: both masses near 1.
        const std::size_t cell = m->data.size() - 4 - 32 * 32 * 4;
        m->data[cell] = m->data[cell + 1] = m->data[cell + 2] = m->data[cell + 3] = 0xF0;
        reseal(m);
      },
      "masses");
}

// The owner of an agent as the offer sees it: a map, a scan, a pose and the
// recent scans' points.
class FakeOwner : public FlockMapOwner {
 public:
  std::vector<geometry::Point2> recent;
  bool snapshot(Snapshot* out, const std::string&) override {
    out->map.emplace(sample_map());
    out->scan_msg.header.frame_id = "laser";
    out->scan_msg.angle_min = -1.5f;
    out->scan_msg.angle_increment = 0.01f;
    out->scan_msg.angle_max = -1.5f + 0.01f * 299;
    out->scan_msg.range_min = 0.1f;
    out->scan_msg.range_max = 30.0f;
    out->scan_msg.ranges.assign(300, 2.0f);
    out->pose = geometry::Pose2(1.0, 2.0, 0.5);
    out->recent = recent;
    return true;
  }
  bool state(geometry::Pose2*, std::uint32_t*) override { return true; }
  flock::MergeStats merge_peer(const std::string&, const flock::TbmGrid&, const geometry::Pose2&,
                               const flock::CellRegions&, const flock::CellRegions&) override {
    return {};
  }
  void hold_scans_after(double, double) override {}
};

TEST(FlockOffer, RecentPointsCrossAndBadOnesAreRejected) {
  FakeOwner owner;
  owner.recent = {{1.25, -0.5}, {3.0, 4.0}, {-7.5, 0.125}};
  FlockNodeParams params;
  params.agent_id = "robot1";
  params.map_frame = "robot1/map";
  flock_slam::FlockExchange offer = make_offer(&owner, params, "robot2", 4);
  ASSERT_EQ(offer.recent_points.size(), 6u);
  const PeerOffer back = decode_offer(offer, MapMsgLimits());
  ASSERT_EQ(back.recent.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_FLOAT_EQ(back.recent[i].x, owner.recent[i].x);
    EXPECT_FLOAT_EQ(back.recent[i].y, owner.recent[i].y);
  }
  const auto rejected = [&](const std::function<void(flock_slam::FlockExchange*)>& spoil, const std::string& reason) {
    flock_slam::FlockExchange bad = offer;
    spoil(&bad);
    rejection([&] { decode_offer(bad, MapMsgLimits()); }, reason);
  };
  rejected([](flock_slam::FlockExchange* m) { m->recent_points.pop_back(); }, "2 a point");
  rejected([](flock_slam::FlockExchange* m) { m->recent_points[3] = NAN; }, "not finite");
  rejected([](flock_slam::FlockExchange* m) { m->recent_points[0] = 3e5f; }, "beyond");
  rejected([](flock_slam::FlockExchange* m) { m->recent_points.assign(400002, 0.0f); }, "at most");
  // An agent that keeps none offers none.
  owner.recent.clear();
  EXPECT_TRUE(decode_offer(make_offer(&owner, params, "robot2", 5), MapMsgLimits()).recent.empty());
}

// A described place crosses the link as centimetre offsets and descriptor
// bytes, and comes out as it was described; a verification too. Bad data
// (bytes that do not pair with the offsets, too many keypoints, a pose
// beyond reach, a negative id) is refused with its reason.
TEST(FlockPlaces, APlaceAndAVerificationCrossTheLinkAndBadOnesAreRejected) {
  flock::PlaceDescriptor place;
  place.agent = "robot2";
  place.id = 4;
  place.pose = geometry::Pose2(10.0, -3.0, 0.7);
  for (int i = 0; i < 40; ++i) {
    place.keypoints.push_back({place.pose.x() + 0.37 * i - 7.0, place.pose.y() - 0.21 * i + 4.0});
    std::array<std::uint8_t, 32> d;
    for (std::size_t j = 0; j < d.size(); ++j) d[j] = static_cast<std::uint8_t>(i * 7 + j);
    place.descriptors.push_back(d);
  }
  place.keypoints = flock::keypoints_from_offsets(place.pose, flock::keypoint_offsets_cm(place));  // as described
  const flock_slam::FlockExchange msg = place_msg(place, "robot2");
  EXPECT_EQ(msg.kind, flock_slam::FlockExchange::PLACE);
  EXPECT_TRUE(msg.to_agent.empty()) << "to every agent";
  EXPECT_EQ(msg.place_keypoints_cm.size() * 2 + msg.place_descriptors.size() + 32, place.encoded_bytes())
      << "what encoded_bytes counts";
  const flock::PlaceDescriptor back = decode_place(msg, 200);
  EXPECT_EQ(back.agent, "robot2");
  EXPECT_EQ(back.id, 4);
  EXPECT_EQ(back.pose.x(), place.pose.x());
  ASSERT_EQ(back.keypoints.size(), place.keypoints.size());
  for (std::size_t i = 0; i < back.keypoints.size(); ++i) {
    EXPECT_EQ(back.keypoints[i].x, place.keypoints[i].x);
    EXPECT_EQ(back.keypoints[i].y, place.keypoints[i].y);
    EXPECT_EQ(back.descriptors[i], place.descriptors[i]);
  }
  const auto rejected = [&](const std::function<void(flock_slam::FlockExchange*)>& spoil, const std::string& reason,
                            std::size_t max_keypoints = 200) {
    flock_slam::FlockExchange bad = msg;
    spoil(&bad);
    rejection([&] { decode_place(bad, max_keypoints); }, reason);
  };
  rejected([](flock_slam::FlockExchange* m) { m->place_descriptors.pop_back(); }, "32 bytes a keypoint");
  rejected([](flock_slam::FlockExchange* m) { m->place_keypoints_cm.pop_back(); }, "2 offsets");
  rejected([](flock_slam::FlockExchange*) {}, "at most 39 keypoints", 39);
  rejected([](flock_slam::FlockExchange* m) { m->place_pose.x = NAN; }, "not finite");
  rejected([](flock_slam::FlockExchange* m) { m->place_id = -1; }, "negative place id");
  // A verification, from its sender's view, and back.
  const flock::VerifiedPlace v{3, 8, geometry::Pose2(1, 2, 0.1), geometry::Pose2(5, -1, 2.0), geometry::Pose2(7, 7, 1)};
  const flock_slam::FlockExchange told = verified_msg(v, "robot1", "robot2");
  EXPECT_EQ(told.kind, flock_slam::FlockExchange::PLACE_VERIFIED);
  EXPECT_EQ(told.place_id, 8) << "the receiver's place";
  const flock::VerifiedPlace w = decode_verified(told);
  EXPECT_EQ(w.own_place, 3);
  EXPECT_EQ(w.peer_place, 8);
  EXPECT_EQ(w.peer_place_pose.y(), 2.0);
  EXPECT_EQ(w.relation.theta(), 2.0);
  EXPECT_EQ(w.own_place_pose.x(), 7.0);
  flock_slam::FlockExchange bad = told;
  bad.relation.x = 1e9;
  rejection([&] { decode_verified(bad); }, "beyond");
}

// The node keeps a peer's readings of the last seconds; an attempt takes the
// last one at or before the peer's scan (what flock offline takes), else the
// first, and none without readings.
TEST(RangeReadings, TheAttemptTakesTheLastReadingBeforeThePeersScan) {
  const std::vector<RangeReading> kept = {{2.0, 10.0}, {1.5, 10.1}, {1.0, 10.2}};
  EXPECT_EQ(reading_for(kept, 10.15)->distance_m, 1.5);
  EXPECT_EQ(reading_for(kept, 10.2)->distance_m, 1.0);  // at the scan's stamp
  EXPECT_EQ(reading_for(kept, 11.0)->distance_m, 1.0);
  EXPECT_EQ(reading_for(kept, 9.0)->distance_m, 2.0);   // all later: the first
  EXPECT_EQ(reading_for({}, 10.0), nullptr);
}

// The tf between two map frames follows the computing agent's refined layer
// relation: sent again when it moved (from the smaller name's frame to the
// greater's, whichever of the two frames is this agent's), not otherwise.
TEST(MapFramesTf, FollowsTheRefinedRelationWhenItMoved) {
  const geometry::Pose2 merged(15.995, -2.951, 1.571);  // robot1's map frame in robot2's, at the merge
  geometry_msgs::TransformStamped published;  // robot2 computed: robot1/map -> robot2/map
  published.header.frame_id = "robot1/map";
  published.child_frame_id = "robot2/map";
  published.header.stamp = ros::Time(100, 0);
  published.transform = to_transform(merged.inverse());
  const ros::Time now(130, 0);
  // Unmoved, or by less than a millimetre and a tenth of a milliradian: nothing to send.
  EXPECT_FALSE(refined_map_tf(published, "robot2/map", merged, now));
  EXPECT_FALSE(refined_map_tf(published, "robot2/map", merged * geometry::Pose2(0.0005, 0.0, 0.00005), now));
  // Either alone is enough: 3 mm without a turn, 0.5 mrad without a shift.
  EXPECT_TRUE(refined_map_tf(published, "robot2/map", merged * geometry::Pose2(0.002, -0.002, 0.0), now));
  EXPECT_TRUE(refined_map_tf(published, "robot2/map", merged * geometry::Pose2(0.0, 0.0, 0.0005), now));
  // The relation's own change counts, not where the parent puts the other
  // origin: 0.5 mm and 0.05 mrad is nothing to send seen from either side.
  geometry_msgs::TransformStamped as_parent = published;
  as_parent.header.frame_id = "robot2/map";
  as_parent.child_frame_id = "robot1/map";
  as_parent.transform = to_transform(merged);
  EXPECT_FALSE(refined_map_tf(as_parent, "robot2/map", merged * geometry::Pose2(0.0005, 0.0, 0.00005), now));
  // Refined by 3 mm and 1.7 mrad: the new relation, the same frames, stamped now.
  const geometry::Pose2 refined = merged * geometry::Pose2(-0.002, 0.002, 0.0017);
  const auto t = refined_map_tf(published, "robot2/map", refined, now);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->header.frame_id, "robot1/map");
  EXPECT_EQ(t->child_frame_id, "robot2/map");
  EXPECT_EQ(t->header.stamp, now);
  const geometry::Pose2 sent = to_pose2(t->transform);  // robot2's map in robot1's
  const geometry::Pose2 expected = refined.inverse();
  EXPECT_NEAR(sent.x(), expected.x(), 1e-9);
  EXPECT_NEAR(sent.y(), expected.y(), 1e-9);
  EXPECT_NEAR(sent.theta(), expected.theta(), 1e-9);
  // This agent's frame as the parent: the relation itself.
  geometry_msgs::TransformStamped parent = published;
  parent.header.frame_id = "robot2/map";
  parent.child_frame_id = "robot3/map";
  parent.transform = to_transform(merged);
  const auto p = refined_map_tf(parent, "robot2/map", refined, now);
  ASSERT_TRUE(p);
  EXPECT_NEAR(to_pose2(p->transform).x(), refined.x(), 1e-9);
  EXPECT_NEAR(to_pose2(p->transform).theta(), refined.theta(), 1e-9);
  // A tf that does not hold this agent's frame is a caller's mistake.
  EXPECT_THROW(refined_map_tf(published, "robot3/map", refined, now), std::invalid_argument);
}

}  // namespace
}  // namespace flock_slam::ros_bridge
