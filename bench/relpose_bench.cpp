// flock_bench_relpose: the relative-pose bar of issue 5 (docs/benchmarks.md).
// Cases with a known answer, cut from the Freiburg logs and the simulated
// multi-robot bags:
//  - a Freiburg log is run once by the single-agent SLAM; the map of its
//    first half (scans added at their SLAM poses) is "agent A's map", and a
//    scan of the second half taken where the robot came back (within 1 m of
//    a first-half pose, half its points on mapped walls), with the map of
//    the second half around it, is "agent B's query", its SLAM pose the
//    answer;
//  - in a simulated bag robot1's SLAM map is A's map and another robot's
//    scan (and map) B's, where robot1 passed within 1 m, the answer from
//    ground truth (in the frame robot1's SLAM put its map);
//  - negatives: a scan from another log or world, which cannot fit.
// Each case's prior is the answer moved up to 3 m in a random direction
// with a random heading; the estimator searches ±5 m, ±pi.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <sys/stat.h>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/common/random.h"
#include "flock_slam/flock/conflict.h"
#include "flock_slam/flock/map_merge.h"
#include "flock_slam/flock/relative_pose.h"
#include "flock_slam/flock/rendezvous.h"
#include "flock_slam/map/map_file.h"
#include "flock_slam/geometry/pose_timeline.h"
#include "flock_slam/io/cli.h"
#include "flock_slam/io/paths.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/map/scan_update.h"
#include "flock_slam/matching/scan_scorer.h"
#include "flock_slam/ros/bag_reader.h"
#include "flock_slam/slam/agent.h"
#include "flock_slam/slam/config.h"

namespace {

using namespace flock_slam;
using geometry::Pose2;

constexpr const char* kUsage =
    "usage: flock bench_relpose [--datasets DIR] [--logs aces,intel,fr079,mit-csail] [--sim yes|no]\n"
    "                           [--seeds \"1 2 3 4 5\"] [--positives-per-source N] [--negatives-per-map N]\n"
    "                           [--config slam.yaml] [--out DIR] [--min-score S] [--max-ambiguity A]\n"
    "                           [--map-radius M (0: the scan alone)] [--cache DIR (SLAM runs kept)]\n"
    "                           [--conflict-boxes N (per Freiburg log and seed; 0: none)] [--merge-cost yes|no]\n"
    "                           [--coarsen N] [--levels N] [--search-range M] [--search-spacing M] [--refine-window M]\n"
    "                           [--recent-scans N (the query adds B's last N scans; 0: none)]\n"
    "                           [--observed-only yes|no] [--min-observed-share S] [--max-candidates N]\n"
    "                           [--ambiguity-min-t T (0: the ratio --max-ambiguity)] [--ambiguity-block M]\n"
    "                           [--polish-evaluations N] [--polish-max-turn RAD] (relative_pose.polish_*)\n"
    "                           [--conflict-seed-walls N (0: ORB clusters only)] [--conflict-seed-explained F]\n"
    "                           [--answers final|step|relations (the Freiburg positives' answers, final by default; see the code)]\n"
    "  prints per seed: recovered share (accepted, <= 0.10 m and 1 deg), false acceptances, median time\n";

using Grid = map::GridMap<map::TbmCell>;

struct Run {
  std::vector<ros_bridge::ScanRecord> records;
  std::vector<Pose2> poses;
  std::vector<int> frames;  // per record: loop closures that moved the graph so far (a new frame each)
  // per record: its pose after the run's last optimisation (the step's
  // pose without the global layer): one frame for the whole run
  std::vector<Pose2> final_poses;
};

// Agent B's side of a case: its scan, its own map and its pose in it.
struct Query {
  geometry::LaserScan scan;
  const Grid* own_map = nullptr;
  Pose2 own_pose;
  Pose2 truth;  // B's base in A's map (positives)
  const Run* run = nullptr;  // B's run: its scans before this one are its recent scans ...
  std::size_t index = 0;     // ... this one's index in it ...
  std::size_t first = 0;     // ... and B's first scan there
};

struct Source {
  std::string name;
  std::unique_ptr<Grid> map;  // agent A's map
  std::vector<std::unique_ptr<Grid>> own_maps;  // the B agents' maps
  std::vector<Pose2> map_poses;  // where A's scans were taken (priors for negatives)
  std::vector<Query> positives;  // candidates with an answer in A's map
  std::vector<Query> queries;    // every B scan (negatives elsewhere)
  std::vector<std::unique_ptr<Run>> runs;  // B's runs
  // The halves at the run's final poses, for conflict detection: they agree
  // wherever the run's loops were closed (the step poses of the first half
  // predate the corrections of the second: aces's halves sat up to a metre
  // apart there, and every box "displaced" in them was lost among the
  // halves' own disagreements).
  std::unique_ptr<Grid> final_a, final_b;
};

// What B would offer as its recent scans at the query: its scans of the
// last 30 s (at most 300) fed to RecentScans as they came.
std::vector<geometry::Point2> recent_view(const Query& q, const flock::RelativePoseConfig& config) {
  if (!q.run || config.recent_scans <= 0) return {};
  flock::RecentScans recent(config);
  const double now_s = geometry::to_seconds(q.run->records[q.index].scan.stamp_ns);
  for (std::size_t i = q.index > 300 + q.first ? q.index - 300 : q.first; i <= q.index; ++i) {
    if (now_s - geometry::to_seconds(q.run->records[i].scan.stamp_ns) > 30.0) continue;
    if (q.run->frames[i] != q.run->frames[q.index]) continue;  // before a loop closure moved B's frame
    recent.add(q.run->records[i].scan, q.run->poses[i]);
  }
  return recent.view(q.run->poses[q.index]);
}

flock::QueryPoints query_of(const Query& q, const flock::RelativePoseConfig& config) {
  const std::vector<geometry::Point2> recent = recent_view(q, config);
  return flock::make_query(&q.scan, q.own_map, q.own_pose, config, &recent);
}

// Share of the points that land within a cell of an occupied map cell.
double overlap(const map::GridMap<map::TbmCell>& map, const geometry::LaserScan& scan, const Pose2& pose) {
  const matching::ScanPoints points = matching::make_scan_points(scan, matching::ScanPointsConfig());
  if (points.size() == 0) return 0.0;
  int hits = 0;
  for (const geometry::Point2& p : points.points) {
    const map::CellIndex c = map.index(pose * p);
    bool hit = false;
    for (int dy = -1; dy <= 1 && !hit; ++dy) {
      for (int dx = -1; dx <= 1 && !hit; ++dx) hit = map.at(c.x + dx, c.y + dy).probability() > 0.6;
    }
    hits += hit;
  }
  return static_cast<double>(hits) / points.size();
}

// Positions on a 1 m hash, to find revisits quickly.
class Visited {
 public:
  void add(const Pose2& p) { cells_[key(p.x(), p.y())].push_back(p); }
  bool near(const Pose2& p, double distance_m) const {
    const auto [kx, ky] = key(p.x(), p.y());
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const auto it = cells_.find({kx + dx, ky + dy});
        if (it == cells_.end()) continue;
        for (const Pose2& q : it->second) {
          if (std::hypot(p.x() - q.x(), p.y() - q.y()) < distance_m) return true;
        }
      }
    }
    return false;
  }

 private:
  static std::pair<int, int> key(double x, double y) {
    return {static_cast<int>(std::floor(x)), static_cast<int>(std::floor(y))};
  }
  std::map<std::pair<int, int>, std::vector<Pose2>> cells_;
};

std::string g_cache;  // --cache: SLAM trajectories kept between runs

Run run_slam(const std::string& bag, const ros_bridge::BagReaderOptions& options, const slam::SlamConfig& config) {
  ros_bridge::BagReader reader(bag, options);
  std::string cache;
  if (!g_cache.empty()) {
    std::string key = bag + options.scan_topic + "_seed" + std::to_string(config.seed);
    for (char& c : key) {
      if (c == '/' || c == '.') c = '_';
    }
    cache = g_cache + "/" + key + ".tum";
  }
  io::Trajectory cached;
  struct stat st;
  std::vector<int> cached_frames;
  io::Trajectory cached_final;
  if (!cache.empty() && stat(cache.c_str(), &st) == 0 && stat((cache + ".frames").c_str(), &st) == 0 &&
      stat((cache + ".final.tum").c_str(), &st) == 0) {
    cached = io::read_tum(cache);
    cached_final = io::read_tum(cache + ".final.tum");
    std::ifstream in(cache + ".frames");
    for (int f; in >> f;) cached_frames.push_back(f);
    if (cached_frames.size() != cached.size() || cached_final.size() != cached.size()) {
      cached.clear(), cached_frames.clear(), cached_final.clear();
    }
  }
  std::unique_ptr<slam::Agent> agent = slam::make_agent(config);
  Run run;
  std::size_t k = 0;
  while (auto record = reader.next()) {
    if (!cached.empty()) {
      if (k < cached.size() && cached[k].stamp_ns == record->scan.stamp_ns) {
        if (cached_final[k].stamp_ns != cached[k].stamp_ns) {
          throw std::runtime_error("bench_relpose: cache '" + cache + ".final.tum' does not match '" + cache +
                                   "' (delete both to rerun the SLAM)");
        }
        run.frames.push_back(cached_frames[k]);
        run.final_poses.push_back(cached_final[k].pose);
        run.poses.push_back(cached[k++].pose);
        run.records.push_back(std::move(*record));
      }
      continue;
    }
    const slam::StepResult step = agent->process(
        record->scan, record->has_odom ? std::optional<Pose2>(record->odom_pose) : std::nullopt);
    if (step.status == slam::StepStatus::kSkipped) continue;
    run.records.push_back(std::move(*record));
    run.poses.push_back(step.pose);
    run.frames.push_back((run.frames.empty() ? 0 : run.frames.back()) + (step.loop_closed ? 1 : 0));
  }
  if (cached.empty()) {
    run.final_poses = run.poses;
    const std::vector<slam::TimedPose> optimized = agent->optimized_trajectory();
    std::size_t j = 0;
    for (std::size_t i = 0; i < run.records.size(); ++i) {
      while (j < optimized.size() && optimized[j].stamp_ns < run.records[i].scan.stamp_ns) ++j;
      if (j < optimized.size() && optimized[j].stamp_ns == run.records[i].scan.stamp_ns) run.final_poses[i] = optimized[j].pose;
    }
  }
  if (!cache.empty() && cached.empty()) {
    io::Trajectory t, final;
    for (std::size_t i = 0; i < run.records.size(); ++i) {
      t.push_back({run.records[i].scan.stamp_ns, run.poses[i]});
      final.push_back({run.records[i].scan.stamp_ns, run.final_poses[i]});
    }
    io::write_tum(cache, t);
    io::write_tum(cache + ".final.tum", final);
    std::ofstream frames(cache + ".frames");
    for (int f : run.frames) frames << f << "\n";
  }
  return run;
}

// Where a Freiburg positive's answer comes from (--answers):
//  final (the default): A's map, B's map and pose, and B's answer at a
//             revisit within 1 m of A's poses, all at the run's last
//             optimisation: one frame, so the two halves agree where the run
//             closed its loops (a little optimistic: A's half is straightened
//             by loops B's half closed; B's recent scans, with --recent-scans,
//             keep their step poses: only their relative geometry is used);
//  step:      the same at the poses the steps returned, as this bench had it
//             until issue 19's twelfth step: a loop closed after the first half
//             re-renders the live map but not A's, and B's answer there can be
//             metres off A's map (aces: 42 of 150 positives "accepted but
//             wrong" 0.43 m off, scoring 0.63 where the answer scores 0.33);
//  relations: final poses, and B's answer from the log's reference relations
//             (A's pose at t1 composed with the relation to a second-half t2):
//             it carries the run's relative error between t1 and the scans
//             that drew A's map around t2, about the 0.10 m criterion itself
//             (fr079: median 0.12 m), so it is kept for inspection only.
std::string g_answers = "final";

struct Relation {
  std::int64_t t1_ns, t2_ns;
  Pose2 delta;  // the robot at t2 in its pose at t1
};

std::vector<Relation> read_relations(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path + " (--answers relations needs it)");
  std::vector<Relation> out;
  for (std::string line; std::getline(in, line);) {
    std::istringstream fields(line);
    double t1, t2, x, y, z, roll, pitch, yaw;
    if (!(fields >> t1 >> t2 >> x >> y >> z >> roll >> pitch >> yaw)) continue;
    out.push_back({std::llround(t1 * 1e9), std::llround(t2 * 1e9), Pose2(x, y, yaw)});
  }
  return out;
}

Source freiburg_source(const std::string& name, const std::string& bag, const std::string& relations_file,
                       const slam::SlamConfig& config) {
  std::fprintf(stderr, "bench_relpose: %s: SLAM over the log ...\n", name.c_str());
  Source source;
  source.runs.push_back(std::make_unique<Run>(run_slam(bag, ros_bridge::BagReaderOptions(), config)));
  const Run& run = *source.runs.back();
  const std::vector<Pose2>& poses = g_answers == "step" ? run.poses : run.final_poses;
  source.name = name;
  source.map = std::make_unique<map::GridMap<map::TbmCell>>(config.cell_size_m);
  const std::size_t half = run.records.size() / 2;
  Visited visited;
  for (std::size_t i = 0; i < half; ++i) {
    map::add_scan(source.map.get(), run.records[i].scan, poses[i], config.map_update);
    source.map_poses.push_back(poses[i]);
    visited.add(poses[i]);
  }
  // Agent B: the second half, its map from all of it (B's map at a meeting
  // would hold only its past: a little optimistic).
  source.own_maps.push_back(std::make_unique<Grid>(config.cell_size_m));
  for (std::size_t i = half; i < run.records.size(); ++i) {
    map::add_scan(source.own_maps.back().get(), run.records[i].scan, poses[i], config.map_update);
  }
  source.final_a = std::make_unique<Grid>(config.cell_size_m);
  source.final_b = std::make_unique<Grid>(config.cell_size_m);
  for (std::size_t i = 0; i < run.records.size(); ++i) {
    map::add_scan(i < half ? source.final_a.get() : source.final_b.get(), run.records[i].scan, run.final_poses[i],
                  config.map_update);
  }
  // With reference relations: each second-half scan's answer, from the
  // first relation that ties it to a first-half scan.
  std::map<std::int64_t, std::size_t> index_of;
  for (std::size_t i = 0; i < run.records.size(); ++i) index_of[run.records[i].scan.stamp_ns] = i;
  const auto record_at = [&](std::int64_t stamp_ns) -> std::optional<std::size_t> {
    auto it = index_of.lower_bound(stamp_ns - 1000000);  // the file's stamps: microseconds in decimal
    if (it == index_of.end() || it->first > stamp_ns + 1000000) return std::nullopt;
    return it->second;
  };
  std::map<std::size_t, Pose2> answers;
  if (g_answers == "relations") {
    for (const Relation& r : read_relations(relations_file)) {
      const std::optional<std::size_t> i1 = record_at(r.t1_ns), i2 = record_at(r.t2_ns);
      if (!i1 || !i2 || (*i1 < half) == (*i2 < half)) continue;
      if (*i1 < half) answers.emplace(*i2, poses[*i1] * r.delta);
      else answers.emplace(*i1, poses[*i2] * r.delta.inverse());
    }
  }
  for (std::size_t i = half; i < run.records.size(); ++i) {
    const Pose2& p = poses[i];
    Query query{run.records[i].scan, source.own_maps.back().get(), p, p, &run, i, half};
    if (g_answers == "relations") {
      const auto a = answers.find(i);
      source.queries.push_back(query);
      if (a == answers.end()) continue;
      query.truth = a->second;
    } else {
      source.queries.push_back(query);
    }
    const bool near = visited.near(query.truth, 1.0);
    if (near && overlap(*source.map, run.records[i].scan, query.truth) >= 0.5) source.positives.push_back(query);
  }
  std::fprintf(stderr, "bench_relpose: %s: %zu scans, %zu revisit candidates (answers: %s)\n", name.c_str(),
               run.records.size(), source.positives.size(), g_answers.c_str());
  return source;
}

Source sim_source(const std::string& root, const std::string& name, const std::vector<std::string>& robots,
                  const slam::SlamConfig& config) {
  const std::string bag = root + "/bags/" + name + ".bag";
  std::fprintf(stderr, "bench_relpose: %s: SLAM of %s ...\n", name.c_str(), robots[0].c_str());
  ros_bridge::BagReaderOptions options;
  options.scan_topic = "/" + robots[0] + "/scan";
  const Run run = run_slam(bag, options, config);
  Source source;
  source.name = name;
  source.map = std::make_unique<map::GridMap<map::TbmCell>>(config.cell_size_m);
  Visited visited;
  for (std::size_t i = 0; i < run.records.size(); ++i) {
    map::add_scan(source.map.get(), run.records[i].scan, run.poses[i], config.map_update);
    source.map_poses.push_back(run.poses[i]);
    visited.add(run.poses[i]);
  }
  // robot1's map frame in the world: its ground truth at its first scan.
  const auto timeline = [&](const std::string& robot) {
    geometry::PoseTimeline t;
    for (const io::StampedPose& s : io::read_tum(root + "/bags/" + name + "." + robot + ".gt.tum")) t.add(s.stamp_ns, s.pose);
    return t;
  };
  // The map's frame in the world: the rigid fit of robot1's SLAM positions
  // to its ground truth (the map's frame is where SLAM put it, a few cm
  // from robot1's true first pose).
  const geometry::PoseTimeline gt0 = timeline(robots[0]);
  double gx = 0, gy = 0, sx = 0, sy = 0;
  std::vector<std::pair<geometry::Point2, geometry::Point2>> pairs;
  for (std::size_t i = 0; i < run.records.size(); ++i) {
    const std::optional<Pose2> g = gt0.at(run.records[i].scan.stamp_ns, 0);
    if (!g) continue;
    pairs.push_back({{g->x(), g->y()}, {run.poses[i].x(), run.poses[i].y()}});
    gx += g->x(), gy += g->y(), sx += run.poses[i].x(), sy += run.poses[i].y();
  }
  if (pairs.empty()) throw std::runtime_error(name + ": no ground truth at robot1's scans");
  gx /= pairs.size(), gy /= pairs.size(), sx /= pairs.size(), sy /= pairs.size();
  double cross = 0, dot = 0;
  for (const auto& [g, m] : pairs) {
    cross += (g.x - gx) * (m.y - sy) - (g.y - gy) * (m.x - sx);
    dot += (g.x - gx) * (m.x - sx) + (g.y - gy) * (m.y - sy);
  }
  const double angle = std::atan2(cross, dot);
  const Pose2 rotation(0, 0, angle);
  const geometry::Point2 rotated = rotation * geometry::Point2{gx, gy};
  const Pose2 world_to_map(sx - rotated.x, sy - rotated.y, angle);
  for (std::size_t r = 1; r < robots.size(); ++r) {
    const geometry::PoseTimeline gt = timeline(robots[r]);
    ros_bridge::BagReaderOptions other;
    other.scan_topic = "/" + robots[r] + "/scan";
    source.runs.push_back(std::make_unique<Run>(run_slam(bag, other, config)));
    const Run& b = *source.runs.back();
    source.own_maps.push_back(std::make_unique<Grid>(config.cell_size_m));
    Grid* own = source.own_maps.back().get();
    for (std::size_t i = 0; i < b.records.size(); ++i) map::add_scan(own, b.records[i].scan, b.poses[i], config.map_update);
    for (std::size_t i = 0; i < b.records.size(); ++i) {
      const std::optional<Pose2> truth = gt.at(b.records[i].scan.stamp_ns, 0);
      if (!truth) continue;
      const Query query{b.records[i].scan, own, b.poses[i], world_to_map * *truth, &b, i, 0};
      source.queries.push_back(query);
      if (visited.near(query.truth, 1.0) && overlap(*source.map, query.scan, query.truth) >= 0.5) {
        source.positives.push_back(query);
      }
    }
  }
  std::fprintf(stderr, "bench_relpose: %s: %zu candidates from %zu other robots\n", name.c_str(), source.positives.size(),
               robots.size() - 1);
  return source;
}

Pose2 offset_prior(const Pose2& truth, common::Random* random) {
  const double r = 3.0 * std::sqrt(random->uniform()), a = 2 * M_PI * random->uniform();
  return Pose2(truth.x() + r * std::cos(a), truth.y() + r * std::sin(a), truth.theta() + M_PI * (2 * random->uniform() - 1));
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  return io::run_tool("flock bench_relpose", kUsage, [&]() -> int {
    const io::CommandLine cli(argc, argv, {"datasets", "logs", "sim", "seeds", "positives-per-source",
                                           "negatives-per-map", "config", "out", "min-score",
                                           "max-ambiguity", "map-radius", "unknown-score", "cache",
                                           "conflict-boxes", "merge-cost", "coarsen", "levels",
                                           "search-range", "search-spacing", "refine-window", "recent-scans", "observed-only", "min-observed-share", "max-candidates", "ambiguity-min-t", "ambiguity-block", "answers",
                                           "conflict-seed-walls", "conflict-seed-explained", "polish-evaluations",
                                           "polish-max-turn"});
    g_cache = cli.get("cache", "");
    g_answers = cli.get("answers", "final");
    if (g_answers != "step" && g_answers != "final" && g_answers != "relations") {
      throw std::invalid_argument("--answers must be step, final or relations, not " + g_answers);
    }
    const int conflict_boxes = static_cast<int>(cli.get_int("conflict-boxes", 10));
    const bool merge_cost = cli.get("merge-cost", "yes") == "yes";
    if (!g_cache.empty()) io::make_dirs(g_cache);
    if (cli.help()) {
      std::cout << kUsage;
      return 0;
    }
    const std::string root = FLOCK_SOURCE_DIR;
    const std::string datasets = cli.get("datasets", root + "/../shared/datasets");
    const slam::SlamConfig config =
        cli.has("config") ? slam::load_slam_config(cli.required("config")) : slam::SlamConfig();
    const int positives_per_source = static_cast<int>(cli.get_int("positives-per-source", 50));
    const int negatives_per_map = static_cast<int>(cli.get_int("negatives-per-map", 40));
    std::vector<std::uint64_t> seeds;
    {
      std::istringstream in(cli.get("seeds", "1 2 3 4 5"));
      for (std::uint64_t s; in >> s;) seeds.push_back(s);
    }
    std::vector<Source> sources;
    std::string logs = cli.get("logs", "aces,intel,fr079,mit-csail");
    for (std::size_t start = 0; start < logs.size();) {
      std::size_t comma = logs.find(',', start);
      if (comma == std::string::npos) comma = logs.size();
      const std::string name = logs.substr(start, comma - start);
      start = comma + 1;
      if (name.empty()) continue;
      const std::string bag = datasets + "/freiburg/" + name + ".sort.bag";
      struct stat st;
      if (stat(bag.c_str(), &st) != 0) {
        std::fprintf(stderr, "bench_relpose: %s absent: that log is left out\n", bag.c_str());
        continue;
      }
      sources.push_back(freiburg_source(name, bag, datasets + "/freiburg/" + name + ".relations", config));
    }
    if (cli.get("sim", "yes") == "yes") {
      sources.push_back(sim_source(root, "sim_two", {"robot1", "robot2"}, config));
      sources.push_back(sim_source(root, "sim_three", {"robot1", "robot2", "robot3"}, config));
    }
    if (sources.size() < 2) throw std::runtime_error("need at least two sources (negatives come from another one)");
    flock::RelativePoseConfig relpose;
    relpose.min_score = cli.get_double("min-score", relpose.min_score);
    relpose.max_ambiguity = cli.get_double("max-ambiguity", relpose.max_ambiguity);
    relpose.map_query_radius_m = cli.get_double("map-radius", relpose.map_query_radius_m);
    relpose.unknown_score = cli.get_double("unknown-score", relpose.unknown_score);
    relpose.coarsen = static_cast<int>(cli.get_int("coarsen", relpose.coarsen));
    relpose.levels = static_cast<int>(cli.get_int("levels", relpose.levels));
    relpose.search_max_range_m = cli.get_double("search-range", relpose.search_max_range_m);
    relpose.search_point_spacing_m = cli.get_double("search-spacing", relpose.search_point_spacing_m);
    relpose.refine_window_m = cli.get_double("refine-window", relpose.refine_window_m);
    relpose.recent_scans = static_cast<int>(cli.get_int("recent-scans", relpose.recent_scans));
    relpose.score_observed_only = cli.get("observed-only", relpose.score_observed_only ? "yes" : "no") == "yes";
    relpose.min_observed_share = cli.get_double("min-observed-share", relpose.min_observed_share);
    relpose.max_candidates = static_cast<int>(cli.get_int("max-candidates", relpose.max_candidates));
    relpose.ambiguity_min_t = cli.get_double("ambiguity-min-t", relpose.ambiguity_min_t);
    relpose.ambiguity_block_m = cli.get_double("ambiguity-block", relpose.ambiguity_block_m);
    relpose.polish_evaluations = static_cast<int>(cli.get_int("polish-evaluations", relpose.polish_evaluations));
    relpose.polish_max_turn_rad = cli.get_double("polish-max-turn", relpose.polish_max_turn_rad);
    flock::validate(relpose);
    std::vector<std::unique_ptr<flock::RelativePoseEstimator>> estimators;
    for (const Source& s : sources) {
      estimators.push_back(std::make_unique<flock::RelativePoseEstimator>(*s.map, relpose));
      std::fprintf(stderr, "bench_relpose: %s: search grids %.1f MB, built in %.1f ms\n", s.name.c_str(),
                   estimators.back()->grid_bytes() / 1e6, estimators.back()->build_ms());
    }
    const std::string out = cli.get("out", "");
    std::ofstream csv;
    if (!out.empty()) {
      io::make_dirs(out);
      csv.open(out + "/cases.csv");
      csv << "seed,kind,map,query,accepted,reason,trans_err_m,rot_err_deg,score,ambiguity,ms,truth_score,points,runner_up_dx,runner_up_dy,runner_up_dth,distinct_t,stamp_ns\n";
    }
    std::vector<double> recovered_share, false_share, medians;
    for (std::uint64_t seed : seeds) {
      common::Random random(seed);
      int positives = 0, recovered = 0, found = 0, accepted_wrong = 0, negatives = 0, false_accepts = 0;
      std::vector<double> ms;
      for (std::size_t m = 0; m < sources.size(); ++m) {
        const Source& source = sources[m];
        const std::size_t n = source.positives.size();
        for (int k = 0; k < positives_per_source && n > 0; ++k) {
          const Query& q = source.positives[static_cast<std::size_t>(random.uniform() * n) % n];
          const Pose2 prior = offset_prior(q.truth, &random);
          const flock::QueryPoints query = query_of(q, relpose);
          const flock::RelativePoseResult r = estimators[m]->estimate(query, prior);
          const double truth_score = estimators[m]->score_at(query, q.truth);
          const Pose2 error = q.truth.between(r.pose);
          const bool right = error.translation_norm() <= 0.10 && std::abs(error.theta()) <= M_PI / 180;
          ++positives;
          found += right;
          recovered += right && r.accepted;
          accepted_wrong += !right && r.accepted;
          ms.push_back(r.cpu_ms);
          if (csv) {
            csv << seed << ",positive," << source.name << "," << source.name << "," << r.accepted << ",\"" << r.reason
                << "\"," << error.translation_norm() << "," << std::abs(error.theta()) * 180 / M_PI << "," << r.score
                << "," << r.ambiguity << "," << r.cpu_ms << "," << truth_score << "," << query.search.size() << ","
                << r.pose.between(r.runner_up).x() << "," << r.pose.between(r.runner_up).y() << ","
                << r.pose.between(r.runner_up).theta() << "," << r.distinct_t << "," << q.scan.stamp_ns << "\n";
          }
        }
        for (int k = 0; k < negatives_per_map; ++k) {
          std::size_t other = static_cast<std::size_t>(random.uniform() * (sources.size() - 1)) % (sources.size() - 1);
          if (other >= m) ++other;
          const Source& from = sources[other];
          const Query& q =
              from.queries[static_cast<std::size_t>(random.uniform() * from.queries.size()) % from.queries.size()];
          const Pose2& at = source.map_poses[static_cast<std::size_t>(random.uniform() * source.map_poses.size()) %
                                             source.map_poses.size()];
          const Pose2 prior = offset_prior(at, &random);
          const flock::RelativePoseResult r =
              estimators[m]->estimate(query_of(q, relpose), prior);
          ++negatives;
          false_accepts += r.accepted;
          ms.push_back(r.cpu_ms);
          if (csv) {
            csv << seed << ",negative," << source.name << "," << from.name << "," << r.accepted << ",\"" << r.reason
                << "\",,," << r.score << "," << r.ambiguity << "," << r.cpu_ms << ",,,,,," << r.distinct_t << "," << q.scan.stamp_ns << "\n";
          }
        }
      }
      recovered_share.push_back(100.0 * recovered / std::max(1, positives));
      false_share.push_back(100.0 * false_accepts / std::max(1, negatives));
      medians.push_back(median(ms));
      std::printf("seed %llu: positives %d: recovered (accepted, <= 0.10 m, <= 1 deg) %.1f%%, best pose right %.1f%%, "
                  "accepted but wrong %d; negatives %d: falsely accepted %.2f%%; median %.1f ms per relative pose\n",
                  static_cast<unsigned long long>(seed), positives, recovered_share.back(), 100.0 * found / positives,
                  accepted_wrong, negatives, false_share.back(), medians.back());
      std::fflush(stdout);
    }
    const auto mean_std = [](const std::vector<double>& v) {
      const double mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
      double var = 0.0;
      for (double x : v) var += (x - mean) * (x - mean);
      char text[64];
      std::snprintf(text, sizeof(text), "%.2f +- %.2f", mean, v.size() > 1 ? std::sqrt(var / (v.size() - 1)) : 0.0);
      return std::string(text);
    };
    std::printf("over %zu seeds: recovered %s %%, falsely accepted %s %%, median time %s ms\n", seeds.size(),
                mean_std(recovered_share).c_str(), mean_std(false_share).c_str(), mean_std(medians).c_str());
    if (conflict_boxes > 0) {
      // Conflict detection on the Freiburg halves: A's map (first half) and
      // B's (second half), both at the run's final poses, are in one frame
      // and agree where the run is right; then a box of B's is displaced
      // 0.5-1.0 m, as a wrong match would leave it.
      std::vector<double> iou_means, detected_shares, clean_flags, excluded_shares, own_means;
      flock::ConflictConfig cc;
      cc.seed_min_walls = static_cast<int>(cli.get_int("conflict-seed-walls", cc.seed_min_walls));
      cc.seed_explained = cli.get_double("conflict-seed-explained", cc.seed_explained);
      flock::validate(cc);
      int seeded = 0, searched = 0;
      for (std::uint64_t seed : seeds) {
        common::Random random(seed * 7919);
        double iou_sum = 0.0, clean_sum = 0.0, excluded_sum = 0.0, own_sum = 0.0;
        int boxes = 0, detected = 0, cleans = 0;
        for (const Source& source : sources) {
          if (source.name.rfind("sim_", 0) == 0) continue;
          const Grid& a = *source.final_a;
          const Grid& b = *source.final_b;
          const flock::ConflictReport clean = flock::detect_conflicts(a, b, cc);
          const flock::CellRegions clean_cells = clean.cells();
          clean_sum += clean.flagged_share;
          if (seed == seeds.front()) {
            std::fprintf(stderr, "bench_relpose: conflicts: %s's clean halves: %zu regions, %.2f %% of the map flagged\n",
                         source.name.c_str(), clean.regions.size(), 100.0 * clean.flagged_share);
            // The same halves at a relation a little wrong, as a real merge's is:
            // B moved 0.1 m and turned 0.5 degrees about its centre.
            const map::CellBounds all = b.bounds();
            const double cx = 0.5 * (all.min_x + all.max_x) * b.cell_size_m(), cy = 0.5 * (all.min_y + all.max_y) * b.cell_size_m();
            const Pose2 about(cx, cy, 0.0), off = about * Pose2(0.0707, 0.0707, 0.5 * M_PI / 180) * about.inverse();
            const flock::ConflictReport slightly =
                flock::detect_conflicts(a, flock::transform_map(b, off, b.cell_size_m()), cc);
            std::fprintf(stderr, "bench_relpose: conflicts: %s's clean halves 0.1 m and 0.5 deg off: %zu regions, %.2f %% flagged\n",
                         source.name.c_str(), slightly.regions.size(), 100.0 * slightly.flagged_share);
          }
          ++cleans;
          const map::CellBounds bounds = b.bounds();
          for (int k = 0; k < conflict_boxes; ++k) {
            // A box of 5-8 m holding walls of both maps.
            map::CellBounds box;
            for (int attempt = 0; attempt < 200; ++attempt) {
              const int w = static_cast<int>((5.0 + 3.0 * random.uniform()) / 0.05);
              const int h = static_cast<int>((5.0 + 3.0 * random.uniform()) / 0.05);
              const int x0 = bounds.min_x + static_cast<int>(random.uniform() * std::max(1, bounds.width() - w));
              const int y0 = bounds.min_y + static_cast<int>(random.uniform() * std::max(1, bounds.height() - h));
              box = {x0, y0, x0 + w - 1, y0 + h - 1};
              int walls = 0;
              for (int y = box.min_y; y <= box.max_y; y += 2) {
                for (int x = box.min_x; x <= box.max_x; x += 2) {
                  walls += b.at(x, y).probability() > 0.65 && a.at(x, y).probability() > 0.65;
                }
              }
              if (walls > 150) break;
            }
            const double angle = 2 * M_PI * random.uniform(), length = 0.5 + 0.5 * random.uniform();
            const int sx = static_cast<int>(std::lround(length * std::cos(angle) / 0.05));
            const int sy = static_cast<int>(std::lround(length * std::sin(angle) / 0.05));
            Grid wrong = flock::copy_map(b);
            for (int y = box.min_y; y <= box.max_y; ++y) {
              for (int x = box.min_x; x <= box.max_x; ++x) wrong.mutable_at(x, y) = map::TbmCell();
            }
            for (int y = box.min_y; y <= box.max_y; ++y) {
              for (int x = box.min_x; x <= box.max_x; ++x) wrong.mutable_at(x + sx, y + sy) = b.at(x, y);
            }
            const flock::ConflictReport report = flock::detect_conflicts(a, wrong, cc);
            seeded += report.seeded_regions;
            searched += report.seeds;
            const flock::CellRegions flagged = report.cells();
            flock::CellRegions truth;
            truth.boxes = {box, {box.min_x + sx, box.min_y + sy, box.max_x + sx, box.max_y + sy}};
            std::size_t inter = 0, uni = 0, uni_own = 0;
            const int pad = 300;
            for (int y = box.min_y - pad; y <= box.max_y + pad; ++y) {
              for (int x = box.min_x - pad; x <= box.max_x + pad; ++x) {
                const bool f = flagged.contains(x, y), t = truth.contains(x, y);
                inter += f && t;
                uni += f || t;
                // The same, not counting what the clean halves flag themselves (their own disagreement).
                uni_own += t || (f && !clean_cells.contains(x, y));
              }
            }
            const double iou = uni ? static_cast<double>(inter) / uni : 0.0;
            iou_sum += iou;
            own_sum += uni_own ? static_cast<double>(inter) / uni_own : 0.0;
            detected += iou >= 0.5;
            ++boxes;
            // What the merge leaves out of the displaced content.
            std::size_t known = 0, left_out = 0;
            for (int y = box.min_y; y <= box.max_y; ++y) {
              for (int x = box.min_x; x <= box.max_x; ++x) {
                if (!b.at(x, y).known()) continue;
                ++known;
                left_out += flagged.contains(x + sx, y + sy);
              }
            }
            excluded_sum += known ? static_cast<double>(left_out) / known : 0.0;
            if (csv) {
              csv << seed << ",conflict," << source.name << ",," << (iou >= 0.5) << ",\"" << report.regions.size()
                  << " regions (" << report.seeded_regions << " from contradicting walls), offset " << length << " m\"," << iou << ",,,," << report.cpu_ms << ",,\n";
            }
          }
        }
        iou_means.push_back(iou_sum / std::max(1, boxes));
        own_means.push_back(own_sum / std::max(1, boxes));
        detected_shares.push_back(100.0 * detected / std::max(1, boxes));
        clean_flags.push_back(100.0 * clean_sum / std::max(1, cleans));
        excluded_shares.push_back(100.0 * excluded_sum / std::max(1, boxes));
        std::printf("conflicts seed %llu: %d displaced boxes: IoU mean %.3f, IoU >= 0.5 in %.1f%%, displaced content "
                    "left out %.1f%%; clean halves flagged %.2f%% of the map\n",
                    static_cast<unsigned long long>(seed), boxes, iou_means.back(), detected_shares.back(),
                    excluded_shares.back(), clean_flags.back());
        std::fflush(stdout);
      }
      std::printf("conflicts over %zu seeds: IoU %s, IoU >= 0.5 in %s %%, left out %s %%, clean flagged %s %%\n",
                  seeds.size(), mean_std(iou_means).c_str(), mean_std(detected_shares).c_str(),
                  mean_std(excluded_shares).c_str(), mean_std(clean_flags).c_str());
      std::printf("conflicts: IoU not counting the clean halves' own regions %s\n", mean_std(own_means).c_str());
      if (cc.seed_min_walls > 0) {
        std::printf("conflicts: %d blocks of contradicting walls searched, %d regions found that way\n", searched, seeded);
      }
    }
    if (merge_cost) {
      // The cost of one merge of the largest Freiburg map with its other half.
      const Source* largest = nullptr;
      for (const Source& s : sources) {
        if (s.name.rfind("sim_", 0) == 0) continue;
        if (!largest || s.map->bounds().width() * s.map->bounds().height() >
                            largest->map->bounds().width() * largest->map->bounds().height()) {
          largest = &s;
        }
      }
      if (largest) {
        const Grid& a = *largest->map;
        const Grid& b = *largest->own_maps.front();
        const double start = common::thread_cpu_ms();
        Grid merged = flock::copy_map(a);
        const flock::ConflictReport report = flock::detect_conflicts(a, b, flock::ConflictConfig());
        const double detect_ms = common::thread_cpu_ms() - start;
        const flock::MergeStats stats = flock::merge_maps(&merged, b, Pose2(), flock::MergeConfig(), report.cells());
        const std::size_t bytes = map::encoded_size(b);
        std::printf("merge cost, %s (%.0f x %.0f m): conflict detection %.1f ms, merge %.1f ms, map message %.2f MB\n",
                    largest->name.c_str(), b.bounds().width() * 0.05, b.bounds().height() * 0.05, detect_ms,
                    stats.cpu_ms, bytes / 1e6);
      }
    }
    return 0;
  });
}
