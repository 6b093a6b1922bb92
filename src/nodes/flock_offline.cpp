// flock_offline: runs the single-agent SLAM over a bag without a roscore and
// writes the trajectory, the map (map_server YAML/PGM and the full TBM grid),
// per-scan timings and a summary.
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <numeric>
#include <vector>

#include <nlohmann/json.hpp>

#include "flock_slam/io/cli.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/io/paths.h"
#include "flock_slam/io/staged_folder.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/ros/bag_reader.h"
#include "flock_slam/ros/flock_runner.h"
#include "flock_slam/sim/perturbation.h"
#include "flock_slam/slam/agent.h"
#include "flock_slam/slam/config.h"

namespace {

constexpr const char* kUsage =
    "usage: flock offline --bag BAG --out DIR [--config YAML] [--seed N] [--max-scans N]\n"
    "                     [--scan-topic T] [--odom-source auto|tf|odom_topic|none] [--odom-topic T]\n"
    "                     [--odom-frame F] [--base-frame F] [--perturb LIST]\n"
    "  writes DIR/trajectory.tum, map.yaml + map.pgm, map.tbm, timings.csv, summary.json\n"
    "  --perturb: the log degraded as it is read, seeded by --seed (docs/robustness.md): a comma-separated\n"
    "  list of as_recorded, odom_noise, drop_half, beams_third, range20, start_middle\n"
    "       flock offline --scenario SCENARIO.yaml --out DIR [--seed N]\n"
    "  a flock: N agents from bags or parts of them, with a rendezvous schedule; writes\n"
    "  DIR/<agent>/{trajectory.tum,map.*}, DIR/merged/{map.*,trajectory.tum}, DIR/merge_reports.json\n"
    "  DIR is replaced when the run succeeds, and only when it is new, empty or an earlier result\n";

constexpr long long kMaxInt = std::numeric_limits<long long>::max();

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double position = q * (values.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(position);
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (values[hi] - values[lo]) * (position - lo);
}

double peak_rss_mb() {
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace flock_slam;
  return io::run_tool("flock offline", kUsage, [&]() -> int {
    const io::CommandLine cli(argc, argv,
                              {"bag", "out", "config", "seed", "max-scans", "scan-topic", "odom-source", "odom-topic",
                               "odom-frame", "base-frame", "scenario", "perturb"});
    if (cli.help()) {
      std::cout << kUsage;
      return 0;
    }
    if (cli.has("scenario")) {
      const ros_bridge::FlockScenario scenario = ros_bridge::load_flock_scenario(cli.required("scenario"));
      const long long seed = cli.has("seed") ? cli.get_int("seed", 1, 0, kMaxInt) : -1;
      io::StagedFolder staged(cli.required("out"));
      const ros_bridge::FlockRunSummary summary = ros_bridge::run_flock_scenario(scenario, staged.path(), seed);
      staged.commit();
      const std::string& out = staged.final_path();
      std::printf("%zu agents, %d merges accepted, %d rejected -> %s/\n", scenario.agents.size(),
                  summary.merges_accepted, summary.merges_rejected, out.c_str());
      return 0;
    }
    const std::string bag_path = cli.required("bag");
    const std::string final_out = cli.required("out");
    slam::SlamConfig config = cli.has("config") ? slam::load_slam_config(cli.required("config")) : slam::SlamConfig();
    if (cli.has("seed")) config.seed = static_cast<std::uint64_t>(cli.get_int("seed", 1, 0, kMaxInt));
    const long long max_scans = cli.get_int("max-scans", -1, 1, kMaxInt);
    // The command line first, then the config's input: block, then the bag itself.
    ros_bridge::BagReaderOptions options = ros_bridge::bag_options(config);
    options.scan_topic = cli.get("scan-topic", options.scan_topic);
    options.odom_source = cli.get("odom-source", options.odom_source);
    options.odom_topic = cli.get("odom-topic", options.odom_topic);
    options.odom_frame = cli.get("odom-frame", options.odom_frame);
    options.base_frame = cli.get("base-frame", options.base_frame);
    ros_bridge::BagReader reader(bag_path, options);
    const std::string perturb = cli.get("perturb", "as_recorded");
    sim::Perturbation perturbation(sim::parse_perturbations(perturb, config.seed), reader.scan_messages());
    // Written beside DIR and moved into place only when the run succeeds:
    // a failed run leaves an earlier result untouched and nothing half-written.
    io::StagedFolder staged(final_out);
    const std::string& out = staged.path();
    std::unique_ptr<slam::Agent> agent = slam::make_agent(config);
    std::fprintf(stderr, "flock_offline: %s: %zu scans on %s, %s cells of %.3f m, seed %llu\n", bag_path.c_str(),
                 reader.scan_messages(), reader.scan_topic().c_str(), config.cell_model.c_str(), config.cell_size_m,
                 static_cast<unsigned long long>(config.seed));

    std::ofstream timings(out + "/timings.csv");
    if (!timings) throw std::runtime_error("cannot write '" + out + "/timings.csv'");
    timings << "index,stamp,status,cpu_ms,match_ms,update_ms,filter_us,wall_ms,points,evaluations,score,prior_score,loop_ms,reason\n";
    io::Trajectory trajectory;
    std::vector<double> cpu_ms, filter_us;
    std::size_t filtered = 0;
    double total_cpu_ms = 0.0;
    std::size_t index = 0, skipped = 0, warnings = 0;
    const bool tty = isatty(fileno(stderr)) != 0;
    auto last_report = std::chrono::steady_clock::now();
    std::size_t read = 0;
    while (auto record = reader.next()) {
      if (max_scans >= 0 && static_cast<long long>(index) >= max_scans) break;
      if (!perturbation.keep(read++)) continue;
      std::optional<geometry::Pose2> odom_pose =
          record->has_odom ? std::optional<geometry::Pose2>(record->odom_pose) : std::nullopt;
      perturbation.apply(&record->scan, &odom_pose);
      const auto wall_start = std::chrono::steady_clock::now();
      const slam::StepResult step = agent->process(record->scan, odom_pose);
      const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall_start).count();
      if (step.status == slam::StepStatus::kSkipped) {
        ++skipped;
      } else {
        trajectory.push_back({record->scan.stamp_ns, step.pose});
      }
      if (step.loop_closed) {
        std::fprintf(stderr, "%sflock_offline: scan %zu: %s\n", tty ? "\n" : "", index, step.reason.c_str());
      } else if (!step.reason.empty() && step.status != slam::StepStatus::kFiltered && warnings++ < 20) {
        std::fprintf(stderr, "%sflock_offline: scan %zu (%s): %s\n", tty ? "\n" : "", index,
                     geometry::format_stamp(record->scan.stamp_ns).c_str(), step.reason.c_str());
      }
      const double cpu = step.match_ms + step.update_ms;
      total_cpu_ms += cpu + step.filter_us * 1e-3 + step.loop_ms;
      if (step.status == slam::StepStatus::kMatched) cpu_ms.push_back(cpu);
      if (step.status == slam::StepStatus::kFiltered) ++filtered;
      if (step.status == slam::StepStatus::kMatched || step.status == slam::StepStatus::kFiltered) {
        if (config.filter != "none") filter_us.push_back(step.filter_us);
      }
      char line[288];
      std::snprintf(line, sizeof(line), "%zu,%s,%s,%.4f,%.4f,%.4f,%.2f,%.4f,%d,%d,%.5f,%.5f,%.4f,", index,
                    geometry::format_stamp(record->scan.stamp_ns).c_str(), slam::to_string(step.status), cpu,
                    step.match_ms, step.update_ms, step.filter_us, wall_ms, step.points, step.evaluations, step.score,
                    step.prior_score, step.loop_ms);
      // The matcher's notes and every loop match's verdict too: timings.csv
      // is the run's log.
      std::string reason = step.reason;
      for (const std::string* more : {&step.note, step.loop_closed ? nullptr : &step.loop_match}) {
        if (more && !more->empty()) reason += (reason.empty() ? "" : "; ") + *more;
      }
      std::replace(reason.begin(), reason.end(), '"', '\'');
      timings << line << '"' << reason << "\"\n";
      ++index;
      const auto now = std::chrono::steady_clock::now();
      if (now - last_report > std::chrono::seconds(tty ? 1 : 15)) {
        last_report = now;
        std::fprintf(stderr, tty ? "\rflock_offline: %zu/%zu scans (%.0f%%), median %.3f ms/scan   "
                                 : "flock_offline: %zu/%zu scans (%.0f%%), median %.3f ms/scan\n",
                     index, reader.scan_messages(), 100.0 * index / std::max<std::size_t>(1, reader.scan_messages()),
                     percentile(cpu_ms, 0.5));
      }
    }
    if (tty) std::fprintf(stderr, "\n");
    const ros_bridge::BagReaderStats& read_stats = reader.stats();
    std::string refused = read_stats.refused.summary();
    if (read_stats.scans_without_odom > 0) {
      refused += (refused.empty() ? "" : "; ") + std::to_string(read_stats.scans_without_odom) +
                 " outside the odometry's time span";
    }
    if (trajectory.empty()) {
      throw std::runtime_error("no scan of the bag could be used" + (refused.empty() ? std::string() : ": " + refused));
    }
    if (!refused.empty()) std::fprintf(stderr, "flock_offline: scans skipped as read: %s\n", refused.c_str());

    // With the global layer, every pose as the last optimisation left it.
    const std::vector<slam::TimedPose> optimized = agent->optimized_trajectory();
    if (!optimized.empty()) {
      trajectory.clear();
      for (const slam::TimedPose& p : optimized) trajectory.push_back({p.stamp_ns, p.pose});
    }
    io::write_tum(out + "/trajectory.tum", trajectory);
    const slam::GlobalStats global = agent->global_stats();
    io::write_map_image(out + "/map.yaml", out + "/map.pgm", agent->occupancy_image());
    agent->save_map(out + "/map.tbm");
    // Every thread's CPU: the loop searches the worker ran are not in the steps'.
    total_cpu_ms += global.loop_cpu_ms - global.loop_scan_path_cpu_ms;
    const double median = percentile(cpu_ms, 0.5), p99 = percentile(cpu_ms, 0.99);
    const double mean = cpu_ms.empty() ? 0.0 : std::accumulate(cpu_ms.begin(), cpu_ms.end(), 0.0) / cpu_ms.size();
    nlohmann::ordered_json refused_json = nlohmann::ordered_json::object();
    for (const auto& [kind, count] : read_stats.refused.counts()) refused_json[kind] = count;
    const auto fixed = [](double value, int digits) {  // as many decimals as the figure has
      const double scale = std::pow(10.0, digits);
      return std::round(value * scale) / scale;
    };
    const nlohmann::ordered_json summary_json = {
        {"bag", bag_path},
        {"scans", index},
        {"scans_processed", trajectory.size()},
        {"scans_skipped", skipped},
        {"per_scan_ms_median", fixed(median, 4)},
        {"per_scan_ms_p99", fixed(p99, 4)},
        {"per_scan_ms_mean", fixed(mean, 4)},
        {"timing", "thread CPU time of match + map update per matched scan"},
        {"scans_dropped", filtered},
        {"filter", config.filter},
        {"filter_us_median", fixed(percentile(filter_us, 0.5), 2)},
        {"total_cpu_ms", fixed(total_cpu_ms, 1)},
        {"peak_rss_mb", fixed(peak_rss_mb(), 1)},
        {"map_bytes", agent->map_bytes()},
        {"cell_model", config.cell_model},
        {"cell_size_m", config.cell_size_m},
        {"loop_closure", global.enabled},
        {"submaps", global.submaps},
        {"loop_searches", global.searches},
        {"loop_closures", global.loop_closures},
        {"loop_anchors", global.loop_anchors},
        {"loop_closures_rejected", global.rejected_loop_closures},
        {"map_rerenders", global.rerenders},
        {"restarted_matches", global.restarted_matches},
        {"alternative_searches", global.alternative_searches},
        {"alternatives_taken", global.alternatives_taken},
        {"loop_cpu_ms", fixed(global.loop_cpu_ms, 1)},
        {"loop_scan_path_cpu_ms", fixed(global.loop_scan_path_cpu_ms, 1)},
        {"loop_wait_ms", fixed(global.loop_wait_ms, 1)},
        {"loop_background", config.loop_closure.background},
        {"rerender_cpu_ms", fixed(global.rerender_cpu_ms, 1)},
        {"global_layer_bytes", global.bytes},
        {"scans_refused", refused_json},
        {"scans_without_odometry", read_stats.scans_without_odom},
        {"perturb", perturb},
        {"seed", config.seed}};
    std::ofstream summary(out + "/summary.json");
    summary << summary_json.dump(2) << "\n";
    summary.close();
    timings.close();
    if (!summary || !timings) throw std::runtime_error("cannot write the results in '" + out + "'");
    staged.commit();
    if (config.filter != "none") std::printf("filter: %zu of %zu scans dropped\n", filtered, index);
    if (global.enabled) {
      std::printf("loop closure: %d submaps, %d loops closed (%d anchors, %d dropped), %d re-renders, %.0f ms "
                  "searching, %.0f ms re-rendering\n",
                  global.submaps, global.loop_closures, global.loop_anchors, global.rejected_loop_closures, global.rerenders,
                  global.loop_cpu_ms, global.rerender_cpu_ms);
    }
    std::printf("%zu scans (%zu skipped), median %.3f ms/scan (p99 %.3f), peak RSS %.1f MB -> %s/\n", index, skipped,
                median, p99, peak_rss_mb(), final_out.c_str());
    return 0;
  });
}
