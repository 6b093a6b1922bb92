#include "flock_slam/flock/offline_flock.h"

#include <sys/stat.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <utility>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/flock/peer_layers.h"
#include "flock_slam/flock/places.h"
#include "flock_slam/io/config_reader.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/io/paths.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/slam/agent.h"

namespace flock_slam::flock {
namespace {

using geometry::Pose2;
using nlohmann::json;

constexpr double kInfinity = std::numeric_limits<double>::infinity();

bool exists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0;
}

// ---- load -------------------------------------------------------------------

struct Step {
  double clock_s;
  std::size_t record;
};

// A trajectory's position at a stamp (s), linear between its poses;
// nullopt outside it.
std::optional<geometry::Point2> position_at(const io::Trajectory& t, double stamp_s) {
  const geometry::StampNs ns = geometry::from_seconds(stamp_s);
  const auto after = std::lower_bound(t.begin(), t.end(), ns,
                                      [](const io::StampedPose& p, geometry::StampNs s) { return p.stamp_ns < s; });
  if (after == t.end() || (after == t.begin() && after->stamp_ns != ns)) return std::nullopt;
  if (after->stamp_ns == ns || after == t.begin()) return geometry::Point2{after->pose.x(), after->pose.y()};
  const auto before = after - 1;
  const double f = static_cast<double>(ns - before->stamp_ns) / static_cast<double>(after->stamp_ns - before->stamp_ns);
  return geometry::Point2{before->pose.x() + f * (after->pose.x() - before->pose.x()),
                          before->pose.y() + f * (after->pose.y() - before->pose.y())};
}

struct AgentState {
  AgentPart part;
  std::vector<slam::ScanRecord> records;
  std::vector<Step> steps;  // in clock order
  std::size_t next = 0;
  std::unique_ptr<slam::Agent> agent;
  std::unique_ptr<PeerLayers> layers;  // the peers' maps it merged, kept apart (merge.layers)
  std::unique_ptr<Exchange> exchange;
  io::Trajectory trajectory;  // bag stamps, the poses the steps returned
  std::vector<geometry::StampNs> processed_stamps;  // each of those scans' stamp as the agent saw it (flock clock)
  const slam::ScanRecord* last = nullptr;
  std::unique_ptr<RecentScans> recent;  // its last scans, for the query it offers
  std::map<std::string, PeerHypotheses> hypotheses;  // by peer: its matches' contenders, as computing agent
  bool linked = false;  // to the first agent, by merges
  Pose2 map_in_root;    // its map frame in the first agent's map frame
  double part_begin_s = 0.0, part_end_s = 0.0;  // bag stamps of the part's first and last scans
  double bag_first_s = 0.0;                     // bag stamp of the bag's first scan
  io::Trajectory truth;  // part.ground_truth's poses, for proximity readings
  // Place recognition (places.h): what it described, heard, verified, counts.
  std::unique_ptr<PlaceRecognizer> places;
  std::vector<geometry::LaserScan> place_scans;  // the scan at each own place (sent when a peer asks)
  // The bag stamp of a flock clock instant (clock_of's inverse).
  double bag_of(double clock_s) const {
    return part.reverse ? part_end_s - (clock_s - part.delay_s) : part_begin_s + (clock_s - part.delay_s);
  }
  // Flock clock of a stamp of this agent's bag.
  double clock_of(double bag_s) const {
    return std::max(0.0, part.delay_s + (part.reverse ? part_end_s - bag_s : bag_s - part_begin_s));
  }
};

AgentState load_agent(const AgentPart& part, const slam::SlamConfig& slam, const ScanSourceFactory& open,
                      std::size_t k, long long seed) {
  AgentState a;
  a.part = part;
  std::unique_ptr<slam::ScanSource> source = open(part, slam);
  bool first = true;
  double first_stamp_s = 0.0;
  while (auto record = source->next()) {
    const double t = geometry::to_seconds(record->scan.stamp_ns);
    if (first) first_stamp_s = t, first = false;
    const double rel = t - first_stamp_s;
    if (rel < part.begin_s || rel > part.end_s) continue;
    a.records.push_back(std::move(*record));
  }
  if (a.records.empty()) throw std::runtime_error("agent '" + part.name + "': no scan in its part of " + part.bag);
  a.part_begin_s = geometry::to_seconds(a.records.front().scan.stamp_ns);
  a.bag_first_s = first_stamp_s;
  a.part_end_s = geometry::to_seconds(a.records.back().scan.stamp_ns);
  for (std::size_t i = 0; i < a.records.size(); ++i) {
    const std::size_t r = part.reverse ? a.records.size() - 1 - i : i;
    a.steps.push_back({a.clock_of(geometry::to_seconds(a.records[r].scan.stamp_ns)), r});
  }
  if (!part.ground_truth.empty()) a.truth = io::read_tum(part.ground_truth);
  slam::SlamConfig config = slam;
  if (seed >= 0) config.seed = static_cast<std::uint64_t>(seed) + k;
  a.agent = slam::make_agent(config);
  if (!a.agent->has_tbm_map()) throw std::runtime_error("the flock needs cell_model: tbm");
  std::fprintf(stderr, "flock_offline: agent %s: %zu scans of %s [%.1f, %.1f] s%s, starts at %.1f s\n",
               part.name.c_str(), a.records.size(), part.bag.c_str(), a.part_begin_s - first_stamp_s,
               a.part_end_s - first_stamp_s, part.reverse ? " backwards" : "", part.delay_s);
  return a;
}

// ---- the run ------------------------------------------------------------------

// What travels between agents, delivered at once and in order.
struct Message {
  enum class Kind { kRendezvous, kOffer, kReply } kind = Kind::kRendezvous;
  std::string from, to;  // kRendezvous: to everyone
  std::uint32_t session = 0;
  std::string agent_a, agent_b;  // kRendezvous
  Source source = Source::kCommand;
  // kOffer: the sender's map, scan and pose; kReply: the computing agent's
  // map before its merge, the conflicts and the relative pose (peer in it).
  std::shared_ptr<const TbmGrid> map;
  std::shared_ptr<const geometry::LaserScan> scan;
  Pose2 pose;
  std::shared_ptr<const std::vector<geometry::Point2>> recent;  // kOffer: its recent scans' points at `pose`
  bool accepted = false;
  CellRegions conflicts;
  std::string note;  // kOffer: why there is no map
  std::size_t report = static_cast<std::size_t>(-1);  // kReply: the computing agent's report of it

  static Message make(Kind kind, const std::string& from, const std::string& to, std::uint32_t session) {
    Message m;
    m.kind = kind;
    m.from = from;
    m.to = to;
    m.session = session;
    return m;
  }
};

class Run {
 public:
  Run(const FlockScenario& scenario, std::vector<AgentState> agents)
      : scenario_(scenario), agents_(std::move(agents)) {
    for (std::size_t k = 0; k < agents_.size(); ++k) {
      index_[agents_[k].part.name] = k;
      agents_[k].places = std::make_unique<PlaceRecognizer>(agents_[k].part.name, scenario_.flock.places);
    }
    agents_[0].linked = true;
  }

  // The scenario's meetings onto the flock clock, to each agent's protocol;
  // one naming an unknown agent is reported when due.
  void schedule() {
    std::vector<Meeting> meetings;
    for (const RendezvousEvent& e : scenario_.events) {
      double at = e.time_s;
      const auto a = index_.find(e.agent_a), b = index_.find(e.agent_b);
      if (e.bag_time && a != index_.end()) at = agents_[a->second].clock_of(e.time_s);
      if (a == index_.end() || b == index_.end()) {
        unknown_.push_back({at, "unknown agent '" + (a == index_.end() ? e.agent_a : e.agent_b) + "': nothing merged", e});
        continue;
      }
      const double window = scenario_.flock.protocol.retry_window_s;
      meetings.push_back({at, at + (e.together_s >= 0.0 ? e.together_s : window), e.agent_a, e.agent_b, e.source});
    }
    for (AgentState& a : agents_) a.exchange = std::make_unique<Exchange>(a.part.name, scenario_.flock.protocol, meetings);
    std::stable_sort(unknown_.begin(), unknown_.end(), [](const auto& x, const auto& y) { return x.at_s < y.at_s; });
  }

  // Scans and protocol steps in clock order until nothing is due.
  void meet() {
    std::size_t next_unknown = 0;
    for (;;) {
      double due = kInfinity;
      for (const AgentState& a : agents_) {
        due = std::min({due, a.exchange->next_steady_due(), a.exchange->next_stamp_due()});
      }
      if (next_unknown < unknown_.size()) due = std::min(due, unknown_[next_unknown].at_s);
      if (!std::isfinite(due)) break;
      process_until(due);
      const Instant now{due, due};
      while (next_unknown < unknown_.size() && unknown_[next_unknown].at_s <= due) {
        const Unknown& u = unknown_[next_unknown++];
        json r = report_base(now, u.event.agent_a, u.event.agent_b, u.event.source);
        r["reason"] = u.reason;
        add_report(std::move(r), false);
      }
      for (AgentState& a : agents_) perform(a, a.exchange->tick(now), now, nullptr);
      while (!inbox_.empty()) {
        const Message m = std::move(inbox_.front());
        inbox_.pop_front();
        deliver(m, now);
      }
    }
    process_until(kInfinity);
  }

  void write(const std::string& out) const;
  const FlockRunSummary& summary() const { return summary_; }

 private:
  struct Unknown {
    double at_s;
    std::string reason;
    RendezvousEvent event;
  };

  // Every scan stamped up to clock_s (within a microsecond: a stamp read as
  // nanoseconds and a time read as seconds differ in the last bit), as the
  // node has processed its scan at a meeting's stamp when it announces it.
  void process_until(double clock_s) {
    for (;;) {
      std::size_t best = agents_.size();
      double best_clock = clock_s + kStampTolerance_s;
      for (std::size_t k = 0; k < agents_.size(); ++k) {
        const AgentState& a = agents_[k];
        if (a.next < a.steps.size() && a.steps[a.next].clock_s <= best_clock) {
          if (best == agents_.size() || a.steps[a.next].clock_s < best_clock) {
            best = k;
            best_clock = a.steps[a.next].clock_s;
          }
        }
      }
      if (best == agents_.size()) return;
      AgentState& a = agents_[best];
      const Step step = a.steps[a.next++];
      const slam::ScanRecord& record = a.records[step.record];
      geometry::LaserScan scan = record.scan;
      scan.stamp_ns = static_cast<geometry::StampNs>(std::llround((step.clock_s + 1.0) * 1e9));
      const slam::StepResult result =
          a.agent->process(scan, record.has_odom ? std::optional<Pose2>(record.odom_pose) : std::nullopt);
      if (result.status == slam::StepStatus::kSkipped) continue;
      if (result.loop_closed) {  // as flock offline --bag reports them
        std::fprintf(stderr, "flock_offline: agent %s, its scan %zu (%.1f s into the bag): %s\n", a.part.name.c_str(),
                     a.trajectory.size(), geometry::to_seconds(record.scan.stamp_ns) - a.bag_first_s,
                     result.reason.c_str());
      }
      a.trajectory.push_back({record.scan.stamp_ns, result.pose});
      a.processed_stamps.push_back(scan.stamp_ns);
      a.last = &record;
      a.recent->add(record.scan, result.pose, result.loop_closed);
      a.layers->observe(scan, result);  // the layers' relations refined from this scan (merge.refine_every_scans)
      if (scenario_.flock.place_recognition) {
        describe(a, record.scan, scan.stamp_ns, result.pose, step.clock_s);
        // Every agent's queues, the finished ones' too (a robot that stopped still answers).
        // (All comparisons first: a place described this step is compared
        // before any verification of this step merges its pair.)
        for (AgentState& c : agents_) compare_heard(c, step.clock_s);
        for (AgentState& c : agents_) verify_next(c, step.clock_s);
      }
    }
  }

  // ---- place recognition (place_recognition.h) ----
  static std::pair<std::string, std::string> pair_of(const std::string& x, const std::string& y) {
    return x < y ? std::make_pair(x, y) : std::make_pair(y, x);
  }
  bool merged(const std::string& x, const std::string& y) const { return merged_pairs_.count(pair_of(x, y)) > 0; }

  // Every spacing_m driven: the place around the agent, sent to every peer
  // it has not merged with; each compares it with its own places.
  void describe(AgentState& a, const geometry::LaserScan& scan, geometry::StampNs stamp, const Pose2& pose,
                double clock_s) {
    const PlaceDescriptor* d = a.places->observe(*std::as_const(*a.agent).tbm_map(), stamp, pose);
    if (!d) return;
    a.place_scans.push_back(scan);
    for (AgentState& c : agents_) {
      if (&c == &a || merged(a.part.name, c.part.name)) continue;
      a.places->counts().descriptor_bytes += d->encoded_bytes();
      c.places->hear(*d, clock_s);
    }
  }

  PlaceRecognizer::MergedWith merged_with(const AgentState& c) const {
    return [this, &c](const std::string& peer) { return merged(c.part.name, peer); };
  }
  void compare_heard(AgentState& c, double clock_s) { c.places->compare(clock_s, merged_with(c)); }
  void verify_next(AgentState& c, double clock_s) {
    if (const auto k = c.places->next_verification(clock_s, merged_with(c))) verify(c, *k, clock_s);
  }

  // Where an agent's place is now: its scan's pose after the agent's last
  // optimisation (a loop closure may have moved it and re-rendered the map
  // since it was described), else the pose it was described at.
  static Pose2 place_pose(const AgentState& a, int id) {
    const geometry::StampNs stamp = a.places->own_stamp(id);
    const std::vector<slam::TimedPose> t = a.agent->optimized_trajectory();
    const auto at = std::lower_bound(t.begin(), t.end(), stamp,
                                     [](const slam::TimedPose& x, geometry::StampNs s) { return x.stamp_ns < s; });
    return at != t.end() && at->stamp_ns == stamp ? at->pose : a.places->own()[static_cast<std::size_t>(id)].pose;
  }

  // The peer's map and place scan requested, and searched as a meeting is (PlaceRecognizer::verify).
  void verify(AgentState& c, const PlaceRecognizer::Candidate& k, double clock_s) {
    const FlockConfig& config = scenario_.flock;
    AgentState& a = agents_[index_.at(k.peer)];
    const geometry::LaserScan& scan = a.place_scans.at(static_cast<std::size_t>(k.peer_place));
    const double start = common::thread_cpu_ms();
    const TbmGrid peer_map = map_for(a, c.part.name);
    const std::size_t request = map::encoded_size(peer_map) + scan.beams.size() * 4 + 64;
    c.places->counts().request_bytes += request;
    const Pose2 at = place_pose(a, k.peer_place);
    PlaceRecognizer::Verdict v =
        c.places->verify(k, *std::as_const(*c.agent).tbm_map(), peer_map, scan, at, place_pose(c, k.own_place), config);
    if (v.verified) a.places->told(c.part.name, *v.verified);  // they tell each other (a few bytes)
    Alignment& alignment = v.alignment;
    const Pose2& off = v.off;
    const Instant now{clock_s, clock_s};
    json r = report_base(now, a.part.name, c.part.name, Source::kCommand);
    r["source"] = "place";
    MergeStats stats;
    std::size_t bytes = request;
    if (alignment.accepted) {
      const CellRegions conflicts = config.detect_conflicts ? alignment.conflicts.cells() : CellRegions();
      TbmGrid before = map_for(c, a.part.name);
      bytes += map::encoded_size(before);
      stats = merge_into(c, a.part.name, copy_map(peer_map), alignment.peer_map_in_this_map, conflicts, {});
      if (scenario_.merge_both) {
        const MergeStats back =
            merge_into(a, c.part.name, std::move(before), alignment.peer_map_in_this_map.inverse(), {}, conflicts);
        stats.cpu_ms += back.cpu_ms;
        r["merged_by_" + a.part.name] = true;
      }
      link(a, c, alignment.peer_map_in_this_map);
      merged_pairs_.insert(pair_of(a.part.name, c.part.name));
      c.hypotheses[a.part.name].merged = alignment.peer_map_in_this_map;
      a.hypotheses[c.part.name].merged = alignment.peer_map_in_this_map.inverse();
    }
    fill(&r, alignment, stats, bytes);
    if (v.to_confirm) r["verdict"] = "to be confirmed";
    if (!v.refused.empty()) r["verdict"] = v.refused;
    c.places->counts().verify_ms += common::thread_cpu_ms() - start;
    const Pose2& t = k.match.peer_map_in_this_map;
    r["place"] = {{"peer_place", k.peer_place}, {"own_place", k.own_place},
                  {"peer_place_pose", {at.x(), at.y(), at.theta()}}, {"matches", k.match.matches},
                  {"inliers", k.match.inliers}, {"rms_m", k.match.rms_m},
                  {"candidate_relative_pose", {t.x(), t.y(), t.theta()}},
                  {"search_from_candidate", {off.x(), off.y(), off.theta()}}};
    add_report(std::move(r), alignment.accepted);
    std::fprintf(stderr, "flock_offline: %.1f s: place %s#%d -> %s#%d (%d of %d matches agree): %s (score %.3f, ambiguity %.3f)\n",
                 clock_s, a.part.name.c_str(), k.peer_place, c.part.name.c_str(), k.own_place, k.match.inliers,
                 k.match.matches, alignment.reason.c_str(), alignment.match.score, alignment.match.ambiguity);
  }

  void deliver(const Message& m, Instant now) {
    if (m.kind == Message::Kind::kRendezvous) {
      for (AgentState& a : agents_) perform(a, a.exchange->on_rendezvous(m.agent_a, m.agent_b, m.source, now), now, &m);
      return;
    }
    const auto to = index_.find(m.to);
    if (to == index_.end()) return;
    AgentState& a = agents_[to->second];
    const auto actions = m.kind == Message::Kind::kOffer ? a.exchange->on_offer(m.from, m.session, now)
                                                         : a.exchange->on_reply(m.from, m.session, now);
    perform(a, actions, now, &m);
  }

  void perform(AgentState& a, const std::vector<Action>& actions, Instant now, const Message* m) {
    for (const Action& action : actions) {
      switch (action.kind) {
        case Action::Kind::kAnnounce: {
          Message r = Message::make(Message::Kind::kRendezvous, a.part.name, "", 0);
          r.agent_a = action.agent_a;
          r.agent_b = action.agent_b;
          r.source = action.source;
          inbox_.push_back(std::move(r));
          break;
        }
        case Action::Kind::kSendOffer:
          send_offer(a, action, now);
          break;
        case Action::Kind::kCompute:
          compute(a, *m, now);
          break;
        case Action::Kind::kMergeReply:
          merge_reply(a, *m, now);
          break;
        case Action::Kind::kAbandoned: {
          json r = report_base(now, action.waited_for_offer ? action.peer : a.part.name,
                               action.waited_for_offer ? a.part.name : action.peer, action.source);
          r["reason"] = std::string("no ") + (action.waited_for_offer ? "offer" : "reply") + " from '" + action.peer +
                        "': exchange abandoned";
          add_report(std::move(r), false);
          break;
        }
      }
    }
  }

  void send_offer(AgentState& a, const Action& action, Instant now) {
    Message offer = Message::make(Message::Kind::kOffer, a.part.name, action.peer, action.session);
    offer.source = action.source;
    if (!a.last) {
      offer.note = "no map yet";
    } else {
      offer.map = std::make_shared<const TbmGrid>(map_for(a, action.peer));
      offer.scan = std::make_shared<const geometry::LaserScan>(a.last->scan);
      offer.pose = a.agent->pose();
      offer.recent = std::make_shared<const std::vector<geometry::Point2>>(a.recent->view(offer.pose));
    }
    a.exchange->offer_sent(action.peer, action.session, now);
    inbox_.push_back(std::move(offer));
  }

  // The last proximity reading of the pair before the peer's scan (flock
  // clock k / rate): the distance of their true positions then.
  std::optional<PeerRange> proximity(const AgentState& a, const AgentState& b, const geometry::LaserScan& scan) const {
    const double rate = scenario_.proximity_rate_hz;
    if (rate <= 0.0 || a.truth.empty() || b.truth.empty() || !b.last) return std::nullopt;
    const double scan_clock = a.clock_of(geometry::to_seconds(scan.stamp_ns));
    const double own_clock = b.clock_of(geometry::to_seconds(b.last->scan.stamp_ns));
    const double reading = std::floor(scan_clock * rate + 1e-9) / rate;
    const std::optional<geometry::Point2> pa = position_at(a.truth, a.bag_of(reading));
    const std::optional<geometry::Point2> pb = position_at(b.truth, b.bag_of(reading));
    if (!pa || !pb) return std::nullopt;
    return range_reading(std::hypot(pa->x - pb->x, pa->y - pb->y), reading, scan_clock, own_clock);
  }

  void compute(AgentState& b, const Message& offer, Instant now) {
    AgentState* a = &agents_[index_.at(offer.from)];
    json r = report_base(now, offer.from, b.part.name, offer.source);
    Alignment alignment;
    MergeStats merged;
    Message reply = Message::make(Message::Kind::kReply, b.part.name, offer.from, offer.session);
    std::size_t bytes = 0;
    if (!offer.note.empty()) {
      alignment.reason = "peer '" + offer.from + "' sent no map: " + offer.note;
    } else if (!b.last) {
      alignment.reason = "no map yet here: nothing merged";
    } else {
      // Read-only until a merge is accepted: the writable map tells the agent
      // it holds what its stored scans do not (no re-render after).
      const TbmGrid& own = *std::as_const(*b.agent).tbm_map();
      const std::optional<PeerRange> range = proximity(*a, b, *offer.scan);
      alignment = align_peer(own, b.agent->pose(), {offer.from, offer.map.get(), offer.scan.get(), offer.pose, offer.recent.get()},
                             scenario_.flock, &b.hypotheses[offer.from], range ? &*range : nullptr);
      if (range) r["range_m"] = range->distance_m, r["range_age_s"] = range->age_s;
      r["range_used"] = alignment.match.ringed;
      // What would cross the link: the peer's scan, last scans' points and map, this map back.
      bytes = map::encoded_size(*offer.map) + offer.scan->beams.size() * 4 + 64 +
              (offer.recent ? offer.recent->size() * 8 : 0);
      if (alignment.accepted) {
        reply.conflicts = alignment.conflicts.cells();
        // The peer merges this map as it was before (without the peer's own evidence, with layers).
        reply.map = std::make_shared<const TbmGrid>(map_for(b, offer.from));
        bytes += map::encoded_size(*reply.map);
        reply.pose = alignment.peer_map_in_this_map;
        reply.accepted = true;
        merged = merge_into(b, offer.from, copy_map(*offer.map), alignment.peer_map_in_this_map, reply.conflicts, {});
        link(*a, b, alignment.peer_map_in_this_map);
        merged_pairs_.insert(pair_of(a->part.name, b.part.name));
      }
    }
    const Outcome outcome = alignment.accepted ? Outcome::kMerged
                            : retryable(alignment.verdict) ? Outcome::kRetryable
                                                           : Outcome::kRejected;
    const Finished f = b.exchange->finished(offer.from, outcome, now);
    fill(&r, alignment, merged, bytes);
    if (f.retry) r["reason"] = alignment.reason + " (tried again in " + io::format_number(scenario_.flock.protocol.retry_period_s) + " s)";
    reply.report = add_report(std::move(r), alignment.accepted);
    inbox_.push_back(std::move(reply));
    std::fprintf(stderr, "flock_offline: %.1f s: %s -> %s: %s (score %.3f, ambiguity %.3f, %.0f ms)\n", now.steady_s,
                 offer.from.c_str(), b.part.name.c_str(), alignment.reason.c_str(), alignment.match.score,
                 alignment.match.ambiguity, alignment.match.cpu_ms);
  }

  void merge_reply(AgentState& a, const Message& reply, Instant now) {
    bool merged = false;
    if (reply.accepted && scenario_.merge_both) {
      const MergeStats stats = merge_into(a, reply.from, copy_map(*reply.map), reply.pose.inverse(), {}, reply.conflicts);
      merged = true;
      if (reply.report < reports_.size()) {
        json& r = reports_[reply.report];
        r["merged_by_" + a.part.name] = true;
        r["merge_ms"] = r["merge_ms"].get<double>() + stats.cpu_ms;
      }
    }
    a.exchange->finished(reply.from, merged ? Outcome::kMerged : Outcome::kRejected, now);
  }

  // The link to the first agent's frame, when one side has it; a merge of
  // two unlinked agents waits until either is linked (then both are, and
  // whoever they merged with before).
  void link(AgentState& a, AgentState& b, const Pose2& a_map_in_b_map) {
    relations_.push_back({&a, &b, a_map_in_b_map});
    for (bool changed = true; changed;) {
      changed = false;
      for (const Relation& r : relations_) {
        if (r.a->linked && !r.b->linked) {
          r.b->map_in_root = r.a->map_in_root * r.a_map_in_b_map.inverse();
          r.b->linked = changed = true;
        } else if (r.b->linked && !r.a->linked) {
          r.a->map_in_root = r.b->map_in_root * r.a_map_in_b_map;
          r.a->linked = changed = true;
        }
      }
    }
  }

  // What `a` sends `peer` (an offer, a reply, a place's map), and a peer's
  // map merged into `a`'s: flock::PeerLayers decides, as in the node.
  static TbmGrid map_for(const AgentState& a, const std::string& peer) { return a.layers->map_for(*a.agent, peer); }
  static MergeStats merge_into(AgentState& a, const std::string& peer, TbmGrid map, const Pose2& peer_map_in_a_map,
                               const CellRegions& conflicts_in_a, const CellRegions& conflicts_in_peer) {
    return a.layers->merge_into(a.agent.get(), peer, std::move(map), peer_map_in_a_map, conflicts_in_a,
                                conflicts_in_peer);
  }

  static json report_base(Instant now, const std::string& sender, const std::string& computing, Source source) {
    json r;
    r["time_s"] = std::round(now.steady_s * 1e3) / 1e3;
    r["agent_a"] = sender;
    r["agent_b"] = computing;
    r["computed_by"] = computing;
    r["source"] = to_string(source);
    r["accepted"] = false;
    return r;
  }

  static void fill(json* r, const Alignment& alignment, const MergeStats& merged, std::size_t bytes) {
    const Pose2& rel = alignment.peer_map_in_this_map;
    const RelativePoseResult& m = alignment.match;
    const Pose2 runner_up = m.pose.between(m.runner_up);
    const std::size_t offered = merged.cells_combined + merged.cells_added + merged.cells_excluded;
    json& j = *r;
    j["accepted"] = alignment.accepted;
    j["verdict"] = to_string(alignment.verdict);
    j["reason"] = alignment.reason;
    j["settled_by_memory"] = alignment.settled_by_memory;
    j["relative_pose"] = {rel.x(), rel.y(), rel.theta()};
    j["score"] = m.score;
    j["coarse_score"] = m.coarse_score;
    j["runner_up_score"] = m.runner_up_score;
    j["ambiguity"] = m.ambiguity;
    j["runner_up_from_best"] = {runner_up.x(), runner_up.y(), runner_up.theta()};
    j["conflict_regions"] = alignment.conflicts.regions.size();
    j["flagged_share"] = alignment.conflicts.flagged_share;
    j["cluster_flagged_share"] = alignment.conflicts.cluster_flagged_share;  // what a place verification refuses on
    j["conflict_regions_from_walls"] = alignment.conflicts.seeded_regions;
    j["excluded_fraction"] = offered ? static_cast<double>(merged.cells_excluded) / offered : 0.0;
    j["cells_combined"] = merged.cells_combined;
    j["cells_added"] = merged.cells_added;
    j["grid_ms"] = alignment.grid_ms;
    j["match_ms"] = m.cpu_ms;
    j["conflict_ms"] = alignment.conflict_ms;
    j["merge_ms"] = merged.cpu_ms;
    j["estimated_bytes_exchanged"] = bytes;  // encoded sizes, not a measured transfer
  }

  std::size_t add_report(json r, bool accepted) {
    accepted ? ++summary_.merges_accepted : ++summary_.merges_rejected;
    reports_.push_back(std::move(r));
    return reports_.size() - 1;
  }

  const FlockScenario& scenario_;
  std::vector<AgentState> agents_;
  std::map<std::string, std::size_t> index_;
  std::vector<Unknown> unknown_;
  std::deque<Message> inbox_;
  std::vector<json> reports_;
  FlockRunSummary summary_;
  std::set<std::pair<std::string, std::string>> merged_pairs_;  // by a meeting or a place
  struct Relation {
    AgentState* a;
    AgentState* b;
    Pose2 a_map_in_b_map;
  };
  std::vector<Relation> relations_;  // every merge, for the links to the first agent
};

// ---- write --------------------------------------------------------------------

void write_json(const std::string& path, const json& value) {
  std::ofstream file(path);
  file << value.dump(1) << "\n";
  if (!file) throw std::runtime_error("cannot write '" + path + "'");
}

// An agent's trajectory as `flock offline --bag` and the node write it: with
// the global layer every pose as the last optimisation left it (a loop closed
// after a pose moves it too), else the poses its steps returned; bag stamps.
io::Trajectory optimised(const AgentState& a) {
  io::Trajectory out = a.trajectory;
  const std::vector<slam::TimedPose> optimized = a.agent->optimized_trajectory();
  if (optimized.empty()) return out;
  std::map<geometry::StampNs, Pose2> by_stamp;
  for (const slam::TimedPose& p : optimized) by_stamp[p.stamp_ns] = p.pose;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto at = by_stamp.find(a.processed_stamps[i]);
    if (at != by_stamp.end()) out[i].pose = at->second;
  }
  return out;
}

void Run::write(const std::string& out) const {
  write_json(out + "/merge_reports.json", json(reports_));
  // The links to the first agent at the relations as the layers hold them
  // now where they were refined since their merges (merge.refine_every_scans):
  // from a linked agent to its peer through the linked agent's layer of it,
  // else the peer's layer of it, else the first merge's relation. Place by
  // place (merge.refine_local_m) both layers know the relation where their
  // agent's scans matched the other's map: each pose of the peer is carried
  // by both, weighed by their evidence where it is (the linked agent's layer
  // knows the places of the peer's map it saw, the peer's own layer the places
  // the peer went to after the meeting, where the linked agent's map was).
  struct Link {
    Pose2 base;                              // the linked agent's map frame in the first agent's
    Pose2 rigid;                             // the peer's map frame in the linked agent's (no evidence either way)
    const RelationField* forward = nullptr;  // the linked agent's layer of the peer (in the linked agent's map)
    const RelationField* reverse = nullptr;  // the peer's layer of the linked agent (in the peer's map)
    Pose2 carry(const Pose2& p) const {
      Pose2 ahead = rigid, back = rigid;
      double w_ahead = 0.0, w_back = 0.0;
      if (forward) {
        const Pose2 rough = forward->fallback * p;
        ahead = forward->at(rough.x(), rough.y());
        w_ahead = forward->weight_at(rough.x(), rough.y());
      }
      if (reverse) {
        back = reverse->at(p.x(), p.y()).inverse();
        w_back = reverse->weight_at(p.x(), p.y());
      }
      if (w_ahead + w_back <= 0.0) return base * (forward ? ahead : reverse ? back : rigid) * p;
      return base * geometry::interpolate(ahead, back, w_back / (w_ahead + w_back)) * p;
    }
  };
  std::map<const AgentState*, Link> in_root;
  in_root[&agents_[0]] = {agents_[0].map_in_root, Pose2()};
  const auto held = [](const AgentState& holder, const AgentState& peer) -> const PeerLayer* {
    const PeerLayer* layer = holder.layers ? holder.layers->find(peer.part.name) : nullptr;
    return layer && layer->moved > 0 ? layer : nullptr;
  };
  for (bool changed = true; changed;) {
    changed = false;
    for (const Relation& r : relations_) {
      const bool a_in = in_root.count(r.a) > 0, b_in = in_root.count(r.b) > 0;
      if (a_in == b_in) continue;
      const AgentState& from = a_in ? *r.a : *r.b;
      const AgentState& to = a_in ? *r.b : *r.a;
      const Link& before = in_root[&from];
      Link link;
      link.base = before.base * before.rigid;  // a hop after a place-by-place one is taken rigid
      link.rigid = a_in ? r.a_map_in_b_map.inverse() : r.a_map_in_b_map;
      const PeerLayer* forward = held(from, to);
      const PeerLayer* reverse = held(to, from);
      if (forward) {
        link.rigid = forward->field.blocks.empty() ? forward->peer_map_in_this_map : forward->field.fallback;
      } else if (reverse) {
        link.rigid = (reverse->field.blocks.empty() ? reverse->peer_map_in_this_map : reverse->field.fallback).inverse();
      }
      if (forward && !forward->field.blocks.empty()) link.forward = &forward->field;
      if (reverse && !reverse->field.blocks.empty()) link.reverse = &reverse->field;
      in_root[&to] = link;
      changed = true;
    }
  }
  io::Trajectory merged;
  io::make_dirs(out + "/merged");
  json agents = json::array();
  for (const AgentState& a : agents_) {
    const std::string dir = out + "/" + a.part.name;
    io::make_dirs(dir);
    io::Trajectory trajectory = optimised(a);
    std::sort(trajectory.begin(), trajectory.end(),
              [](const io::StampedPose& x, const io::StampedPose& y) { return x.stamp_ns < y.stamp_ns; });
    io::write_tum(dir + "/trajectory.tum", trajectory);
    io::write_map_image(dir + "/map.yaml", dir + "/map.pgm", a.agent->occupancy_image());
    a.agent->save_map(dir + "/map.tbm");
    const auto root = in_root.find(&a);
    if (root != in_root.end()) {
      io::Trajectory poses;
      for (const io::StampedPose& p : trajectory) poses.push_back({p.stamp_ns, root->second.carry(p.pose)});
      io::write_tum(out + "/merged/" + a.part.name + ".tum", poses);
      merged.insert(merged.end(), poses.begin(), poses.end());
    }
    json layers = json::object();
    for (const AgentState& c : agents_) {
      const PeerLayer* layer = a.layers ? a.layers->find(c.part.name) : nullptr;
      if (!layer) continue;
      const Pose2 d = layer->merged_relation.between(layer->peer_map_in_this_map);
      layers[c.part.name] = {{"scans_matched", layer->tried},
                             {"samples", layer->samples.size()},
                             {"samples_in_fit", layer->fit_used},
                             {"line_samples", layer->line_samples},
                             {"rejected", {{"weak_nothing_in_window", layer->weak_nothing},
                                           {"weak_unobserved", layer->weak_unobserved},
                                           {"weak_score", layer->weak_score},
                                           {"ambiguous", layer->rejected_ambiguous},
                                           {"ambiguous_on_a_line", layer->ambiguous_on_a_line},
                                           {"too_few_points", layer->rejected_too_few}}},
                             {"moves", layer->moved},
                             {"refine_cpu_ms", layer->cpu_ms},
                             {"sample_poses", [&] {  // [stamp_ns, x, y, theta in this map, x, y, theta in the layer, line or null]
                                json v = json::array();
                                for (const RelationSample& x : layer->samples) {
                                  v.push_back({x.stamp_ns, x.in_this.x(), x.in_this.y(), x.in_this.theta(), x.in_layer.x(),
                                               x.in_layer.y(), x.in_layer.theta(),
                                               x.on_line() ? json(x.line_rad) : json(nullptr)});
                                }
                                return v;
                              }()},
                             {"relation", {layer->peer_map_in_this_map.x(), layer->peer_map_in_this_map.y(),
                                           layer->peer_map_in_this_map.theta()}},
                             {"merged_relation", {layer->merged_relation.x(), layer->merged_relation.y(),
                                                  layer->merged_relation.theta()}},
                             {"change_at_origin", {d.x(), d.y(), d.theta()}}};
    }
    json places;
    if (scenario_.flock.place_recognition) {
      const PlaceRecognizer::Counts& p = a.places->counts();
      const double minutes = std::max(1e-9, (a.part_end_s - a.part_begin_s) / 60.0);
      places = {{"described", p.described}, {"featureless", p.featureless}, {"descriptor_bytes_sent", p.descriptor_bytes},
                {"descriptor_kb_per_min", p.descriptor_bytes / 1000.0 / minutes}, {"heard", p.heard}, {"comparisons", p.comparisons},
                {"peak_comparisons_per_min", p.peak_per_min}, {"comparisons_waited", p.waited},
                {"max_comparison_wait_s", p.max_wait_s}, {"comparisons_left", a.places->comparisons_left()},
                {"candidates", p.candidates}, {"verifications", p.verifications}, {"merges", p.merges},
                {"request_bytes", p.request_bytes}, {"describe_ms", p.describe_ms}, {"compare_ms", p.compare_ms},
                {"verify_ms", p.verify_ms}};
    }
    agents.push_back({{"name", a.part.name},
                      {"places", places},
                      {"scans", a.records.size()},
                      {"linked_to_first", root != in_root.end()},
                      {"map_in_first", [&] {
                         if (root == in_root.end()) return json{0.0, 0.0, 0.0};
                         const Pose2 rigid = root->second.base * root->second.rigid;
                         return json{rigid.x(), rigid.y(), rigid.theta()};
                       }()},
                      {"layers", layers}});
  }
  std::stable_sort(merged.begin(), merged.end(),
                   [](const io::StampedPose& x, const io::StampedPose& y) { return x.stamp_ns < y.stamp_ns; });
  // One pose per stamp (two agents may share a scan of the same log, or
  // simulated robots a stamp): the earlier agent's.
  merged.erase(std::unique(merged.begin(), merged.end(),
                           [](const io::StampedPose& x, const io::StampedPose& y) { return x.stamp_ns == y.stamp_ns; }),
               merged.end());
  io::write_tum(out + "/merged/trajectory.tum", merged);
  io::write_map_image(out + "/merged/map.yaml", out + "/merged/map.pgm", agents_[0].agent->occupancy_image());
  write_json(out + "/summary.json", {{"scenario", scenario_.path},
                                     {"agents", agents},
                                     {"merges_accepted", summary_.merges_accepted},
                                     {"merges_rejected", summary_.merges_rejected}});
}

}  // namespace

FlockScenario load_flock_scenario(const std::string& path) {
  const io::ConfigReader r(path);
  const YAML::Node root = r.load("flock scenario");
  FlockScenario s;
  s.path = path;
  if (!root.IsMap()) r.fail("scenario", "must be a mapping with 'agents'");
  r.check_keys(root, "scenario", {"slam_config", "flock_config", "agents", "rendezvous", "rendezvous_file", "merge_both",
                                  "retry_period_s", "retry_window_s", "proximity_rate_hz", "place_recognition"});
  if (root["slam_config"]) {
    s.slam = slam::load_slam_config(io::resolve_beside(path, root["slam_config"].as<std::string>()));
  }
  if (root["flock_config"]) {
    s.flock = load_flock_config(io::resolve_beside(path, root["flock_config"].as<std::string>()));
  }
  r.get(root, "merge_both", "scenario", &s.merge_both);
  r.get(root, "place_recognition", "scenario", &s.flock.place_recognition);
  s.proximity_rate_hz = r.non_negative(root, "proximity_rate_hz", "scenario", s.proximity_rate_hz);
  ProtocolConfig& protocol = s.flock.protocol;
  protocol.retry_period_s = r.positive(root, "retry_period_s", "scenario", protocol.retry_period_s);
  protocol.retry_window_s = r.non_negative(root, "retry_window_s", "scenario", protocol.retry_window_s);
  const YAML::Node agents = root["agents"];
  if (!agents || !agents.IsSequence() || agents.size() == 0) r.fail("scenario.agents", "needs at least one agent");
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const YAML::Node n = agents[i];
    const std::string w = "agents[" + std::to_string(i) + "]";
    r.check_keys(n, w, {"name", "bag", "scan_topic", "begin_s", "end_s", "reverse", "delay_s", "ground_truth"});
    AgentPart a;
    r.get(n, "name", w, &a.name);
    if (a.name.empty()) r.fail(w + ".name", "is required");
    for (const AgentPart& other : s.agents) {
      if (other.name == a.name) r.fail(w + ".name", "'" + a.name + "' is used twice");
    }
    r.get(n, "bag", w, &a.bag);
    if (a.bag.empty()) r.fail(w + ".bag", "is required");
    a.bag = io::resolve_beside(path, a.bag);
    if (!exists(a.bag)) r.fail(w + ".bag", "'" + a.bag + "' does not exist");
    r.get(n, "scan_topic", w, &a.scan_topic);
    a.begin_s = r.non_negative(n, "begin_s", w, a.begin_s);
    if (n["end_s"]) a.end_s = r.positive(n, "end_s", w, 1.0);
    if (a.end_s <= a.begin_s) r.fail(w, "end_s must be after begin_s");
    r.get(n, "reverse", w, &a.reverse);
    a.delay_s = r.non_negative(n, "delay_s", w, a.delay_s);
    r.get(n, "ground_truth", w, &a.ground_truth);
    if (!a.ground_truth.empty()) {
      a.ground_truth = io::resolve_beside(path, a.ground_truth);
      if (!exists(a.ground_truth)) r.fail(w + ".ground_truth", "'" + a.ground_truth + "' does not exist");
    }
    s.agents.push_back(a);
  }
  if (const YAML::Node events = root["rendezvous"]) {
    if (!events.IsSequence()) r.fail("scenario.rendezvous", "must be a list");
    for (std::size_t i = 0; i < events.size(); ++i) {
      const YAML::Node n = events[i];
      const std::string w = "rendezvous[" + std::to_string(i) + "]";
      r.check_keys(n, w, {"time_s", "agents", "source", "together_s"});
      RendezvousEvent e;
      e.time_s = r.non_negative(n, "time_s", w, 0.0);
      if (!n["time_s"]) r.fail(w + ".time_s", "is required");
      std::vector<std::string> pair;
      r.get(n, "agents", w, &pair);
      if (pair.size() != 2 || pair[0] == pair[1]) r.fail(w + ".agents", "must name two different agents");
      e.agent_a = pair[0];
      e.agent_b = pair[1];
      e.source = parse_source(r.choice(n, "source", w, "schedule", {"schedule", "command"})).value();
      if (n["together_s"]) e.together_s = r.non_negative(n, "together_s", w, 0.0);
      s.events.push_back(e);
    }
  }
  if (root["rendezvous_file"]) {
    // The simulator's file, read as the node reads it: bag times of the
    // closest approach, converted with the first robot's part.
    const std::string file = io::resolve_beside(path, root["rendezvous_file"].as<std::string>());
    for (const Meeting& m : read_rendezvous_file(file)) {
      RendezvousEvent e;
      e.time_s = m.at_s;
      e.bag_time = true;
      e.together_s = m.end_s - m.at_s;
      e.agent_a = m.agent_a;
      e.agent_b = m.agent_b;
      s.events.push_back(e);
    }
  }
  return s;
}

FlockRunSummary run_flock_scenario(const FlockScenario& scenario, const ScanSourceFactory& open,
                                   const std::string& out, long long seed) {
  std::vector<AgentState> agents;
  for (std::size_t k = 0; k < scenario.agents.size(); ++k) {
    agents.push_back(load_agent(scenario.agents[k], scenario.slam, open, k, seed));
    agents.back().recent = std::make_unique<RecentScans>(scenario.flock.relative_pose);
    agents.back().layers = std::make_unique<PeerLayers>(scenario.flock.merge);
  }
  Run run(scenario, std::move(agents));
  run.schedule();
  run.meet();
  io::make_dirs(out);
  run.write(out);
  return run.summary();
}

}  // namespace flock_slam::flock
