// The flock's rendezvous protocol (flock::Exchange) on a clock of the test's
// own: roles by name, offers and replies, retries within the window and
// while the two are together, cooldowns, timeouts, late replies, crossed
// offers, a peer that vanishes, the schedule, and the rendezvous file.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "../test_util.h"
#include "flock_slam/flock/exchange.h"

namespace flock_slam::flock {
namespace {

using Kind = Action::Kind;

Instant at(double t) { return {t, t}; }

std::vector<Kind> kinds(const std::vector<Action>& actions) {
  std::vector<Kind> out;
  for (const Action& a : actions) out.push_back(a.kind);
  return out;
}

ProtocolConfig config() {
  ProtocolConfig c;
  c.exchange_timeout_s = 10.0;
  c.retry_period_s = 1.0;
  c.retry_window_s = 5.0;
  c.cooldown_s = 30.0;
  c.proximity_fresh_s = 2.0;
  return c;
}

TEST(Exchange, TheGreaterNameComputesWhoeverAnnounces) {
  for (const auto& [first, second] : {std::pair{"alpha", "bravo"}, std::pair{"bravo", "alpha"}}) {
    Exchange a("alpha", config()), b("bravo", config());
    const auto sa = a.on_rendezvous(first, second, Source::kCommand, at(0));
    const auto sb = b.on_rendezvous(first, second, Source::kCommand, at(0));
    ASSERT_EQ(kinds(sa), std::vector<Kind>{Kind::kSendOffer});
    EXPECT_TRUE(sb.empty()) << "bravo waits for the offer";
    a.offer_sent("bravo", sa[0].session, at(0));
    const auto compute = b.on_offer("alpha", sa[0].session, at(0.1));
    ASSERT_EQ(kinds(compute), std::vector<Kind>{Kind::kCompute});
    EXPECT_EQ(compute[0].source, Source::kCommand);
    EXPECT_FALSE(b.finished("alpha", Outcome::kMerged, at(0.5)).retry);
    const auto merge = a.on_reply("bravo", sa[0].session, at(0.6));
    ASSERT_EQ(kinds(merge), std::vector<Kind>{Kind::kMergeReply});
    EXPECT_NEAR(a.finished("bravo", Outcome::kMerged, at(0.7)).elapsed_s, 0.7, 1e-12);
    EXPECT_FALSE(a.in_session("bravo"));
    EXPECT_FALSE(b.in_session("alpha"));
  }
  EXPECT_EQ(Exchange::computing_agent("robot1", "robot2"), "robot2");
}

TEST(Exchange, DuplicatesAndStaleMessagesDoNothing) {
  Exchange a("a", config()), b("b", config());
  const auto offer = a.on_rendezvous("a", "b", Source::kProximity, at(0));
  EXPECT_TRUE(a.on_rendezvous("b", "a", Source::kProximity, at(0.05)).empty()) << "the second announcement";
  EXPECT_TRUE(a.on_rendezvous("c", "d", Source::kCommand, at(0.05)).empty()) << "not this agent's";
  EXPECT_TRUE(a.on_rendezvous("a", "a", Source::kCommand, at(0.05)).empty()) << "with itself";
  b.on_rendezvous("a", "b", Source::kProximity, at(0));
  ASSERT_EQ(kinds(b.on_offer("a", offer[0].session, at(0.1))), std::vector<Kind>{Kind::kCompute});
  EXPECT_TRUE(b.on_offer("a", offer[0].session, at(0.2)).empty()) << "a duplicate offer while computing";
  EXPECT_TRUE(a.on_reply("b", offer[0].session + 7, at(0.3)).empty()) << "a reply to another offer";
  EXPECT_TRUE(b.on_reply("a", offer[0].session, at(0.3)).empty()) << "the computing side takes no reply";
}

TEST(Exchange, WeakMatchesAreRetriedWithinTheWindowWhileTogether) {
  Exchange b("b", config());
  b.on_rendezvous("a", "b", Source::kCommand, at(0));
  int attempts = 0;
  double t = 0.0;
  for (;;) {
    ASSERT_EQ(kinds(b.on_offer("a", 1, at(t))), std::vector<Kind>{Kind::kCompute});
    ++attempts;
    const Finished f = b.finished("a", Outcome::kRetryable, at(t + 0.2));
    if (!f.retry) break;
    EXPECT_TRUE(b.tick(at(t + 1.0)).empty()) << "not before retry_period_s";
    const auto due = b.tick(at(t + 1.2));
    ASSERT_EQ(kinds(due), std::vector<Kind>{Kind::kAnnounce});
    EXPECT_EQ(due[0].source, Source::kRetry);
    EXPECT_EQ(due[0].agent_a, "a");
    t += 1.2;
    EXPECT_TRUE(b.on_rendezvous(due[0].agent_a, due[0].agent_b, due[0].source, at(t)).empty());
  }
  // Attempts at 0, 1.2, 2.4, 3.6 and 4.8 s; after the last (ended at 5.0 s)
  // the next would come at 6.0 s, past 5 s after the first attempt.
  EXPECT_EQ(attempts, 5);
  // A rejection that a later scan cannot change is not retried.
  Exchange c("c", config());
  c.on_rendezvous("a", "c", Source::kCommand, at(0));
  c.on_offer("a", 1, at(0));
  EXPECT_FALSE(c.finished("a", Outcome::kRejected, at(0.1)).retry);
  EXPECT_TRUE(c.tick(at(5)).empty());
}

TEST(Exchange, ProximityRetriesNeedAFreshReadingAndProximityCoolsDown) {
  Exchange b("b", config());
  const auto announce = b.on_proximity("a", 2.0, std::numeric_limits<double>::quiet_NaN(), at(0));
  ASSERT_EQ(kinds(announce), std::vector<Kind>{Kind::kAnnounce});
  EXPECT_EQ(announce[0].source, Source::kProximity);
  EXPECT_TRUE(b.on_proximity("c", 9.0, -80.0, at(0)).empty()) << "far and weak";
  EXPECT_EQ(b.on_proximity("c", std::numeric_limits<double>::quiet_NaN(), -40.0, at(0)).size(), 1u) << "strong signal";
  // proximity_max_distance_m 0: no distance starts one, not even 0 m (the readings only give ranges).
  ProtocolConfig ranges_only = config();
  ranges_only.proximity_max_distance_m = 0.0;
  Exchange r("r", ranges_only);
  EXPECT_TRUE(r.on_proximity("a", 0.0, std::numeric_limits<double>::quiet_NaN(), at(0)).empty());
  EXPECT_TRUE(r.on_proximity("a", 0.5, std::numeric_limits<double>::quiet_NaN(), at(0)).empty());
  b.on_rendezvous("b", "a", Source::kProximity, at(0));
  b.on_offer("a", 1, at(0.1));
  EXPECT_TRUE(b.finished("a", Outcome::kRetryable, at(0.2)).retry) << "the reading is fresh";
  b.tick(at(1.3));  // the retry
  b.on_rendezvous("a", "b", Source::kRetry, at(1.3));
  b.on_offer("a", 1, at(1.3));
  EXPECT_FALSE(b.finished("a", Outcome::kRetryable, at(2.5)).retry) << "no reading for 2.5 s: apart";
  // Merged: proximity starts nothing with the peer for cooldown_s.
  Exchange d("d", config());
  d.on_proximity("a", 1.0, 0.0, at(0));
  d.on_rendezvous("d", "a", Source::kProximity, at(0));
  d.on_offer("a", 1, at(0));
  d.finished("a", Outcome::kMerged, at(1));
  EXPECT_TRUE(d.on_proximity("a", 1.0, 0.0, at(20)).empty());
  EXPECT_TRUE(d.on_rendezvous("a", "d", Source::kProximity, at(20)).empty()) << "the peer's announcement too";
  EXPECT_EQ(kinds(d.on_proximity("a", 1.0, 0.0, at(31.5))), std::vector<Kind>{Kind::kAnnounce});
  // ... but a command does.
  Exchange e("e", config());
  e.on_rendezvous("e", "a", Source::kProximity, at(0));
  e.on_offer("a", 1, at(0));
  e.finished("a", Outcome::kMerged, at(1));
  e.on_rendezvous("a", "e", Source::kCommand, at(2));
  EXPECT_TRUE(e.in_session("a"));
}

TEST(Exchange, APeerThatVanishesIsAbandonedAndItsLateReplyStillMerged) {
  Exchange a("a", config());
  const auto offer = a.on_rendezvous("a", "b", Source::kSchedule, at(0));
  a.offer_sent("b", offer[0].session, at(0.5));
  EXPECT_TRUE(a.tick(at(10.2)).empty()) << "the deadline runs from the offer";
  const auto gone = a.tick(at(10.6));
  ASSERT_EQ(kinds(gone), std::vector<Kind>{Kind::kAbandoned});
  EXPECT_FALSE(gone[0].waited_for_offer);
  EXPECT_EQ(gone[0].source, Source::kSchedule);
  EXPECT_NEAR(gone[0].elapsed_s, 10.6, 1e-12);
  EXPECT_FALSE(a.in_session("b"));
  // The peer merged after all: its reply is merged too, so both maps agree.
  const auto late = a.on_reply("b", offer[0].session, at(12));
  ASSERT_EQ(kinds(late), std::vector<Kind>{Kind::kMergeReply});
  EXPECT_EQ(late[0].source, Source::kLateReply);
  a.finished("b", Outcome::kMerged, at(12.1));
  EXPECT_TRUE(a.on_reply("b", offer[0].session, at(13)).empty()) << "only once";
  // The computing side gives up on an offer that never comes.
  Exchange c("c", config());
  c.on_rendezvous("a", "c", Source::kCommand, at(0));
  const auto no_offer = c.tick(at(10));
  ASSERT_EQ(kinds(no_offer), std::vector<Kind>{Kind::kAbandoned});
  EXPECT_TRUE(no_offer[0].waited_for_offer);
  EXPECT_EQ(c.sessions(), 0u);
  // A step that is busy has no deadline (a long match is not cut short).
  Exchange d("d", config());
  d.on_rendezvous("a", "d", Source::kCommand, at(0));
  d.on_offer("a", 1, at(1));
  EXPECT_TRUE(d.tick(at(60)).empty());
  EXPECT_TRUE(d.in_session("a"));
}

TEST(Exchange, CrossedOffersAndOffersWithoutARendezvous) {
  // The greater name computes even when both sides offered.
  Exchange b("b", config());
  const auto own = b.on_rendezvous("b", "c", Source::kCommand, at(0));  // b < c: b offers
  ASSERT_EQ(kinds(own), std::vector<Kind>{Kind::kSendOffer});
  EXPECT_TRUE(b.on_offer("c", 5, at(0.1)).empty()) << "c offered too: c computes, b's offer stands";
  Exchange c("c", config());
  c.on_rendezvous("b", "c", Source::kCommand, at(0));
  EXPECT_EQ(kinds(c.on_offer("b", own[0].session, at(0.1))), std::vector<Kind>{Kind::kCompute});
  // An offer whose rendezvous was never seen: taken, and the rendezvous
  // that comes after it ignored.
  Exchange d("d", config());
  const auto taken = d.on_offer("a", 3, at(0));
  ASSERT_EQ(kinds(taken), std::vector<Kind>{Kind::kCompute});
  EXPECT_EQ(taken[0].source, Source::kOffer);
  d.finished("a", Outcome::kMerged, at(0.5));
  EXPECT_TRUE(d.on_rendezvous("a", "d", Source::kCommand, at(0.6)).empty());
  EXPECT_FALSE(d.in_session("a"));
}

TEST(Exchange, TheScheduleIsAnnouncedByTheComputingAgentAtItsStamp) {
  const std::vector<Meeting> schedule = {{100.0, 102.0, "robot2", "robot3"}, {50.0, 51.0, "robot1", "robot3"},
                                         {70.0, 70.0, "robot1", "robot2"}};
  Exchange r3("robot3", config(), schedule), r2("robot2", config(), schedule);
  EXPECT_EQ(r3.next_stamp_due(), 50.0);
  EXPECT_EQ(r2.next_stamp_due(), 70.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(r3.tick({200.0, nan}).empty()) << "no clock yet";
  EXPECT_EQ(kinds(r3.tick({0, 50.0})), std::vector<Kind>{Kind::kAnnounce});
  EXPECT_EQ(kinds(r2.tick({0, 70.0})), std::vector<Kind>{Kind::kAnnounce}) << "robot2 computes with robot1";
  ASSERT_EQ(r2.next_stamp_due(), 100.0);
  EXPECT_TRUE(r2.tick({0, 100.0}).empty()) << "robot3 announces";
  const auto due = r3.tick({0, 100.0});
  ASSERT_EQ(due.size(), 1u);
  EXPECT_EQ(due[0].agent_a, "robot2");
  EXPECT_EQ(due[0].source, Source::kSchedule);
  // A meeting long over when the clock gets there (a bag played from later): skipped.
  Exchange late("robot3", config(), {{10.0, 11.0, "robot1", "robot3"}});
  EXPECT_TRUE(late.tick({0, 12.5}).empty());
  EXPECT_EQ(late.next_stamp_due(), std::numeric_limits<double>::infinity());
  // Retries of a scheduled meeting stop at its end.
  r3.on_rendezvous("robot2", "robot3", Source::kSchedule, {0, 100.0});
  r3.on_offer("robot2", 1, {0, 100.0});
  EXPECT_TRUE(r3.finished("robot2", Outcome::kRetryable, {0.1, 101.0}).retry);
  r3.tick({1.2, 101.2});
  r3.on_rendezvous("robot2", "robot3", Source::kRetry, {1.2, 101.2});
  r3.on_offer("robot2", 1, {1.2, 101.2});
  EXPECT_FALSE(r3.finished("robot2", Outcome::kRetryable, {1.3, 102.5}).retry) << "past its end (102 s)";
  // A scheduled meeting told as a command (an offline scenario's): its end bounds the retries too.
  Exchange told("b", config(), {{10.0, 10.5, "a", "b", Source::kCommand}});
  const auto announced = told.tick({0, 10.0});
  ASSERT_EQ(announced.size(), 1u);
  EXPECT_EQ(announced[0].source, Source::kCommand);
  told.on_rendezvous("a", "b", Source::kCommand, {0, 10.0});
  told.on_offer("a", 1, {0, 10.0});
  EXPECT_FALSE(told.finished("a", Outcome::kRetryable, {0.1, 10.0}).retry) << "10 + 1 s is past its end (10.5 s)";
}

TEST(Exchange, SourcesRoundTripAndBadConfigsAreRefused) {
  for (Source s : {Source::kCommand, Source::kProximity, Source::kSchedule, Source::kRetry, Source::kOffer,
                   Source::kLateReply}) {
    EXPECT_EQ(parse_source(to_string(s)), s);
  }
  EXPECT_FALSE(parse_source("Schedule"));
  EXPECT_FALSE(parse_source(""));
  ProtocolConfig c = config();
  c.retry_period_s = 0.0;
  EXPECT_THROW(Exchange("a", c), std::invalid_argument);
  EXPECT_THROW(Exchange("", config()), std::invalid_argument);
}

TEST(Exchange, TheRendezvousFileIsReadOneWay) {
  const std::string dir = flock_slam::testing::temp_dir();
  flock_slam::testing::write_file(dir + "/r.yaml",
                                  "events:\n  - {robots: [robot2, robot3], closest: 118.3, end: 119.9}\n"
                                  "  - {robots: [robot1, robot2], closest: 0}\n");
  const std::vector<Meeting> m = read_rendezvous_file(dir + "/r.yaml");
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].agent_b, "robot3");
  EXPECT_DOUBLE_EQ(m[0].end_s, 119.9);
  EXPECT_DOUBLE_EQ(m[1].end_s, 0.0) << "no end: the closest approach";
  for (const char* bad : {"events:\n  - {robots: [robot1, robot1], closest: 3}\n",
                          "events:\n  - {robots: [robot1], closest: 3}\n",
                          "events:\n  - {robots: [robot1, robot2], closest: -1}\n",
                          "events:\n  - {robots: [robot1, robot2]}\n", "nothing: here\n"}) {
    flock_slam::testing::write_file(dir + "/bad.yaml", bad);
    try {
      read_rendezvous_file(dir + "/bad.yaml");
      ADD_FAILURE() << "no error for " << bad;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace flock_slam::flock
