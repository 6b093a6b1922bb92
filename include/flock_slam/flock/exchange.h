// The flock's rendezvous protocol (method.md §4) as a pure state machine,
// one per agent: what to do when two agents are to meet, when an offer or a
// reply comes, when a match ends, and when time passes. It performs nothing
// itself: each call returns the actions its caller performs (publish a
// rendezvous, send an offer, compute, merge a reply, report an abandoned
// exchange). The clock is the caller's: flock_slam_node's MultiAgentHandler
// passes wall and ROS time, the offline flock (flock_runner) its simulated
// clock, so the node and `flock offline` run the same protocol.
//
// The rules. Whoever announces a rendezvous and in whichever order, the agent
// with the greater name computes the relative pose: the two agree on their
// roles without a word. The other sends an offer (its map and scan); the
// computing agent matches, merges and replies; the other merges the reply.
// A session with a peer whose offer or reply does not come within
// exchange_timeout_s is abandoned (reported, and the peer cooled down); a
// reply that comes after all is still merged, so both maps agree. A match
// that comes out weak or ambiguous is tried again every retry_period_s while
// the two are still together (a fresh proximity reading, the scheduled
// meeting not over by the retry, or, when told to meet, the window alone), for at
// most retry_window_s after the first attempt. Proximity starts nothing with
// a peer for cooldown_s after a merge or a series of attempts that ran out.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace flock_slam::flock {

// Why a rendezvous happens. On the wire as its name (to_string).
enum class Source : std::uint8_t { kCommand, kProximity, kSchedule, kRetry, kOffer, kLateReply };
const char* to_string(Source source);
// The wire name back; nullopt for a name this version does not know.
std::optional<Source> parse_source(const std::string& name);

// Every timing of the protocol (config/flock.yaml, `protocol:`).
struct ProtocolConfig {
  double exchange_timeout_s = 10.0;        // a peer's offer or reply must come this soon (steady clock)
  double proximity_max_distance_m = 3.0;   // a proximity reading this near starts a rendezvous (0: none does) ...
  double proximity_min_signal_dbm = -50.0; // ... or a signal this strong
  double proximity_fresh_s = 2.0;          // a reading counts this long (retries need a fresh one)
  double cooldown_s = 30.0;                // proximity starts nothing with a peer this long after a merge
  double retry_period_s = 1.0;             // a weak or ambiguous match is tried again this often ...
  double retry_window_s = 5.0;             // ... for this long after the first attempt (0: one attempt)
  double schedule_grace_s = 1.0;           // a scheduled meeting is still announced this long after its end
  double tick_period_s = 0.1;              // how often the node calls tick() (the offline flock: exactly when due)
  double offer_wait_s = 0.5;               // the node's offer waits at most this long (wall) for its map to reach
                                           // the rendezvous' stamp (offline every map has: one clock)
  double hold_max_s = 1.0;                 // from sending its offer (or taking one) to the merge, a node holds newer
                                           // scans at most this long (wall): the meeting is atomic for its map, as offline
};
void validate(const ProtocolConfig& config);  // throws std::invalid_argument naming the key

// One scheduled meeting (the simulator's rendezvous file: stamps of the bag).
struct Meeting {
  double at_s = 0.0;   // closest approach: announced then
  double end_s = 0.0;  // the two are together until then (retries stop)
  std::string agent_a, agent_b;
  Source source = Source::kSchedule;  // announced as (a scenario may say kCommand: the window alone limits retries)
};
// Reads the simulator's rendezvous file (`events:` with `robots: [a, b]`,
// `closest` and optionally `end`, bag times in s). Throws
// std::runtime_error naming the file and the event on a bad entry.
std::vector<Meeting> read_rendezvous_file(const std::string& path);

// A scan's stamp (ns, read as s) and a time given in s may differ in the last
// bit: within this, a scan "at" a meeting's time is at it (node and offline alike).
constexpr double kStampTolerance_s = 1e-6;

// An instant on the caller's two clocks: a steady one for timeouts, retries
// and cooldowns (wall time on a robot), and the stamp clock of the scans for
// the schedule (ROS time; NaN while there is none yet).
struct Instant {
  double steady_s = 0.0;
  double stamp_s = 0.0;
};

// What the caller is to do.
struct Action {
  enum class Kind {
    kAnnounce,    // publish a rendezvous of agent_a and agent_b (source)
    kSendOffer,   // build and send the offer `session` to `peer`, then call offer_sent()
    kCompute,     // match the peer's offer `session`, merge, reply, then call finished()
    kMergeReply,  // merge the peer's reply `session`, then call finished()
    kAbandoned,   // the session with `peer` timed out: report it (nothing else to do)
  };
  Kind kind = Kind::kAnnounce;
  std::string peer;
  std::uint32_t session = 0;
  Source source = Source::kCommand;  // of the rendezvous (kAnnounce) or of the session (others)
  std::string agent_a, agent_b;      // kAnnounce
  bool waited_for_offer = false;     // kAbandoned: it was the offer (not the reply) that did not come
  double elapsed_s = 0.0;            // kAbandoned: how long the session lasted
};

// How a compute or merge step ended (finished()).
enum class Outcome { kMerged, kRetryable, kRejected, kFailed };

struct Finished {
  double elapsed_s = 0.0;  // the session's duration (0 when there was none)
  bool retry = false;      // a retry is due retry_period_s from now
};

class Exchange {
 public:
  Exchange(std::string me, ProtocolConfig config, std::vector<Meeting> schedule = {});

  const std::string& me() const { return me_; }
  const ProtocolConfig& config() const { return config_; }
  // The computing agent of a pair: the greater name.
  static const std::string& computing_agent(const std::string& a, const std::string& b) { return a < b ? b : a; }

  // Told to meet `peer` (a service call): announce it.
  std::vector<Action> command(const std::string& peer) const;
  // A proximity reading of `peer` (NaN: not measured).
  std::vector<Action> on_proximity(const std::string& peer, double distance_m, double signal_dbm, Instant now);
  // A rendezvous seen on the flock's topic (also the ones this agent announced).
  std::vector<Action> on_rendezvous(const std::string& agent_a, const std::string& agent_b, Source source, Instant now);
  // The offer of kSendOffer went out: its reply is awaited from now.
  void offer_sent(const std::string& peer, std::uint32_t session, Instant now);
  std::vector<Action> on_offer(const std::string& peer, std::uint32_t session, Instant now);
  std::vector<Action> on_reply(const std::string& peer, std::uint32_t session, Instant now);
  // A kCompute or kMergeReply step with `peer` ended (or a kSendOffer could
  // not be built: kFailed). Ends the session.
  Finished finished(const std::string& peer, Outcome outcome, Instant now);
  // Timeouts, due retries and scheduled meetings.
  std::vector<Action> tick(Instant now);

  // The earliest steady time at which tick() may act (infinity: none), and
  // the earliest stamp of a scheduled meeting not yet due; for the offline
  // flock, which ticks exactly then.
  double next_steady_due() const;
  double next_stamp_due() const;
  bool in_session(const std::string& peer) const { return sessions_.count(peer) != 0; }
  std::size_t sessions() const { return sessions_.size(); }

 private:
  struct Session {
    double started_s = 0.0;
    bool computing = false;
    std::uint32_t id = 0;
    bool busy = false;  // computing or merging: no deadline
    double deadline_s = 0.0;
    Source source = Source::kCommand;
    Source origin = Source::kCommand;  // of the first attempt of a series of retries
    double first_attempt_s = 0.0;
  };
  struct Series {
    double first_s = 0.0;
    Source origin = Source::kCommand;
  };
  struct Scheduled {
    Meeting meeting;
    bool done = false;
  };
  struct Retry {
    double at_s = 0.0;
    std::string peer;
  };
  struct Reading {
    double at_s = 0.0;
    bool near = false;
  };

  bool still_together(const std::string& peer, const Session& session, Instant now) const;
  bool cooling(const std::string& peer, double now_s) const;

  std::string me_;
  ProtocolConfig config_;
  std::map<std::string, Session> sessions_;  // by peer
  std::map<std::string, double> cooldown_until_;
  std::map<std::string, Series> series_;
  std::map<std::string, std::uint32_t> given_up_;  // by peer: the offer whose reply timed out
  std::map<std::string, double> offer_taken_;      // by peer: an offer answered before its rendezvous came
  std::map<std::string, Reading> proximity_;
  std::vector<Scheduled> schedule_;
  std::vector<Retry> retries_;
  std::uint32_t next_session_ = 1;
};

}  // namespace flock_slam::flock
