// rostest: three flock agents (flock_slam_node with ~agent_id, each in its
// namespace) on the played three-robot bag. Bad peers - corrupted, foreign,
// oversized or invalid maps, a NaN pose, a peer that never answers, a
// proximity reading - are rejected by robot1 with the reason in its report
// while it keeps mapping; robots 2 and 3 meet where the simulator's schedule
// says, recover their true relative frames, publish the tf between their map
// frames, and both end with the merged map.
#include <gtest/gtest.h>
#include <nav_msgs/OccupancyGrid.h>
#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <cmath>
#include <functional>
#include <mutex>

#include "flock_slam/FlockExchange.h"
#include "flock_slam/Meet.h"
#include "flock_slam/MergeReport.h"
#include "flock_slam/Proximity.h"
#include "flock_slam/Rendezvous.h"
#include "flock_slam/geometry/pose_timeline.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/ros/conversions.h"
#include "flock_slam/ros/map_msg.h"
#include "rostest_util.h"

namespace {

using flock_slam::geometry::Pose2;
using flock_slam::testing::param;

struct Seen {
  std::mutex mutex;
  std::vector<flock_slam::MergeReport> reports;
  std::size_t robot1_poses = 0;
  nav_msgs::Path::ConstPtr path2, path3;
  std::vector<nav_msgs::OccupancyGrid::ConstPtr> maps2;
  std::vector<nav_msgs::OccupancyGrid::ConstPtr> maps3;

  // The accepted one (a weak first attempt may be retried), else the first.
  std::optional<flock_slam::MergeReport> report(const std::string& agent, const std::string& peer) {
    std::lock_guard<std::mutex> lock(mutex);
    std::optional<flock_slam::MergeReport> out;
    for (const auto& r : reports) {
      if (r.agent_id != agent || r.peer_id != peer) continue;
      if (r.accepted) return r;
      if (!out) out = r;
    }
    return out;
  }
};

Seen& seen() {
  static Seen s;
  return s;
}

struct Subscriptions {
  ros::NodeHandle nh;
  std::vector<ros::Subscriber> subs;
  Subscriptions() {
    Seen& s = seen();
    subs.push_back(nh.subscribe<flock_slam::MergeReport>("/flock/merge_reports", 50, [&s](const auto& m) {
      std::lock_guard<std::mutex> lock(s.mutex);
      s.reports.push_back(*m);
    }));
    subs.push_back(nh.subscribe<geometry_msgs::PoseStamped>("/robot1/flock_slam/pose", 50, [&s](const auto&) {
      std::lock_guard<std::mutex> lock(s.mutex);
      ++s.robot1_poses;
    }));
    subs.push_back(nh.subscribe<nav_msgs::Path>("/robot2/flock_slam/path", 1, [&s](const auto& p) {
      std::lock_guard<std::mutex> lock(s.mutex);
      s.path2 = p;
    }));
    subs.push_back(nh.subscribe<nav_msgs::Path>("/robot3/flock_slam/path", 1, [&s](const auto& p) {
      std::lock_guard<std::mutex> lock(s.mutex);
      s.path3 = p;
    }));
    subs.push_back(nh.subscribe<nav_msgs::OccupancyGrid>("/robot2/map", 5, [&s](const auto& m) {
      std::lock_guard<std::mutex> lock(s.mutex);
      s.maps2.push_back(m);
    }));
    subs.push_back(nh.subscribe<nav_msgs::OccupancyGrid>("/robot3/map", 5, [&s](const auto& m) {
      std::lock_guard<std::mutex> lock(s.mutex);
      s.maps3.push_back(m);
    }));
  }
};

bool wait_for(const std::function<bool()>& done, double seconds) {
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(seconds);
  while (ros::ok() && ros::WallTime::now() < deadline) {
    if (done()) return true;
    ros::WallDuration(0.05).sleep();
  }
  return done();
}

flock_slam::TbmMap sample_map(const std::string& agent, double cell_size_m) {
  flock_slam::map::GridMap<flock_slam::map::TbmCell> grid(cell_size_m);
  std::vector<float> ranges(360, 2.5f);
  flock_slam::map::add_scan(
      &grid, flock_slam::geometry::make_scan(1, "laser", -M_PI, M_PI / 180, 0.1, 30.0, ranges, Pose2()), Pose2(),
      flock_slam::map::ScanUpdateConfig());
  return flock_slam::ros_bridge::to_map_msg(grid, agent, 1, agent + "/map", ros::Time::now());
}

flock_slam::FlockExchange offer_from(const std::string& agent) {
  flock_slam::FlockExchange offer;
  offer.kind = flock_slam::FlockExchange::OFFER;
  offer.from_agent = agent;
  offer.to_agent = "robot1";
  offer.session = 1;
  offer.map = sample_map(agent, 0.05);
  offer.scan.agent_id = agent;
  sensor_msgs::LaserScan& scan = offer.scan.scan;
  scan.header.frame_id = agent + "/laser";
  scan.header.stamp = ros::Time::now();
  scan.angle_min = -M_PI;
  scan.angle_increment = M_PI / 180;
  scan.angle_max = scan.angle_min + 359 * scan.angle_increment;
  scan.range_min = 0.1;
  scan.range_max = 30.0;
  scan.ranges.assign(360, 2.5f);
  return offer;
}

// Recomputes both checksums after a change to the payload.
void reseal(flock_slam::TbmMap* msg) {
  const std::size_t body = msg->data.size() - 4;
  const std::uint32_t crc = flock_slam::map::crc32(msg->data.data(), body);
  for (int i = 0; i < 4; ++i) msg->data[body + i] = static_cast<std::uint8_t>(crc >> (8 * i));
  msg->checksum = crc;
}

TEST(FlockNode, BadPeersAreRejectedWithTheirReasonAndNothingStalls) {
  ros::NodeHandle nh;
  Seen& s = seen();
  ASSERT_TRUE(wait_for([&] { std::lock_guard<std::mutex> l(s.mutex); return s.robot1_poses >= 20; }, 90.0))
      << "robot1 is not mapping";
  ros::Publisher exchange = nh.advertise<flock_slam::FlockExchange>("/flock/exchange", 20);
  ros::Publisher rendezvous = nh.advertise<flock_slam::Rendezvous>("/flock/rendezvous", 20);
  ros::Publisher proximity = nh.advertise<flock_slam::Proximity>("/robot1/proximity", 20);
  ASSERT_TRUE(wait_for([&] {
    return exchange.getNumSubscribers() >= 3 && rendezvous.getNumSubscribers() >= 3 &&
           proximity.getNumSubscribers() >= 1;
  }, 20.0)) << "the agents do not listen on /flock/exchange, /flock/rendezvous and /robot1/proximity";
  std::size_t poses_before;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    poses_before = s.robot1_poses;
  }

  struct Case {
    std::string peer, reason;
  };
  std::vector<Case> cases;
  const auto send = [&](const std::string& peer, const std::string& reason,
                        const std::function<void(flock_slam::FlockExchange*)>& spoil) {
    flock_slam::FlockExchange offer = offer_from(peer);
    spoil(&offer);
    exchange.publish(offer);
    cases.push_back({peer, reason});
  };
  send("corrupted", "checksum mismatch", [](auto* o) { o->map.data[o->map.data.size() / 2] ^= 0x40; });
  send("coarse", "resolution", [](auto* o) { o->map = sample_map("coarse", 0.1); });
  send("huge", "over the limit", [](auto* o) { o->map.width_cells = o->map.height_cells = 1000000; });
  send("invalid", "masses", [](auto* o) {
    const std::size_t cell = o->map.data.size() - 4 - 32 * 32 * 4;
    for (int i = 0; i < 4; ++i) o->map.data[cell + i] = 0xF0;
    reseal(&o->map);
  });
  send("lost", "pose or laser mount is not finite", [](auto* o) { o->scan.pose.x = NAN; });
  // A peer that is told to meet and never answers, both ways round (the
  // greater name computes: robot1 offers to 'sentinel' and waits for the
  // reply; it computes for 'ghost2' and waits for the offer).
  flock_slam::Rendezvous r;
  r.stamp = ros::Time::now();
  r.agent_a = "robot1";
  r.agent_b = "sentinel";
  r.source = "command";
  rendezvous.publish(r);
  cases.push_back({"sentinel", "no reply from 'sentinel'"});
  ros::ServiceClient meet = nh.serviceClient<flock_slam::Meet>("/robot1/flock_slam/meet");
  ASSERT_TRUE(meet.waitForExistence(ros::Duration(5.0)));
  // (Once, under the full suite, a call failed on the client side with no
  // trace in the node: each is tried up to three times, a failure logged.)
  const auto call_meet = [&](const std::string& peer) {
    flock_slam::Meet call;
    call.request.peer_id = peer;
    for (int attempt = 0; attempt < 3; ++attempt) {
      if (meet.call(call)) return call;
      std::fprintf(stderr, "flock_node_test: ~meet call %d failed (transport), again\n", attempt + 1);
      ros::WallDuration(0.5).sleep();
    }
    throw std::runtime_error("~meet could not be called");
  };
  EXPECT_FALSE(call_meet("robot1").response.success) << "meeting itself";
  const flock_slam::Meet call = call_meet("ghost2");
  EXPECT_TRUE(call.response.success) << call.response.message;
  cases.push_back({"ghost2", "no offer from 'ghost2'"});
  // Proximity: a far reading starts nothing, a near one a rendezvous.
  flock_slam::Proximity far, near;
  far.peer_id = "ghostfar";
  far.distance_m = 10.0;
  far.signal_dbm = NAN;
  near.peer_id = "ghostnear";
  near.distance_m = 1.0;
  near.signal_dbm = NAN;
  proximity.publish(far);
  proximity.publish(near);
  cases.push_back({"ghostnear", "(proximity rendezvous)"});

  EXPECT_TRUE(wait_for([&] {
    for (const Case& c : cases) {
      if (!s.report("robot1", c.peer)) return false;
    }
    return true;
  }, 30.0)) << "not every bad peer got a report from robot1";
  for (const Case& c : cases) {
    const auto report = s.report("robot1", c.peer);
    if (!report) {
      ADD_FAILURE() << "no report for '" << c.peer << "'";
      continue;
    }
    EXPECT_FALSE(report->accepted) << c.peer;
    EXPECT_NE(report->reason.find(c.reason), std::string::npos) << c.peer << ": " << report->reason;
  }
  EXPECT_FALSE(s.report("robot1", "ghostfar")) << "a reading beyond the threshold started a rendezvous";
  std::lock_guard<std::mutex> lock(s.mutex);
  EXPECT_GT(s.robot1_poses, poses_before + 20) << "robot1 stopped mapping while it dealt with bad peers";
}

// Whether `map` knows (not -1) the cell at point p of its frame.
bool knows(const nav_msgs::OccupancyGrid& map, const flock_slam::geometry::Point2& p) {
  const long ix = std::lround(std::floor((p.x - map.info.origin.position.x) / map.info.resolution));
  const long iy = std::lround(std::floor((p.y - map.info.origin.position.y) / map.info.resolution));
  if (ix < 0 || iy < 0 || ix >= static_cast<long>(map.info.width) || iy >= static_cast<long>(map.info.height)) {
    return false;
  }
  return map.data[iy * map.info.width + ix] >= 0;
}

struct Coverage {
  std::size_t known = 0;           // cells of `other` (every other one per axis)
  std::size_t known_before = 0;    // ... that `before` knew
  std::size_t new_cells = 0;       // ... that it did not know
  std::size_t new_known_after = 0;  // ... of those, known after
};

// Known cells of `other`, put into the frame of `before` and `after` by other_in_into.
Coverage coverage(const nav_msgs::OccupancyGrid& before, const nav_msgs::OccupancyGrid& after,
                  const nav_msgs::OccupancyGrid& other, const Pose2& other_in_into) {
  Coverage c;
  for (std::uint32_t y = 0; y < other.info.height; y += 2) {
    for (std::uint32_t x = 0; x < other.info.width; x += 2) {
      if (other.data[y * other.info.width + x] < 0) continue;
      const double r = other.info.resolution;
      const flock_slam::geometry::Point2 p = other_in_into * flock_slam::geometry::Point2{
          other.info.origin.position.x + (x + 0.5) * r, other.info.origin.position.y + (y + 0.5) * r};
      ++c.known;
      if (knows(before, p)) {
        ++c.known_before;
      } else {
        ++c.new_cells;
        if (knows(after, p)) ++c.new_known_after;
      }
    }
  }
  return c;
}

TEST(FlockNode, RobotsTwoAndThreeMergeAtTheirScheduledMeeting) {
  Seen& s = seen();
  ASSERT_TRUE(wait_for([&] { return s.report("robot3", "robot2") && s.report("robot2", "robot3"); }, 120.0))
      << "no reports of the robot2/robot3 meeting (118.3 s of the bag)";
  const flock_slam::MergeReport by3 = *s.report("robot3", "robot2");
  const flock_slam::MergeReport by2 = *s.report("robot2", "robot3");
  ASSERT_TRUE(by3.accepted) << by3.reason;
  ASSERT_TRUE(by2.accepted) << by2.reason;
  EXPECT_EQ(by3.reason, "merged");
  EXPECT_GT(by3.bytes_received, 10000u);
  EXPECT_EQ(by3.bytes_received, by2.bytes_sent);
  EXPECT_EQ(by3.bytes_sent, by2.bytes_received);

  // Each map frame is its robot's first pose: the truth from the simulator.
  ASSERT_TRUE(wait_for([&] { std::lock_guard<std::mutex> l(s.mutex); return s.path2 && s.path3; }, 10.0));
  flock_slam::geometry::PoseTimeline gt2, gt3;
  for (const auto& p : flock_slam::io::read_tum(param("gt2"))) gt2.add(p.stamp_ns, p.pose);
  for (const auto& p : flock_slam::io::read_tum(param("gt3"))) gt3.add(p.stamp_ns, p.pose);
  Pose2 truth;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    ASSERT_FALSE(s.path2->poses.empty());
    ASSERT_FALSE(s.path3->poses.empty());
    const auto first2 = flock_slam::ros_bridge::to_stamp(s.path2->poses.front().header.stamp);
    const auto first3 = flock_slam::ros_bridge::to_stamp(s.path3->poses.front().header.stamp);
    truth = gt3.at(first3, 0)->inverse() * *gt2.at(first2, 0);
  }
  const Pose2 found(by3.relative_pose.x, by3.relative_pose.y, by3.relative_pose.theta);
  const Pose2 error = truth.between(found);
  EXPECT_LT(error.translation_norm(), 0.15) << "truth " << truth << " found " << found;
  EXPECT_LT(std::abs(error.theta()), M_PI / 180);
  const Pose2 back(by2.relative_pose.x, by2.relative_pose.y, by2.relative_pose.theta);
  EXPECT_LT((back * found).translation_norm(), 1e-6) << "robot2's relative pose is the inverse of robot3's";

  // tf from the smaller name's map frame to the greater's.
  tf2_ros::Buffer buffer;
  tf2_ros::TransformListener listener(buffer);
  std::string why;  // (polled in wall time: ROS time stops with the bag)
  ASSERT_TRUE(wait_for([&] { return buffer.canTransform("robot2/map", "robot3/map", ros::Time(0), &why); }, 10.0)) << why;
  const Pose2 tf = flock_slam::ros_bridge::to_pose2(
      buffer.lookupTransform("robot2/map", "robot3/map", ros::Time(0)).transform);
  EXPECT_LT(tf.between(back).translation_norm(), 1e-3);
  EXPECT_LT(std::abs(tf.between(back).theta()), 1e-3);

  // robot2's published map: what robot3 had seen and robot2 had not is
  // known to robot2 right after the merge.
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard<std::mutex> l(s.mutex);
    return !s.maps2.empty() && s.maps2.back()->header.stamp > by2.header.stamp;
  }, 20.0)) << "no map from robot2 after its merge";
  std::lock_guard<std::mutex> lock(s.mutex);
  nav_msgs::OccupancyGrid::ConstPtr before, after = s.maps2.back(), map3;
  for (const auto& m : s.maps2) {
    if (m->header.stamp < by2.header.stamp) before = m;
  }
  for (const auto& m : s.maps3) {
    if (m->header.stamp < by3.header.stamp) map3 = m;
  }
  ASSERT_TRUE(before) << "no map from robot2 before its merge";
  ASSERT_TRUE(map3) << "no map from robot3 before its merge";
  const Coverage c = coverage(*before, *after, *map3, back);
  std::printf("robot3's known cells (sampled): %zu, robot2 knew %zu before the merge; of the %zu others, %zu after\n",
              c.known, c.known_before, c.new_cells, c.new_known_after);
  ASSERT_GT(c.new_cells, 200u) << "robot3 saw nothing robot2 had not: the test shows nothing";
  EXPECT_GT(c.new_known_after, 0.95 * c.new_cells);
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "flock_node_test");
  ros::AsyncSpinner spinner(1);
  spinner.start();
  Subscriptions subscriptions;
  return RUN_ALL_TESTS();
}
