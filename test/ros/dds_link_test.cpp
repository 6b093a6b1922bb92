// flock_dds_link on the DDS side: this test is a second DDS participant (an
// injector, as a faulty or hostile robot would be) next to one link. Good
// envelopes come out on the link's master intact; truncated, oversized,
// wrong-version, corrupted and unknown ones are rejected, each counted on
// ~stats with one log line; envelopes for another agent are ignored; what the
// link publishes locally is not sent back out; local messages go out whole.
#include <gtest/gtest.h>
#include <rosgraph_msgs/Log.h>

#include <atomic>
#include <functional>
#include <mutex>
#include <vector>

#include "flock_slam/LinkStats.h"
#include "flock_slam/ros/dds/wire.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/ros/dds_link.h"
#include "rostest_util.h"

namespace {

using flock_slam::dds::Kind;

bool wait_for(const std::function<bool()>& done, double seconds) {
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(seconds);
  while (ros::WallTime::now() < end) {
    if (done()) return true;
    ros::WallDuration(0.02).sleep();
  }
  return done();
}

class Injector {
 public:
  Injector() : participant_(params(), [this](const flock_dds::Envelope& e, const std::string&) {
    if (e.sender() == "robot0") return;
    std::lock_guard<std::mutex> lock(mutex);
    received.push_back(e);
  }) {}
  bool matched() const { return participant_.peer_matched(); }
  void send(const flock_dds::Envelope& envelope) { ASSERT_TRUE(participant_.write(envelope)); }
  std::mutex mutex;
  std::vector<flock_dds::Envelope> received;

 private:
  static flock_slam::ros_bridge::DdsLinkParams params() {
    flock_slam::ros_bridge::DdsLinkParams p;
    p.agent_id = "robot0";  // the robot it is: its DDS partition
    p.domain_id = 77;
    p.participant_index = 1;
    p.security = false;  // as the link under test (dds_link.test): the sender check is the same either way
    return p;
  }
  flock_slam::ros_bridge::FlockParticipant participant_;
};

std::uint64_t injected = 0;  // the injector's sequence numbers, in the link's log lines

template <typename M>
flock_dds::Envelope envelope(Kind kind, const M& message, const std::string& target = "",
                             const std::string& sender = "robot0") {
  return flock_slam::dds::wrap(kind, message, sender, target, 42, ++injected);
}

flock_slam::Rendezvous rendezvous(const std::string& source) {
  flock_slam::Rendezvous r;
  r.agent_a = "robot0";
  r.agent_b = "robot1";
  r.source = source;
  r.distance_m = 1.5;
  return r;
}

struct Local {
  Local() {
    ros::NodeHandle nh;
    rendezvous_sub = nh.subscribe<flock_slam::Rendezvous>("/flock/rendezvous", 50, [this](const auto& m) {
      std::lock_guard<std::mutex> lock(mutex);
      rendezvous.push_back(*m);
    });
    exchange_sub = nh.subscribe<flock_slam::FlockExchange>("/flock/exchange", 10, [this](const auto& m) {
      std::lock_guard<std::mutex> lock(mutex);
      exchanges.push_back(*m);
    });
    stats_sub = nh.subscribe<flock_slam::LinkStats>("/robot1/flock_dds_link/stats", 10, [this](const auto& m) {
      std::lock_guard<std::mutex> lock(mutex);
      stats = *m;
      have_stats = true;
    });
    rosout_sub = nh.subscribe<rosgraph_msgs::Log>("/rosout", 200, [this](const auto& m) {
      if (m->name != "/robot1/flock_dds_link" || m->msg.find("rejected a message") == std::string::npos) return;
      std::lock_guard<std::mutex> lock(mutex);
      rejection_lines.push_back(m->msg);
    });
    report_pub = nh.advertise<flock_slam::MergeReport>("/flock/merge_reports", 10);
  }
  std::mutex mutex;
  std::vector<flock_slam::Rendezvous> rendezvous;
  std::vector<flock_slam::FlockExchange> exchanges;
  std::vector<std::string> rejection_lines;
  flock_slam::LinkStats stats;
  bool have_stats = false;
  ros::Subscriber rendezvous_sub, exchange_sub, stats_sub, rosout_sub;
  ros::Publisher report_pub;
};

TEST(DdsLink, AcceptsGoodEnvelopesRejectsBadOnesAndSendsLocalMessagesOut) {
  Local local;
  Injector injector;
  ASSERT_TRUE(wait_for([&] { return injector.matched(); }, 30.0)) << "the link was never discovered";
  ASSERT_TRUE(wait_for([&] { return local.rendezvous_sub.getNumPublishers() > 0; }, 10.0));

  // Good: a rendezvous and an exchange with a 200 kB map come out intact.
  injector.send(envelope(Kind::kRendezvous, rendezvous("good")));
  flock_slam::FlockExchange offer;
  offer.kind = flock_slam::FlockExchange::OFFER;
  offer.from_agent = "robot0";
  offer.to_agent = "robot1";
  offer.session = 7;
  offer.map.data.resize(200000);
  for (std::size_t i = 0; i < offer.map.data.size(); ++i) offer.map.data[i] = static_cast<std::uint8_t>(i * 31);
  injector.send(envelope(Kind::kExchange, offer, "robot1"));
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard<std::mutex> lock(local.mutex);
    return !local.rendezvous.empty() && !local.exchanges.empty();
  }, 10.0));
  {
    std::lock_guard<std::mutex> lock(local.mutex);
    EXPECT_EQ(local.rendezvous[0].source, "good");
    EXPECT_EQ(local.exchanges[0].session, 7u);
    EXPECT_EQ(local.exchanges[0].map.data, offer.map.data);
  }

  // Bad, one of each kind.
  int bad = 0;
  flock_dds::Envelope e = envelope(Kind::kRendezvous, rendezvous("truncated"));
  e.payload().resize(e.payload().size() - 3);  // the declared size and the CRC are of the whole
  injector.send(e), ++bad;
  e = envelope(Kind::kRendezvous, rendezvous("declared too long"));
  e.payload_size(e.payload_size() + 100);
  injector.send(e), ++bad;
  flock_slam::FlockExchange big = offer;
  big.map.data.assign(std::size_t{2} << 20, 1);  // 2 MB against the 1 MB limit
  injector.send(envelope(Kind::kExchange, big, "robot1")), ++bad;
  e = envelope(Kind::kRendezvous, rendezvous("claims 3 GB"));
  e.payload_size(3000000000u);
  injector.send(e), ++bad;
  e = envelope(Kind::kRendezvous, rendezvous("version 2"));
  e.version(2);
  injector.send(e), ++bad;
  e = envelope(Kind::kRendezvous, rendezvous("another definition"));
  e.type_md5("0123456789abcdef0123456789abcdef");  // a robot built from other message files
  injector.send(e), ++bad;
  e = envelope(Kind::kRendezvous, rendezvous("not ours"));
  e.magic(0x12345678u);
  injector.send(e), ++bad;
  e = envelope(Kind::kRendezvous, rendezvous("bit flip"));
  e.payload()[e.payload().size() / 2] ^= 0x10;
  injector.send(e), ++bad;
  // A right checksum over bytes that are no FlockExchange: an array that
  // claims four billion elements (nothing of that size may be allocated).
  std::vector<std::uint8_t> hostile = flock_slam::dds::serialize_ros(offer);
  e = envelope(Kind::kExchange, offer, "robot1");
  for (std::size_t i = 0; i + 4 <= hostile.size(); i += 997) hostile[i] = 0xFF, hostile[i + 1] = 0xFF,
                                                           hostile[i + 2] = 0xFF, hostile[i + 3] = 0xFF;
  e.payload(hostile);
  e.payload_size(static_cast<std::uint32_t>(hostile.size()));
  e.crc32(flock_slam::map::crc32(hostile.data(), hostile.size()));
  injector.send(e), ++bad;
  e = envelope(Kind::kRendezvous, rendezvous("kind 9"));
  e.kind(9);
  injector.send(e), ++bad;
  // Not for this robot: ignored, neither published nor counted.
  injector.send(envelope(Kind::kExchange, offer, "robot7"));
  // Well formed, but sent as another robot from robot0's DDS writer (its
  // partition, with security the robot its permissions name): refused.
  injector.send(envelope(Kind::kRendezvous, rendezvous("forged"), "", "robot5"));
  injector.send(envelope(Kind::kExchange, offer, "robot1", "robot5"));
  // Sent as itself, but speaking for another robot inside: refused too.
  flock_slam::FlockExchange as_robot5 = offer;
  as_robot5.from_agent = "robot5";
  injector.send(envelope(Kind::kExchange, as_robot5, "robot1"));
  flock_slam::Rendezvous others = rendezvous("a meeting of two others");
  others.agent_a = "robot5";
  injector.send(envelope(Kind::kRendezvous, others));
  flock_slam::Presence beat;
  beat.agent_id = "robot5";
  injector.send(envelope(Kind::kPresence, beat));
  // And a good one after all that: the link is still working.
  injector.send(envelope(Kind::kRendezvous, rendezvous("after")));

  ASSERT_TRUE(wait_for([&] {
    std::lock_guard<std::mutex> lock(local.mutex);
    return local.have_stats && local.rendezvous.size() >= 2 && local.rendezvous.back().source == "after" &&
           local.stats.rejected_truncated + local.stats.rejected_oversized + local.stats.rejected_version +
                   local.stats.rejected_corrupted + local.stats.rejected_unknown_kind >= static_cast<std::uint64_t>(bad) &&
           local.stats.rejected_sender >= 5;
  }, 20.0));
  ros::WallDuration(1.5).sleep();  // the rosout lines and a last stats message
  std::lock_guard<std::mutex> lock(local.mutex);
  EXPECT_EQ(local.stats.rejected_truncated, 2u);
  EXPECT_EQ(local.stats.rejected_oversized, 2u);
  EXPECT_EQ(local.stats.rejected_version, 3u);
  EXPECT_EQ(local.stats.rejected_corrupted, 2u);
  EXPECT_EQ(local.stats.rejected_unknown_kind, 1u);
  EXPECT_EQ(local.stats.rejected_sender, 5u);
  EXPECT_FALSE(local.stats.secure);
  ASSERT_EQ(local.stats.accepted_from, std::vector<std::string>{"robot0"});
  EXPECT_EQ(local.stats.accepted_counts, std::vector<std::uint64_t>{3u});
  EXPECT_EQ(local.rejection_lines.size(), static_cast<std::size_t>(bad)) << "one log line per rejected message";
  ASSERT_EQ(local.rendezvous.size(), 2u) << "only the good rendezvous reach the master";
  EXPECT_EQ(local.rendezvous[1].source, "after");
  EXPECT_EQ(local.exchanges.size(), 1u) << "the exchange for robot7 was published";
  EXPECT_EQ(local.stats.received, 3u);
}

TEST(DdsLink, SendsLocalMessagesOutAndNeverEchoesWhatItBroughtIn) {
  Local local;
  Injector injector;
  ASSERT_TRUE(wait_for([&] { return injector.matched(); }, 30.0));
  ASSERT_TRUE(wait_for([&] { return local.report_pub.getNumSubscribers() > 0; }, 10.0));
  // What came from DDS and was published locally must not go back out.
  injector.send(envelope(Kind::kRendezvous, rendezvous("echo?")));
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard<std::mutex> lock(local.mutex);
    return !local.rendezvous.empty();
  }, 10.0));
  flock_slam::MergeReport report;
  report.agent_id = "robot1";
  report.peer_id = "robot0";
  report.accepted = true;
  report.reason = "merged";
  report.relative_pose.x = 1.25;
  report.bytes_received = 123456;
  local.report_pub.publish(report);
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard<std::mutex> lock(injector.mutex);
    return !injector.received.empty();
  }, 10.0)) << "the local report never reached DDS";
  ros::WallDuration(1.0).sleep();
  std::lock_guard<std::mutex> lock(injector.mutex);
  ASSERT_EQ(injector.received.size(), 1u) << "the link echoed what it brought in";
  flock_slam::dds::Decoded decoded;
  std::string why;
  ASSERT_EQ(flock_slam::dds::accept(injector.received[0], flock_slam::dds::WireLimits(), &decoded, &why),
            flock_slam::dds::Verdict::kAccepted) << why;
  EXPECT_EQ(injector.received[0].sender(), "robot1");  // the link's own name
  EXPECT_EQ(decoded.kind, Kind::kMergeReport);
  EXPECT_EQ(decoded.report.relative_pose.x, 1.25);
  EXPECT_EQ(decoded.report.bytes_received, 123456u);
}

}  // namespace

int main(int argc, char** argv) { return flock_slam::testing::run_rostest(argc, argv, "dds_link_test"); }
