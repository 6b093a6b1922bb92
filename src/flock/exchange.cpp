#include "flock_slam/flock/exchange.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace flock_slam::flock {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

struct SourceName {
  Source source;
  const char* name;
};
constexpr SourceName kSourceNames[] = {{Source::kCommand, "command"},     {Source::kProximity, "proximity"},
                                       {Source::kSchedule, "schedule"},   {Source::kRetry, "retry"},
                                       {Source::kOffer, "offer"},         {Source::kLateReply, "late reply"}};

Action announcement(const std::string& peer, const std::string& agent_a, const std::string& agent_b, Source source) {
  Action a;
  a.kind = Action::Kind::kAnnounce;
  a.peer = peer;
  a.agent_a = agent_a;
  a.agent_b = agent_b;
  a.source = source;
  return a;
}

// A step for the caller on an open session (compute, merge a reply).
Action step(Action::Kind kind, const std::string& peer, std::uint32_t session, Source source) {
  Action a;
  a.kind = kind;
  a.peer = peer;
  a.session = session;
  a.source = source;
  return a;
}

}  // namespace

const char* to_string(Source source) {
  for (const SourceName& s : kSourceNames) {
    if (s.source == source) return s.name;
  }
  return "unknown";
}

std::optional<Source> parse_source(const std::string& name) {
  for (const SourceName& s : kSourceNames) {
    if (name == s.name) return s.source;
  }
  return std::nullopt;
}

void validate(const ProtocolConfig& c) {
  const auto need = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("protocol.") + what);
  };
  need(c.exchange_timeout_s > 0.0, "exchange_timeout_s must be positive");
  need(c.proximity_max_distance_m >= 0.0, "proximity_max_distance_m must be >= 0");
  need(std::isfinite(c.proximity_min_signal_dbm), "proximity_min_signal_dbm must be finite");
  need(c.proximity_fresh_s > 0.0, "proximity_fresh_s must be positive");
  need(c.cooldown_s >= 0.0, "cooldown_s must be >= 0");
  need(c.retry_period_s > 0.0, "retry_period_s must be positive");
  need(c.retry_window_s >= 0.0, "retry_window_s must be >= 0");
  need(c.schedule_grace_s >= 0.0, "schedule_grace_s must be >= 0");
  need(c.tick_period_s > 0.0 && c.tick_period_s <= 10.0, "tick_period_s must be in (0, 10]");
  need(c.offer_wait_s >= 0.0 && c.offer_wait_s <= 60.0, "offer_wait_s must be in [0, 60]");
  need(c.hold_max_s >= 0.0 && c.hold_max_s <= 60.0, "hold_max_s must be in [0, 60]");
}

std::vector<Meeting> read_rendezvous_file(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const std::exception& error) {
    throw std::runtime_error("rendezvous file '" + path + "': " + error.what());
  }
  const YAML::Node events = root["events"];
  if (!events || !events.IsSequence()) throw std::runtime_error("rendezvous file '" + path + "': no 'events' list");
  std::vector<Meeting> out;
  for (std::size_t i = 0; i < events.size(); ++i) {
    const YAML::Node n = events[i];
    const std::string where = "rendezvous file '" + path + "': events[" + std::to_string(i) + "]";
    Meeting m;
    try {
      const auto robots = n["robots"].as<std::vector<std::string>>();
      m.at_s = n["closest"].as<double>();
      m.end_s = n["end"] ? n["end"].as<double>() : m.at_s;
      if (robots.size() != 2 || robots[0] == robots[1] || robots[0].empty() || robots[1].empty() ||
          !(m.at_s >= 0.0) || !std::isfinite(m.at_s) || !std::isfinite(m.end_s)) {
        throw std::runtime_error("");
      }
      m.agent_a = robots[0];
      m.agent_b = robots[1];
      m.end_s = std::max(m.end_s, m.at_s);
    } catch (const std::exception&) {
      throw std::runtime_error(where + " needs 'robots' (two different names) and 'closest' (bag time, s, >= 0)");
    }
    out.push_back(m);
  }
  return out;
}

Exchange::Exchange(std::string me, ProtocolConfig config, std::vector<Meeting> schedule)
    : me_(std::move(me)), config_(config) {
  if (me_.empty()) throw std::invalid_argument("an exchange needs this agent's name");
  validate(config_);
  for (Meeting& m : schedule) {
    if (m.agent_a == me_ || m.agent_b == me_) schedule_.push_back({std::move(m), false});
  }
  std::stable_sort(schedule_.begin(), schedule_.end(),
                   [](const Scheduled& x, const Scheduled& y) { return x.meeting.at_s < y.meeting.at_s; });
}

std::vector<Action> Exchange::command(const std::string& peer) const {
  return {announcement(peer, peer, me_, Source::kCommand)};
}

bool Exchange::cooling(const std::string& peer, double now_s) const {
  const auto cool = cooldown_until_.find(peer);
  return cool != cooldown_until_.end() && now_s < cool->second;
}

std::vector<Action> Exchange::on_proximity(const std::string& peer, double distance_m, double signal_dbm, Instant now) {
  if (peer.empty() || peer == me_) return {};
  // proximity_max_distance_m 0: distances start nothing (the readings only
  // give the relative pose search its ranges).
  const bool near_by_distance =
      config_.proximity_max_distance_m > 0.0 && std::isfinite(distance_m) && distance_m <= config_.proximity_max_distance_m;
  const bool near_by_signal = std::isfinite(signal_dbm) && signal_dbm >= config_.proximity_min_signal_dbm;
  const bool near = near_by_distance || near_by_signal;
  proximity_[peer] = {now.steady_s, near};
  if (!near || sessions_.count(peer) || cooling(peer, now.steady_s)) return {};
  // Both robots may measure each other: the second announcement finds the
  // session open and is a duplicate (roles come from the names).
  return {announcement(peer, me_, peer, Source::kProximity)};
}

std::vector<Action> Exchange::on_rendezvous(const std::string& agent_a, const std::string& agent_b, Source source,
                                            Instant now) {
  if ((agent_a != me_ && agent_b != me_) || agent_a == agent_b) return {};
  const std::string peer = agent_a == me_ ? agent_b : agent_a;
  const bool computing = computing_agent(me_, peer) == me_;
  const auto taken = offer_taken_.find(peer);
  if (taken != offer_taken_.end()) {
    const bool recent = now.steady_s - taken->second < config_.exchange_timeout_s;
    offer_taken_.erase(taken);
    if (computing && recent) return {};  // its offer came first and was answered
  }
  if (sessions_.count(peer)) return {};  // already exchanging: a duplicate
  // A peer in sight stays in sight: proximity starts nothing while the last
  // exchange with it is recent (commands, schedules and retries do).
  if (source == Source::kProximity && cooling(peer, now.steady_s)) return {};
  Session s;
  s.started_s = now.steady_s;
  s.computing = computing;
  s.source = source;
  s.deadline_s = now.steady_s + config_.exchange_timeout_s;
  if (source != Source::kRetry || !series_.count(peer)) series_[peer] = {now.steady_s, source};
  s.first_attempt_s = series_[peer].first_s;
  s.origin = series_[peer].origin;
  if (!computing) s.id = next_session_++;
  sessions_[peer] = s;
  if (computing) return {};  // waits for the offer
  return {step(Action::Kind::kSendOffer, peer, s.id, source)};
}

void Exchange::offer_sent(const std::string& peer, std::uint32_t session, Instant now) {
  const auto it = sessions_.find(peer);
  if (it == sessions_.end() || it->second.id != session || it->second.computing) return;  // abandoned meanwhile
  it->second.deadline_s = now.steady_s + config_.exchange_timeout_s;
}

std::vector<Action> Exchange::on_offer(const std::string& peer, std::uint32_t session, Instant now) {
  if (peer.empty() || peer == me_) return {};
  auto it = sessions_.find(peer);
  if (it != sessions_.end() && !it->second.computing) {
    // Both offered (announcements crossed, or an older peer): the greater name computes.
    if (computing_agent(me_, peer) != me_) return {};
    it->second.computing = true;
  }
  if (it == sessions_.end()) {
    // An offer without a rendezvous seen here: the peer asks; take it (and
    // ignore the rendezvous if it comes after all).
    offer_taken_[peer] = now.steady_s;
    Session s;
    s.started_s = s.first_attempt_s = now.steady_s;
    s.computing = true;
    s.source = s.origin = Source::kOffer;
    series_[peer] = {s.first_attempt_s, s.origin};
    it = sessions_.emplace(peer, s).first;
  }
  if (it->second.busy) return {};  // a duplicate
  it->second.busy = true;
  it->second.id = session;
  return {step(Action::Kind::kCompute, peer, session, it->second.source)};
}

std::vector<Action> Exchange::on_reply(const std::string& peer, std::uint32_t session, Instant now) {
  auto it = sessions_.find(peer);
  const auto late = given_up_.find(peer);
  if (it == sessions_.end() && late != given_up_.end() && late->second == session) {
    // Given up on, but the peer merged: merge too, so that both maps agree.
    Session s;
    s.started_s = s.first_attempt_s = now.steady_s;
    s.id = session;
    s.source = s.origin = Source::kLateReply;
    it = sessions_.emplace(peer, s).first;
    given_up_.erase(late);
  }
  if (it == sessions_.end() || it->second.computing || it->second.id != session || it->second.busy) return {};  // stale
  it->second.busy = true;
  return {step(Action::Kind::kMergeReply, peer, session, it->second.source)};
}

bool Exchange::still_together(const std::string& peer, const Session& session, Instant now) const {
  // A meeting of the schedule with this peer bounds its retries: the retry
  // must come before the meeting ends (whatever its source: a scenario's
  // "command" meeting says how long the two are together too).
  bool scheduled = false;
  for (const Scheduled& s : schedule_) {
    const Meeting& m = s.meeting;
    if (!s.done || (m.agent_a != peer && m.agent_b != peer)) continue;
    scheduled = true;
    if (now.stamp_s + config_.retry_period_s <= m.end_s + 1e-9) return true;
  }
  switch (session.origin) {
    case Source::kProximity: {
      const auto it = proximity_.find(peer);
      return it != proximity_.end() && it->second.near && now.steady_s - it->second.at_s <= config_.proximity_fresh_s;
    }
    case Source::kSchedule:
      return false;  // its meeting is over
    default:
      return !scheduled;  // told to meet: the window alone limits the retries
  }
}

Finished Exchange::finished(const std::string& peer, Outcome outcome, Instant now) {
  Finished f;
  const auto it = sessions_.find(peer);
  if (it != sessions_.end()) {
    f.elapsed_s = now.steady_s - it->second.started_s;
    // Weak or ambiguous: the computing agent tries again soon, while the two
    // are still together and within the window of the first attempt.
    const Session& s = it->second;
    if (outcome == Outcome::kRetryable && s.computing) {
      const double next = now.steady_s + config_.retry_period_s;
      f.retry = next <= s.first_attempt_s + config_.retry_window_s + 1e-9 && still_together(peer, s, now);
      if (f.retry) retries_.push_back({next, peer});
    }
    sessions_.erase(it);
  }
  // Proximity waits: after a merge, or a series of attempts that has run out
  // of its window, cooldown_s; after a failed attempt, a retry period.
  const bool merged = outcome == Outcome::kMerged;
  const auto series = series_.find(peer);
  const bool spent = series == series_.end() || now.steady_s - series->second.first_s >= config_.retry_window_s;
  cooldown_until_[peer] = now.steady_s + (merged || spent ? config_.cooldown_s : config_.retry_period_s);
  if (merged) series_.erase(peer);
  return f;
}

std::vector<Action> Exchange::tick(Instant now) {
  std::vector<Action> out;
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    if (it->second.busy || now.steady_s < it->second.deadline_s) {
      ++it;
      continue;
    }
    Action a;
    a.kind = Action::Kind::kAbandoned;
    a.peer = it->first;
    a.session = it->second.id;
    a.source = it->second.source;
    a.waited_for_offer = it->second.computing;
    a.elapsed_s = now.steady_s - it->second.started_s;
    out.push_back(a);
    cooldown_until_[it->first] = now.steady_s + config_.cooldown_s;  // a silent peer: not at once again
    if (!it->second.computing) given_up_[it->first] = it->second.id;
    it = sessions_.erase(it);
  }
  for (auto it = retries_.begin(); it != retries_.end();) {
    if (now.steady_s + 1e-9 < it->at_s) {
      ++it;
      continue;
    }
    out.push_back(announcement(it->peer, it->peer, me_, Source::kRetry));
    it = retries_.erase(it);
  }
  // The schedule's meetings at the stamp of the closest approach; the
  // computing agent announces them; one already over (a node started late, a
  // bag played from further on) is skipped.
  if (std::isfinite(now.stamp_s)) {
    for (Scheduled& s : schedule_) {
      const Meeting& m = s.meeting;
      if (s.done || now.stamp_s + kStampTolerance_s < m.at_s) continue;  // a stamp in ns against a time in s
      s.done = true;
      if (computing_agent(m.agent_a, m.agent_b) != me_ || now.stamp_s > m.end_s + config_.schedule_grace_s) continue;
      out.push_back(announcement(m.agent_a == me_ ? m.agent_b : m.agent_a, m.agent_a, m.agent_b, m.source));
    }
  }
  return out;
}

double Exchange::next_steady_due() const {
  double due = kInfinity;
  for (const auto& [peer, s] : sessions_) {
    if (!s.busy) due = std::min(due, s.deadline_s);
  }
  for (const Retry& r : retries_) due = std::min(due, r.at_s);
  return due;
}

double Exchange::next_stamp_due() const {
  for (const Scheduled& s : schedule_) {
    if (!s.done) return s.meeting.at_s;  // sorted
  }
  return kInfinity;
}

}  // namespace flock_slam::flock
