// Time of one exchange over the DDS link against map size: a sender
// (as an offering robot) sends FlockExchange envelopes carrying maps of
// each size; an echo (the peer) answers each with a small envelope; the
// sender times offer -> answer on the wall clock. Same participant and QoS
// as flock_dds_link. scripts/flock_dds_bench runs the two in network
// namespaces behind the delaying, lossy switch.
//   flock_bench_dds --role echo|send --address IP --peer IP [--sizes-mb 0.25,0.5,1,2,4] [--repeats 5]
//                   [--max-message-bytes 1400] [--security-dir DIR] [--domain D]
// --security-dir: DDS Security on, with the flock folder of a robot named as
// the role (./flock keys add FLOCK send / echo); off without it.

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "flock_slam/ros/dds/wire.h"
#include "flock_slam/ros/dds_link.h"

namespace {

using flock_slam::dds::Kind;
using Clock = std::chrono::steady_clock;

// A participant whose inbox collects what the other sends.
struct Endpoint {
  explicit Endpoint(const flock_slam::ros_bridge::DdsLinkParams& p)
      : me(p.agent_id), participant(p, [this](const flock_dds::Envelope& e, const std::string&) {
          if (e.sender() == me) return;
          std::lock_guard<std::mutex> lock(mutex);
          inbox.push_back(e);
          cv.notify_all();
        }) {}
  bool matched() const { return participant.peer_matched(); }
  std::string me;
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<flock_dds::Envelope> inbox;
  flock_slam::ros_bridge::FlockParticipant participant;  // last: its handler uses the members above
};

std::string arg(int argc, char** argv, const std::string& name, const std::string& fallback) {
  for (int i = 1; i + 1 < argc; ++i) {
    if (argv[i] == name) return argv[i + 1];
  }
  return fallback;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string role = arg(argc, argv, "--role", "");
  if (role != "send" && role != "echo") {
    std::fprintf(stderr, "usage: flock_bench_dds --role echo|send --address IP --peer IP [--sizes-mb L] [--repeats N]\n");
    return 2;
  }
  flock_slam::ros_bridge::DdsLinkParams p;
  p.agent_id = role;
  p.domain_id = std::stoi(arg(argc, argv, "--domain", "78"));
  p.security_dir = arg(argc, argv, "--security-dir", "");
  p.security = !p.security_dir.empty();
  p.address = arg(argc, argv, "--address", "127.0.0.1");
  p.participant_index = role == "send" ? 0 : 1;
  p.peers = {arg(argc, argv, "--peer", "127.0.0.1")};
  p.peer_indices = 2;
  p.max_message_bytes = std::stoi(arg(argc, argv, "--max-message-bytes", "1400"));
  const int repeats = std::stoi(arg(argc, argv, "--repeats", "5"));
  std::vector<double> sizes;
  std::stringstream list(arg(argc, argv, "--sizes-mb", "0.25,0.5,1,2,4"));
  for (std::string item; std::getline(list, item, ',');) sizes.push_back(std::stod(item));
  Endpoint end(p);
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (!end.matched()) {
    if (Clock::now() > deadline) {
      std::fprintf(stderr, "flock_bench_dds: the peer was never discovered\n");
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::uint64_t seq = 0;
  if (role == "echo") {
    const int total = repeats * static_cast<int>(sizes.size());
    for (int n = 0; n < total; ++n) {
      std::unique_lock<std::mutex> lock(end.mutex);
      if (!end.cv.wait_for(lock, std::chrono::seconds(120), [&] { return !end.inbox.empty(); })) return 1;
      const flock_dds::Envelope in = end.inbox.front();
      end.inbox.erase(end.inbox.begin());
      lock.unlock();
      flock_slam::MergeReport ack;
      ack.bytes_received = in.payload().size();
      flock_dds::Envelope out = flock_slam::dds::wrap(Kind::kMergeReport, ack, "echo", "", 2, in.seq());
      end.participant.write(out);
    }
    std::this_thread::sleep_for(std::chrono::seconds(3));  // the last answer acknowledged
    return 0;
  }
  std::mt19937 rng(1);
  std::printf("map_mb,repeat,exchange_ms\n");
  for (double mb : sizes) {
    for (int k = 0; k < repeats; ++k) {
      flock_slam::FlockExchange offer;
      offer.kind = flock_slam::FlockExchange::OFFER;
      offer.from_agent = "send";
      offer.to_agent = "echo";
      offer.map.data.resize(static_cast<std::size_t>(mb * (1 << 20)));
      for (auto& b : offer.map.data) b = static_cast<std::uint8_t>(rng());
      flock_dds::Envelope e = flock_slam::dds::wrap(Kind::kExchange, offer, "send", "echo", 1, ++seq);
      const auto start = Clock::now();
      end.participant.write(e);
      std::unique_lock<std::mutex> lock(end.mutex);
      if (!end.cv.wait_for(lock, std::chrono::seconds(120), [&] {
            return std::any_of(end.inbox.begin(), end.inbox.end(), [&](const auto& x) { return x.seq() == seq; });
          })) {
        std::fprintf(stderr, "flock_bench_dds: no answer for %.2f MB\n", mb);
        return 1;
      }
      end.inbox.clear();
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
      std::printf("%.2f,%d,%.1f\n", mb, k, ms);
      std::fflush(stdout);
    }
  }
  return 0;
}
