// A stranger on the flock's network (./flock masters --intruder, the
// security tests): a DDS participant with the flock's IDL, topics and QoS,
// with no certificate (security off) or with the flock folder of another
// flock (--security-dir). It listens to everything it can and, twice a
// second, injects well-formed envelopes: heartbeats of agent "intruder"
// under its own name and under a robot's (--forge), a rendezvous with that
// robot and a merge report. At the end (--duration, SIGINT or SIGTERM) it
// writes what it received (--out JSON): envelopes, payload bytes, and the
// bytes of maps (exchange envelopes).
//   flock_dds_intruder --address IP --peers IP[,IP...] --domain D --index I [--agent intruder]
//                      [--security-dir DIR] [--forge robot1] [--forger] [--duration 0] [--out FILE]
// --forger: an enrolled robot gone bad: its own heartbeats, and the rendezvous
// and merge report under --forge's name only.
// What it injects names it: heartbeats of agent NAME, rendezvous with source
// "intruder:NAME", merge reports of agent NAME; a robot's recorded topics
// show what of it got through.

#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "flock_slam/ros/dds/wire.h"
#include "flock_slam/ros/dds_link.h"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

std::string arg(int argc, char** argv, const std::string& name, const std::string& fallback) {
  for (int i = 1; i + 1 < argc; ++i) {
    if (argv[i] == name) return argv[i + 1];
  }
  return fallback;
}

struct Inbox {
  std::mutex mutex;
  std::uint64_t envelopes = 0, payload_bytes = 0, map_bytes = 0;
  std::map<std::string, std::uint64_t> from;  // by sender
  std::uint64_t nonce = 0;  // ours: what our own reader gets back of what we wrote
  void take(const flock_dds::Envelope& e) {
    if (e.link_nonce() == nonce) return;
    std::lock_guard<std::mutex> lock(mutex);
    ++envelopes;
    payload_bytes += e.payload().size();
    if (e.kind() == static_cast<std::uint8_t>(flock_slam::dds::Kind::kExchange)) map_bytes += e.payload().size();
    ++from[e.sender()];
  }
};

}  // namespace

int main(int argc, char** argv) {
  using flock_slam::dds::Kind;
  flock_slam::ros_bridge::DdsLinkParams p;
  p.agent_id = arg(argc, argv, "--agent", "intruder");
  p.address = arg(argc, argv, "--address", "127.0.0.1");
  p.domain_id = std::stoi(arg(argc, argv, "--domain", "0"));
  p.participant_index = std::stoi(arg(argc, argv, "--index", "9"));
  p.peers.clear();
  std::stringstream list(arg(argc, argv, "--peers", "127.0.0.1"));
  for (std::string item; std::getline(list, item, ',');) p.peers.push_back(item);
  p.security_dir = arg(argc, argv, "--security-dir", "");
  p.security = !p.security_dir.empty();
  p.max_message_bytes = std::stoi(arg(argc, argv, "--max-message-bytes", "65500"));
  const std::string forge = arg(argc, argv, "--forge", "robot1");
  bool forger = false;
  for (int i = 1; i < argc; ++i) forger = forger || std::string(argv[i]) == "--forger";
  const double duration = std::stod(arg(argc, argv, "--duration", "0"));
  const std::string out = arg(argc, argv, "--out", "");
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  Inbox inbox;
  inbox.nonce = (static_cast<std::uint64_t>(std::random_device{}()) << 32) | std::random_device{}();
  const std::string me = p.agent_id;
  auto take = [&](const flock_dds::Envelope& e, const std::string&) { inbox.take(e); };
  std::uint64_t sent = 0, refused = 0, forged = 0;
  std::uint64_t unauthenticated = 0;
  try {
    flock_slam::ros_bridge::FlockParticipant participant(p, take, take);
    std::uint64_t seq = 0;
    const auto start = std::chrono::steady_clock::now();
    while (!g_stop) {
      if (duration > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > duration) break;
      flock_slam::Presence beat;
      beat.agent_id = me;
      beat.map_version = 1;
      flock_slam::Rendezvous meet;
      meet.agent_a = me;
      meet.agent_b = forge;
      meet.source = "intruder:" + me;
      flock_slam::MergeReport report;
      report.agent_id = me;
      report.peer_id = forge;
      report.accepted = true;
      report.reason = "intruder:" + me;  // names its stranger whatever agent it claims
      std::vector<flock_dds::Envelope> envelopes = {
          flock_slam::dds::wrap(Kind::kPresence, beat, me, "", inbox.nonce, ++seq),
          flock_slam::dds::wrap(Kind::kRendezvous, meet, forge, "", inbox.nonce, ++seq),  // as a robot of the flock
          flock_slam::dds::wrap(Kind::kMergeReport, report, forger ? forge : me, "", inbox.nonce, ++seq)};
      if (!forger) envelopes.push_back(flock_slam::dds::wrap(Kind::kPresence, beat, forge, "", inbox.nonce, ++seq));
      if (forger) {  // under its own name, speaking for --forge inside
        flock_slam::MergeReport as_forge = report;
        as_forge.agent_id = forge;
        envelopes.push_back(flock_slam::dds::wrap(Kind::kMergeReport, as_forge, me, "", inbox.nonce, ++seq));
      }
      // Forged: the rendezvous under --forge's name, and the forger's merge reports (one under --forge's name, one
      // speaking for it) or the stranger's heartbeat under --forge's name.
      forged += forger ? 3 : 2;
      for (const flock_dds::Envelope& e : envelopes) {
        (participant.write(e, e.kind() == static_cast<std::uint8_t>(Kind::kPresence)) ? sent : refused)++;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    unauthenticated = participant.unauthenticated();
  } catch (const std::exception& error) {
    std::fprintf(stderr, "flock_dds_intruder: %s\n", error.what());
    return 1;
  }
  std::lock_guard<std::mutex> lock(inbox.mutex);
  const auto safe = [](const std::string& text) {  // what came off the network or the command line, safe for JSON
    std::string out;
    for (char c : text) out += std::isalnum(static_cast<unsigned char>(c)) || c == '_' ? c : '?';
    return out;
  };
  std::map<std::string, std::uint64_t> by_name;
  for (const auto& [sender, count] : inbox.from) by_name[safe(sender)] += count;
  std::string from;
  for (const auto& [name, count] : by_name) from += (from.empty() ? "" : ", ") + ("\"" + name + "\": " + std::to_string(count));
  std::vector<char> json(1024 + from.size() + me.size() * 4);
  std::snprintf(json.data(), json.size(),
                "{\"agent\": \"%s\", \"secure\": %s, \"received\": %llu, \"received_bytes\": %llu, "
                "\"received_map_bytes\": %llu, \"received_from\": {%s}, \"sent\": %llu, \"refused_writes\": %llu, "
                "\"unauthenticated_seen\": %llu, \"forged\": %llu}\n",
                safe(me).c_str(), p.security ? "true" : "false", static_cast<unsigned long long>(inbox.envelopes),
                static_cast<unsigned long long>(inbox.payload_bytes), static_cast<unsigned long long>(inbox.map_bytes),
                from.c_str(), static_cast<unsigned long long>(sent), static_cast<unsigned long long>(refused),
                static_cast<unsigned long long>(unauthenticated), static_cast<unsigned long long>(forged));
  if (out.empty()) {
    std::fputs(json.data(), stdout);
  } else if (FILE* f = std::fopen(out.c_str(), "w")) {
    std::fputs(json.data(), f);
    std::fclose(f);
  } else {
    std::fprintf(stderr, "flock_dds_intruder: cannot write %s\n", out.c_str());
    return 1;
  }
  return 0;
}
