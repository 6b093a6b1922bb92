// DDS Security between robots (docs/flock_dds.md, "A flock no stranger can
// join"), participant against participant on loopback: a flock made with
// scripts/flock_keys (init, add, revoke), robots as flock_dds_link makes
// them (FlockParticipant), strangers as an attacker would: no certificate,
// a certificate of another flock's CA, a revoked robot's old folder. What a
// robot sends must reach enrolled robots only, whole and labelled with the
// partition its permissions name, and nothing from a stranger may reach a
// robot. (The link's refusal of a sender that is not that partition is
// dds_link_test's; tampering on the wire is test_secure_flock.py's.)
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "flock_slam/ros/dds/wire.h"
#include "flock_slam/ros/dds_link.h"

namespace {

using flock_slam::dds::Kind;
using flock_slam::ros_bridge::DdsLinkParams;
using flock_slam::ros_bridge::FlockParticipant;

const std::string kSource = FLOCK_SOURCE_DIR;

bool wait_for(const std::function<bool()>& done, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return done();
}

int keys(const std::string& args) {
  return std::system(("/usr/bin/python3 " + kSource + "/scripts/flock_keys " + args + " > /dev/null").c_str());
}

// One robot or stranger: what it received, with the writer's partition.
class Node {
 public:
  struct Got {
    std::string sender, writer;
    std::uint8_t kind;
    std::size_t bytes;
  };
  Node(const std::string& name, int index, const std::string& security_dir, int domain) : name_(name) {
    DdsLinkParams p;
    p.agent_id = name;
    p.domain_id = domain;
    p.participant_index = index;
    p.peer_indices = 8;
    p.security = !security_dir.empty();
    p.security_dir = security_dir;
    auto take = [this](const flock_dds::Envelope& e, const std::string& writer) {
      if (e.link_nonce() == nonce_) return;  // our own, matched by our own reader
      std::lock_guard<std::mutex> lock(mutex_);
      got_.push_back({e.sender(), writer, e.kind(), e.payload().size()});
    };
    participant_ = std::make_unique<FlockParticipant>(p, take, take);
  }
  void send(Kind kind, std::size_t bytes, const std::string& sender = "") {
    flock_slam::FlockExchange offer;
    offer.kind = flock_slam::FlockExchange::OFFER;
    offer.from_agent = name_;
    offer.map.data.assign(bytes, 0x5A);
    flock_slam::Presence beat;
    beat.agent_id = name_;
    const std::string from = sender.empty() ? name_ : sender;
    const flock_dds::Envelope e = kind == Kind::kExchange ? flock_slam::dds::wrap(kind, offer, from, "", nonce_, ++seq_)
                                                          : flock_slam::dds::wrap(kind, beat, from, "", nonce_, ++seq_);
    ASSERT_TRUE(participant_->write(e, kind == Kind::kPresence));
  }
  std::vector<Got> got() {
    std::lock_guard<std::mutex> lock(mutex_);
    return got_;
  }
  std::size_t from(const std::string& writer) {
    std::size_t n = 0;
    for (const Got& g : got()) n += g.writer == writer;
    return n;
  }
  FlockParticipant& participant() { return *participant_; }

 private:
  std::string name_;
  std::uint64_t nonce_ = std::random_device{}(), seq_ = 0;
  std::mutex mutex_;
  std::vector<Got> got_;
  std::unique_ptr<FlockParticipant> participant_;
};

class DdsSecurity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = ::testing::TempDir() + "flock_keys_" + std::to_string(std::random_device{}());
    ASSERT_EQ(keys("init " + dir_ + "/flock --flock ours"), 0);
    for (const char* robot : {"robot1", "robot2", "robot3"}) ASSERT_EQ(keys("add " + dir_ + "/flock " + robot), 0);
    ASSERT_EQ(keys("init " + dir_ + "/other --flock theirs"), 0);
    ASSERT_EQ(keys("add " + dir_ + "/other intruder"), 0);
  }
  static void TearDownTestSuite() { std::system(("rm -rf " + dir_).c_str()); }
  static std::string robot(const std::string& name) { return dir_ + "/flock/robots/" + name; }
  static std::string dir_;
  // A domain per test: participants of one test never meet another's.
  int domain_ = 100 + static_cast<int>(std::random_device{}() % 100);
};
std::string DdsSecurity::dir_;

TEST_F(DdsSecurity, EnrolledRobotsExchangeMapsLabelledWithTheirPartition) {
  Node r1("robot1", 0, robot("robot1"), domain_);
  Node r2("robot2", 1, robot("robot2"), domain_);
  ASSERT_TRUE(wait_for([&] { return r1.participant().peer_matched() && r2.participant().peer_matched(); }, 30.0))
      << "two enrolled robots never authenticated each other";
  r1.send(Kind::kExchange, 1500000);
  r1.send(Kind::kPresence, 0);
  ASSERT_TRUE(wait_for([&] { return r2.from("robot1") >= 2; }, 20.0));
  for (const Node::Got& g : r2.got()) {
    EXPECT_EQ(g.writer, "robot1");
    EXPECT_EQ(g.sender, "robot1");
  }
  std::size_t map_bytes = 0;
  for (const Node::Got& g : r2.got()) {
    if (g.kind == static_cast<std::uint8_t>(Kind::kExchange)) map_bytes = g.bytes;
  }
  flock_slam::FlockExchange offer;
  offer.from_agent = "robot1";
  EXPECT_EQ(map_bytes, flock_slam::dds::serialize_ros(offer).size() + 1500000) << "the map arrived whole";
  // robot2 writes as robot1: DDS lets it through labelled with robot2's partition, which is what the link checks.
  r2.send(Kind::kPresence, 0, "robot1");
  ASSERT_TRUE(wait_for([&] { return r1.from("robot2") >= 1; }, 10.0));
  EXPECT_EQ(r1.got().back().sender, "robot1");
  EXPECT_EQ(r1.got().back().writer, "robot2");
}

TEST_F(DdsSecurity, ARobotCannotWriteInAnotherRobotsPartition) {
  // robot2's folder, robot1's name: its own access control refuses the writer (permissions: partition robot2 only).
  try {
    Node wrong("robot1", 0, robot("robot2"), domain_);
    ADD_FAILURE() << "a writer in another robot's partition was created";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("partition 'robot1'"), std::string::npos) << error.what();
  }
  // Its own name: fine.
  EXPECT_NO_THROW(Node("robot2", 0, robot("robot2"), domain_));
  // Whose folder it is (read_dds_link_params refuses to start robot1 with it).
  EXPECT_EQ(flock_slam::ros_bridge::certificate_robot(robot("robot2")), "robot2");
}

TEST_F(DdsSecurity, StrangersNeitherReadNorInject) {
  Node r1("robot1", 0, robot("robot1"), domain_);
  Node r2("robot2", 1, robot("robot2"), domain_);
  Node plain("intruder", 2, "", domain_);                                     // no certificate
  Node foreign("intruder", 3, dir_ + "/other/robots/intruder", domain_);      // another flock's CA
  ASSERT_TRUE(wait_for([&] { return r1.participant().peer_matched() && r2.participant().peer_matched(); }, 30.0));
  ASSERT_TRUE(wait_for([&] { return r1.participant().unauthenticated() > 0; }, 20.0))
      << "robot1 never saw (and refused) a stranger";
  for (int k = 0; k < 10; ++k) {
    r1.send(Kind::kExchange, 200000);
    r1.send(Kind::kPresence, 0);
    plain.send(Kind::kPresence, 0, "robot1");
    plain.send(Kind::kExchange, 1000);
    foreign.send(Kind::kPresence, 0);
    foreign.send(Kind::kExchange, 1000, "robot1");
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  ASSERT_TRUE(wait_for([&] { return r2.from("robot1") >= 20; }, 20.0)) << "the robots' own traffic stopped";
  std::this_thread::sleep_for(std::chrono::seconds(1));
  EXPECT_EQ(plain.got().size(), 0u) << "a participant with no certificate read the flock";
  EXPECT_EQ(foreign.got().size(), 0u) << "a participant of another flock's CA read the flock";
  for (Node* robot : {&r1, &r2}) {
    for (const Node::Got& g : robot->got()) EXPECT_TRUE(g.writer == "robot1" || g.writer == "robot2") << g.writer;
  }
  EXPECT_FALSE(plain.participant().peer_matched());
  EXPECT_FALSE(foreign.participant().peer_matched());
}

TEST_F(DdsSecurity, ARevokedRobotIsRefusedOnceTheOthersHaveTheNewPermissions) {
  // Revoke on a copy of the flock: the other tests keep theirs.
  const std::string flock = dir_ + "/revoking";
  ASSERT_EQ(std::system(("cp -a " + dir_ + "/flock " + flock + " && cp -a " + flock + "/robots/robot3 " + dir_ +
                         "/robot3_before").c_str()), 0);
  {
    // Before: robot3 is one of the flock.
    Node r1("robot1", 0, flock + "/robots/robot1", domain_);
    Node r3("robot3", 2, dir_ + "/robot3_before", domain_);
    ASSERT_TRUE(wait_for([&] { return r1.participant().peer_matched(); }, 30.0));
    // Participants matched is not yet writer and reader matched, and a
    // sample written before that is not delivered (volatile): r3 repeats it.
    EXPECT_TRUE(wait_for([&] {
      r3.send(Kind::kPresence, 0);
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      return r1.from("robot3") >= 1;
    }, 10.0));
  }
  ASSERT_EQ(keys("revoke " + flock + " robot3"), 0);
  struct stat st {};
  EXPECT_NE(::stat((flock + "/robots/robot3").c_str(), &st), 0) << "the revoked robot's folder is still there";
  ASSERT_EQ(::stat((flock + "/robots/robot1/key.pem").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  domain_ = domain_ == 199 ? 100 : domain_ + 1;  // a fresh domain: nothing remembered from before
  Node r1("robot1", 0, flock + "/robots/robot1", domain_);
  Node r2("robot2", 1, flock + "/robots/robot2", domain_);
  Node r3("robot3", 2, dir_ + "/robot3_before", domain_);  // still has its (valid, but old) certificate and permissions
  ASSERT_TRUE(wait_for([&] { return r1.participant().peer_matched() && r2.participant().peer_matched(); }, 30.0))
      << "the re-issued robots do not accept each other";
  for (int k = 0; k < 10; ++k) {
    r3.send(Kind::kPresence, 0);
    r3.send(Kind::kExchange, 1000);
    r1.send(Kind::kPresence, 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  ASSERT_TRUE(wait_for([&] { return r2.from("robot1") >= 10; }, 20.0));
  EXPECT_EQ(r1.from("robot3") + r2.from("robot3"), 0u) << "a revoked robot reached the flock";
  EXPECT_EQ(r3.got().size(), 0u) << "a revoked robot still reads the flock";
}

TEST_F(DdsSecurity, AFlockFolderMustBeWholeAndItsKeyPrivate) {
  using flock_slam::ros_bridge::certificate_robot;
  const std::string copy = dir_ + "/copy";
  ASSERT_EQ(std::system(("cp -a " + robot("robot1") + " " + copy).c_str()), 0);
  EXPECT_EQ(certificate_robot(copy), "robot1");
  ASSERT_EQ(::chmod((copy + "/key.pem").c_str(), 0644), 0);
  EXPECT_THROW(certificate_robot(copy), std::runtime_error) << "a private key others can read";
  ASSERT_EQ(::chmod((copy + "/key.pem").c_str(), 0600), 0);
  ASSERT_EQ(std::remove((copy + "/permissions.p7s").c_str()), 0);
  EXPECT_THROW(certificate_robot(copy), std::runtime_error) << "no permissions";
  EXPECT_THROW(certificate_robot(dir_ + "/nonexistent"), std::runtime_error);
  EXPECT_THROW(certificate_robot("flock/robots/robot1"), std::runtime_error) << "a relative folder";
  // A datagram too small for a handshake message: refused at once, not a flock that never forms.
  DdsLinkParams p;
  p.agent_id = "robot1";
  p.security_dir = robot("robot1");
  p.max_message_bytes = 1400;
  try {
    flock_slam::ros_bridge::participant_qos(p);
    ADD_FAILURE() << "security with 1400-byte datagrams accepted";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("at least 8192"), std::string::npos) << error.what();
  }
}

}  // namespace
