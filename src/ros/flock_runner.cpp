#include "flock_slam/ros/flock_runner.h"

#include <utility>

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include "flock_slam/io/config_reader.h"
#include "flock_slam/io/paths.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/ros/bag_reader.h"
#include "flock_slam/slam/agent.h"

namespace flock_slam::ros_bridge {
namespace {

using geometry::Pose2;

bool exists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0;
}

struct Step {
  double clock_s;
  std::size_t record;
};

struct AgentState {
  AgentPart part;
  std::vector<ScanRecord> records;
  std::vector<Step> steps;  // in clock order
  std::size_t next = 0;
  std::unique_ptr<slam::Agent> agent;
  io::Trajectory trajectory;  // bag stamps
  const ScanRecord* last = nullptr;
  double first_stamp_s = 0.0;  // of the bag
  bool linked = false;         // to the first agent, by merges
  Pose2 map_in_root;           // its map frame in the first agent's map frame
};

std::string json_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

}  // namespace

FlockScenario load_flock_scenario(const std::string& path) {
  const io::ConfigReader r(path);
  const YAML::Node root = r.load("flock scenario");
  FlockScenario s;
  s.path = path;
  if (!root.IsMap()) r.fail("scenario", "must be a mapping with 'agents'");
  r.check_keys(root, "scenario", {"slam_config", "flock_config", "agents", "rendezvous", "rendezvous_file", "merge_both",
                                  "retry_period_s", "retry_window_s"});
  if (root["slam_config"]) {
    s.slam = slam::load_slam_config(io::resolve_beside(path, root["slam_config"].as<std::string>()));
  }
  if (root["flock_config"]) {
    s.flock = flock::load_flock_config(io::resolve_beside(path, root["flock_config"].as<std::string>()));
  }
  r.get(root, "merge_both", "scenario", &s.merge_both);
  s.retry_period_s = r.positive(root, "retry_period_s", "scenario", s.retry_period_s);
  s.retry_window_s = r.non_negative(root, "retry_window_s", "scenario", s.retry_window_s);
  const YAML::Node agents = root["agents"];
  if (!agents || !agents.IsSequence() || agents.size() == 0) r.fail("scenario.agents", "needs at least one agent");
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const YAML::Node n = agents[i];
    const std::string w = "agents[" + std::to_string(i) + "]";
    r.check_keys(n, w, {"name", "bag", "scan_topic", "begin_s", "end_s", "reverse", "delay_s"});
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
      r.get(n, "source", w, &e.source);
      if (n["together_s"]) e.together_s = r.non_negative(n, "together_s", w, 0.0);
      s.events.push_back(e);
    }
  }
  if (root["rendezvous_file"]) {
    // The simulator's file: bag times of the closest approach, converted
    // with the first agent's part.
    const std::string file = io::resolve_beside(path, root["rendezvous_file"].as<std::string>());
    const io::ConfigReader rf(file);
    const YAML::Node events = rf.load("rendezvous file")["events"];
    if (!events || !events.IsSequence()) rf.fail("rendezvous", "has no 'events' list");
    for (std::size_t i = 0; i < events.size(); ++i) {
      const YAML::Node n = events[i];
      const std::string w = "events[" + std::to_string(i) + "]";
      std::vector<std::string> pair;
      rf.get(n, "robots", w, &pair);
      double closest = -1.0;
      rf.get(n, "closest", w, &closest);
      if (pair.size() != 2 || closest < 0.0) rf.fail(w, "needs 'robots' (two) and 'closest'");
      RendezvousEvent e;
      e.time_s = closest;
      e.bag_time = true;
      double end = closest;
      rf.get(n, "end", w, &end);
      e.together_s = std::max(0.0, end - closest);
      e.agent_a = pair[0];
      e.agent_b = pair[1];
      s.events.push_back(e);
    }
  }
  return s;
}

FlockRunSummary run_flock_scenario(const FlockScenario& scenario, const std::string& out, long long seed) {
  std::vector<AgentState> agents(scenario.agents.size());
  std::map<std::string, std::size_t> index;
  for (std::size_t k = 0; k < agents.size(); ++k) {
    AgentState& a = agents[k];
    a.part = scenario.agents[k];
    index[a.part.name] = k;
    BagReaderOptions options = bag_options(scenario.slam);
    if (!a.part.scan_topic.empty()) options.scan_topic = a.part.scan_topic;
    BagReader reader(a.part.bag, options);
    bool first = true;
    while (auto record = reader.next()) {
      const double t = geometry::to_seconds(record->scan.stamp_ns);
      if (first) a.first_stamp_s = t, first = false;
      const double rel = t - a.first_stamp_s;
      if (rel < a.part.begin_s || rel > a.part.end_s) continue;
      a.records.push_back(std::move(*record));
    }
    if (a.records.empty()) throw std::runtime_error("agent '" + a.part.name + "': no scan in its part of " + a.part.bag);
    const double part_begin = geometry::to_seconds(a.records.front().scan.stamp_ns);
    const double part_end = geometry::to_seconds(a.records.back().scan.stamp_ns);
    for (std::size_t i = 0; i < a.records.size(); ++i) {
      const std::size_t r = a.part.reverse ? a.records.size() - 1 - i : i;
      const double t = geometry::to_seconds(a.records[r].scan.stamp_ns);
      a.steps.push_back({a.part.delay_s + (a.part.reverse ? part_end - t : t - part_begin), r});
    }
    slam::SlamConfig config = scenario.slam;
    if (seed >= 0) config.seed = static_cast<std::uint64_t>(seed) + k;
    a.agent = slam::make_agent(config);
    if (!a.agent->has_tbm_map()) throw std::runtime_error("the flock needs cell_model: tbm");
    std::fprintf(stderr, "flock_offline: agent %s: %zu scans of %s [%.1f, %.1f] s%s, starts at %.1f s\n",
                 a.part.name.c_str(), a.records.size(), a.part.bag.c_str(), part_begin - a.first_stamp_s,
                 part_end - a.first_stamp_s, a.part.reverse ? " backwards" : "", a.part.delay_s);
  }
  agents[0].linked = true;
  // Events from a simulator file carry bag times: onto the clock of agent a.
  std::vector<RendezvousEvent> events = scenario.events;
  for (RendezvousEvent& e : events) {
    if (!e.bag_time) continue;
    const double bag_time = e.time_s;
    const auto it = index.find(e.agent_a);
    if (it == index.end()) {
      e.time_s = 0.0;
      continue;
    }
    const AgentState& a = agents[it->second];
    const double part_begin = geometry::to_seconds(a.records.front().scan.stamp_ns);
    const double part_end = geometry::to_seconds(a.records.back().scan.stamp_ns);
    e.time_s = std::max(0.0, a.part.delay_s + (a.part.reverse ? part_end - bag_time : bag_time - part_begin));
  }
  std::stable_sort(events.begin(), events.end(),
                   [](const RendezvousEvent& x, const RendezvousEvent& y) { return x.time_s < y.time_s; });

  io::make_dirs(out);
  std::ostringstream reports;
  reports << "[";
  FlockRunSummary summary;
  const auto process_until = [&](double clock_s) {
    // Scans in clock order across agents, up to clock_s.
    for (;;) {
      std::size_t best = agents.size();
      double best_clock = clock_s;
      for (std::size_t k = 0; k < agents.size(); ++k) {
        const AgentState& a = agents[k];
        if (a.next < a.steps.size() && a.steps[a.next].clock_s <= best_clock) {
          if (best == agents.size() || a.steps[a.next].clock_s < best_clock) {
            best = k;
            best_clock = a.steps[a.next].clock_s;
          }
        }
      }
      if (best == agents.size()) return;
      AgentState& a = agents[best];
      const Step step = a.steps[a.next++];
      ScanRecord& record = a.records[step.record];
      geometry::LaserScan scan = record.scan;
      scan.stamp_ns = static_cast<geometry::StampNs>(std::llround((step.clock_s + 1.0) * 1e9));
      const slam::StepResult result =
          a.agent->process(scan, record.has_odom ? std::optional<Pose2>(record.odom_pose) : std::nullopt);
      if (result.status == slam::StepStatus::kSkipped) continue;
      a.trajectory.push_back({record.scan.stamp_ns, result.pose});
      a.last = &record;
    }
  };
  bool first_report = true;
  for (std::size_t next_event = 0; next_event < events.size(); ++next_event) {
    const RendezvousEvent e = events[next_event];
    process_until(e.time_s);
    std::string reason;
    flock::Alignment alignment;
    flock::MergeStats merged_b, merged_a;
    double merge_ms = 0.0;
    std::size_t bytes = 0;
    const auto ia = index.find(e.agent_a), ib = index.find(e.agent_b);
    if (ia == index.end() || ib == index.end()) {
      reason = "unknown agent '" + (ia == index.end() ? e.agent_a : e.agent_b) + "': nothing merged";
    } else if (!agents[ia->second].last || !agents[ib->second].last) {
      reason = "agent '" + (agents[ia->second].last ? e.agent_b : e.agent_a) + "' has no map yet: nothing merged";
    } else {
      AgentState& a = agents[ia->second];
      AgentState& b = agents[ib->second];
      // Read-only until a merge is accepted: the writable map tells the
      // agent it holds what its stored scans do not (no re-render after).
      const flock::TbmGrid& map_a = *std::as_const(*a.agent).tbm_map();
      const flock::TbmGrid& map_b = *std::as_const(*b.agent).tbm_map();
      flock::PeerView peer{a.part.name, &map_a, &a.last->scan, a.agent->pose()};
      alignment = flock::align_peer(map_b, b.agent->pose(), peer, scenario.flock);
      reason = alignment.reason;
      // What would cross the link: a's scan and map to b, b's map back.
      bytes = map::encoded_size(map_a) + a.last->scan.beams.size() * 4 + 64;
      if (alignment.accepted) {
        bytes += map::encoded_size(map_b);
        const flock::CellRegions conflicts = alignment.conflicts.cells();
        std::optional<flock::TbmGrid> b_before;  // what a merges: b's map before b merged a's
        if (scenario.merge_both) b_before.emplace(flock::copy_map(map_b));
        merged_b = flock::merge_maps(b.agent->tbm_map(), map_a, alignment.peer_map_in_this_map, scenario.flock.merge,
                                     conflicts);
        merge_ms += merged_b.cpu_ms;
        if (scenario.merge_both) {
          merged_a = flock::merge_maps(a.agent->tbm_map(), *b_before, alignment.peer_map_in_this_map.inverse(), scenario.flock.merge,
                                       {}, conflicts);
          merge_ms += merged_a.cpu_ms;
        }
        // The link to the first agent's frame, when one side has it.
        if (a.linked && !b.linked) {
          b.map_in_root = a.map_in_root * alignment.peer_map_in_this_map.inverse();
          b.linked = true;
        } else if (b.linked && !a.linked) {
          a.map_in_root = b.map_in_root * alignment.peer_map_in_this_map;
          a.linked = true;
        }
      }
    }
    const bool accepted = alignment.accepted;
    accepted ? ++summary.merges_accepted : ++summary.merges_rejected;
    // Weak or ambiguous: try again soon, while the two are still together
    // (and within the retry window).
    const double first = e.first_time_s >= 0.0 ? e.first_time_s : e.time_s;
    const double window = e.together_s >= 0.0 ? std::min(e.together_s, scenario.retry_window_s) : scenario.retry_window_s;
    if (!accepted && (reason.rfind("weak", 0) == 0 || reason.rfind("ambiguous", 0) == 0) &&
        e.time_s + scenario.retry_period_s <= first + window + 1e-9) {
      RendezvousEvent retry = e;
      retry.time_s = e.time_s + scenario.retry_period_s;
      retry.first_time_s = first;
      retry.source = e.source.find("retry") == std::string::npos ? e.source + " (retry)" : e.source;
      const auto at = std::upper_bound(events.begin() + static_cast<std::ptrdiff_t>(next_event) + 1, events.end(), retry,
                                       [](const RendezvousEvent& x, const RendezvousEvent& y) { return x.time_s < y.time_s; });
      events.insert(at, retry);
    }
    const std::size_t offered = merged_b.cells_combined + merged_b.cells_added + merged_b.cells_excluded;
    const Pose2& rel = alignment.peer_map_in_this_map;
    char text[1600];
    std::snprintf(text, sizeof(text),
                  "%s\n  {\"time_s\": %.3f, \"agent_a\": \"%s\", \"agent_b\": \"%s\", \"computed_by\": \"%s\", "
                  "\"source\": \"%s\",\n   \"accepted\": %s, \"reason\": \"%s\",\n"
                  "   \"relative_pose\": [%.4f, %.4f, %.5f], \"score\": %.4f, \"coarse_score\": %.4f, "
                  "\"runner_up_score\": %.4f, \"ambiguity\": %.4f, \"runner_up_from_best\": [%.3f, %.3f, %.4f],\n"
                  "   \"conflict_regions\": %zu, \"flagged_share\": %.4f, \"excluded_fraction\": %.4f, "
                  "\"cells_combined\": %zu, \"cells_added\": %zu,\n"
                  "   \"grid_ms\": %.1f, \"match_ms\": %.1f, \"conflict_ms\": %.1f, \"merge_ms\": %.1f, "
                  "\"bytes_exchanged\": %zu}",
                  first_report ? "" : ",", e.time_s, json_escape(e.agent_a).c_str(), json_escape(e.agent_b).c_str(),
                  json_escape(e.agent_b).c_str(), json_escape(e.source).c_str(), accepted ? "true" : "false",
                  json_escape(reason).c_str(), rel.x(), rel.y(), rel.theta(), alignment.match.score,
                  alignment.match.coarse_score, alignment.match.runner_up_score, alignment.match.ambiguity,
                  alignment.match.pose.between(alignment.match.runner_up).x(),
                  alignment.match.pose.between(alignment.match.runner_up).y(),
                  alignment.match.pose.between(alignment.match.runner_up).theta(),
                  alignment.conflicts.regions.size(), alignment.conflicts.flagged_share,
                  offered ? static_cast<double>(merged_b.cells_excluded) / offered : 0.0, merged_b.cells_combined,
                  merged_b.cells_added, alignment.grid_ms, alignment.match.cpu_ms, alignment.conflict_ms, merge_ms,
                  bytes);
    reports << text;
    first_report = false;
    std::fprintf(stderr, "flock_offline: %.1f s: %s -> %s: %s (score %.3f, ambiguity %.3f, %.0f ms)\n", e.time_s,
                 e.agent_a.c_str(), e.agent_b.c_str(), reason.c_str(), alignment.match.score,
                 alignment.match.ambiguity, alignment.match.cpu_ms);
  }
  process_until(std::numeric_limits<double>::infinity());
  reports << "\n]\n";
  std::ofstream(out + "/merge_reports.json") << reports.str();

  io::Trajectory merged;
  io::make_dirs(out + "/merged");
  for (AgentState& a : agents) {
    const std::string dir = out + "/" + a.part.name;
    io::make_dirs(dir);
    std::sort(a.trajectory.begin(), a.trajectory.end(),
              [](const io::StampedPose& x, const io::StampedPose& y) { return x.stamp_ns < y.stamp_ns; });
    io::write_tum(dir + "/trajectory.tum", a.trajectory);
    io::write_map_image(dir + "/map.yaml", dir + "/map.pgm", a.agent->occupancy_image());
    a.agent->save_map(dir + "/map.tbm");
    if (a.linked) {
      io::Trajectory in_root;
      for (const io::StampedPose& p : a.trajectory) in_root.push_back({p.stamp_ns, a.map_in_root * p.pose});
      io::write_tum(out + "/merged/" + a.part.name + ".tum", in_root);
      merged.insert(merged.end(), in_root.begin(), in_root.end());
    }
  }
  std::stable_sort(merged.begin(), merged.end(),
                   [](const io::StampedPose& x, const io::StampedPose& y) { return x.stamp_ns < y.stamp_ns; });
  // One pose per stamp (two agents may share a scan of the same log, or
  // simulated robots a stamp): the earlier agent's.
  merged.erase(std::unique(merged.begin(), merged.end(),
                           [](const io::StampedPose& x, const io::StampedPose& y) { return x.stamp_ns == y.stamp_ns; }),
               merged.end());
  io::write_tum(out + "/merged/trajectory.tum", merged);
  io::write_map_image(out + "/merged/map.yaml", out + "/merged/map.pgm", agents[0].agent->occupancy_image());
  std::ofstream summary_file(out + "/summary.json");
  summary_file << "{\n  \"scenario\": \"" << json_escape(scenario.path) << "\",\n  \"agents\": [";
  for (std::size_t k = 0; k < agents.size(); ++k) {
    const AgentState& a = agents[k];
    summary_file << (k ? ", " : "") << "{\"name\": \"" << json_escape(a.part.name) << "\", \"scans\": " << a.records.size()
                 << ", \"linked_to_first\": " << (a.linked ? "true" : "false") << ", \"map_in_first\": [" << a.map_in_root.x()
                 << ", " << a.map_in_root.y() << ", " << a.map_in_root.theta() << "]}";
  }
  summary_file << "],\n  \"merges_accepted\": " << summary.merges_accepted
               << ",\n  \"merges_rejected\": " << summary.merges_rejected << "\n}\n";
  return summary;
}

}  // namespace flock_slam::ros_bridge
