"""The Markdown tables of the benchmarks (make bench, scripts/bench_*), each
from the JSON the runs wrote. One function per table; as a command:

  python3 -m flock_slam_tools.bench_tables TABLE ARG...

with TABLE one of filter, filter_freiburg, odometry_relations, odometry_ate,
slam, flock_sim, demo (their arguments: the functions' below)."""
import json
import math
import os
import sys

import numpy as np
import yaml

from flock_slam_tools import maps

LOGS = ["aces", "intel", "fr079", "mit-csail"]


def load(path):
    with open(path) as f:
        return json.load(f)


def spread(values):
    """The sample standard deviation (0 for one value)."""
    return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def filter_table(root="out/bench/filter"):
    lines = ["| config | scans | dropped by the filter | ATE RMSE [m] | total CPU [s] | per-scan CPU median [ms] |",
             "|---|---|---|---|---|---|"]
    for cfg in ["slam", "filter_fast"]:
        s = load("%s/%s/summary.json" % (root, cfg))
        a = load("%s/%s.ate.json" % (root, cfg))
        lines.append("| config/%s.yaml | %d | %d | %.4f | %.1f | %.2f |" % (
            cfg, s["scans"], s["scans_dropped"], a["ate_m"]["rmse"], s["total_cpu_ms"] / 1e3, s["per_scan_ms_median"]))
    return lines


def filter_freiburg_table(seeds, plain_root="out/bench/slam/tbm", filtered_root="out/bench/filter_freiburg"):
    lines = ["| log | seeds | unfiltered: translational error [m] | filtered | filtered / unfiltered | scans dropped | "
             "total CPU filtered / unfiltered |", "|---|---|---|---|---|---|---|"]
    for log in LOGS:
        plain, filt, dropped, cpu = [], [], [], []
        for seed in seeds:
            a, b = "%s/%s/seed%s" % (plain_root, log, seed), "%s/%s/seed%s" % (filtered_root, log, seed)
            if not (os.path.exists(a + "/relations.json") and os.path.exists(b + "/relations.json")):
                continue
            plain.append(load(a + "/relations.json")["trans_m"]["mean"])
            filt.append(load(b + "/relations.json")["trans_m"]["mean"])
            sa, sb = load(a + "/summary.json"), load(b + "/summary.json")
            dropped.append(sb["scans_dropped"] / sb["scans"])
            cpu.append(sb["total_cpu_ms"] / sa["total_cpu_ms"])
        if plain:
            lines.append("| %s | %d | %.3f ± %.3f | %.3f ± %.3f | %.2f | %.1f %% | %.2f |" % (
                log, len(plain), np.mean(plain), np.std(plain), np.mean(filt), np.std(filt),
                np.mean(filt) / np.mean(plain), 100 * np.mean(dropped), np.mean(cpu)))
        else:
            lines.append("| %s | 0 | (run the slam step with the same seeds first) | | | | |" % log)
    return lines


def odometry_relations_row(path):
    r = load(path)
    return ["| %s | %d (%d unmatched) | %.3f ± %.3f | %.2f ± %.2f |" % (
        r["label"], r["relations"], r["unmatched"], r["trans_m"]["mean"], r["trans_m"]["std"],
        r["rot_deg"]["mean"], r["rot_deg"]["std"])]


def odometry_ate_row(path, bag, robot):
    r = load(path)
    return ["| %s | %s | %d | %.1f | %.3f | %.4f / %.3f |" % (
        bag, robot, r["poses"], r["length_m"], r["ate_m"]["rmse"], r["rpe"]["trans_m"]["rmse"], r["rpe"]["rot_deg"]["rmse"])]


def slam_table(out, models, seeds):
    lines = ["| cell | log | seeds | translational error [m], mean over seeds ± std across seeds | rotational error [deg] "
             "| per-scan CPU median [ms] | peak RSS [MB] |", "|---|---|---|---|---|---|---|"]
    for model in models:
        for log in LOGS:
            t, r, ms, rss = [], [], [], []
            for seed in seeds:
                d = os.path.join(out, model, log, "seed" + seed)
                if not os.path.exists(d + "/relations.json"):
                    continue
                rel, s = load(d + "/relations.json"), load(d + "/summary.json")
                t.append(rel["trans_m"]["mean"])
                r.append(rel["rot_deg"]["mean"])
                ms.append(s["per_scan_ms_median"])
                rss.append(s["peak_rss_mb"])
            if t:
                lines.append("| %s | %s | %d | %.3f ± %.3f | %.2f ± %.2f | %.2f | %.0f |" % (
                    model, log, len(t), np.mean(t), np.std(t), np.mean(r), np.std(r), np.median(ms), max(rss)))
    return lines


def first_pose_in_world(gt_tum, est_tum):
    """The ground-truth pose (x, y, yaw) at the estimate's first stamp: where its map frame is in the world."""
    gt = np.loadtxt(gt_tum)
    first = np.loadtxt(est_tum)[0, 0]
    g = gt[np.argmin(abs(gt[:, 0] - first))]
    return g[1], g[2], 2 * math.atan2(g[6], g[7])


def relation_error(truth, found):
    """How far the pose `found` (x, y, yaw) is from `truth`: (metres, radians) of truth^-1 * found."""
    dx, dy = found[0] - truth[0], found[1] - truth[1]
    c, s = math.cos(truth[2]), math.sin(truth[2])
    turn = (found[2] - truth[2] + math.pi) % (2 * math.pi) - math.pi
    return math.hypot(c * dx + s * dy, -s * dx + c * dy), abs(turn)


def between(a, b):
    """a^-1 * b, poses (x, y, yaw)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    c, s = math.cos(a[2]), math.sin(a[2])
    return c * dx + s * dy, -s * dx + c * dy, b[2] - a[2]


def merge_errors(reports, frames):
    """Each accepted merge's relation (the peer's map frame in the computing agent's) against the truth, from
    `frames` (robot -> its map frame in the world): the translation errors, in m."""
    errors = []
    for r in reports:
        if not r["accepted"]:
            continue
        me = r["computed_by"]
        peer = r["agent_b"] if r["agent_a"] == me else r["agent_a"]
        errors.append(relation_error(between(frames[me], frames[peer]), r["relative_pose"])[0])
    return errors


def flock_sim_table(out, seeds, singles, sims=("sim_two", "sim_three"), bags="bags"):
    lines = ["| bag | robot | single-agent ATE [m] | after merging [m] | merges accepted | merged map agrees with world "
             "| merges' relation error, worst [m] |",
             "|---|---|---|---|---|---|---|"]
    for sim in sims:
        scenario = yaml.safe_load(open("%s/%s.flock.yaml" % (bags, sim)))
        robots = [a["name"] for a in scenario["agents"]]
        world = yaml.safe_load(open("%s/scenarios/%s.yaml" % (bags, sim)))["world"]
        world_yaml = os.path.normpath(os.path.join(bags, "scenarios", world))
        accepted, agree, worst = [], [], []
        rows = {r: ([], []) for r in robots}
        for seed in seeds:
            run = os.path.join(out, sim, "seed" + seed)
            reports = load(os.path.join(run, "flock", "merge_reports.json"))
            accepted.append("%d/%d" % (sum(r["accepted"] for r in reports), len(reports)))
            for r in robots:
                rows[r][0].append(load(os.path.join(singles, sim, "seed" + seed, "single_" + r, "ate.json"))["ate_m"]["rmse"])
                rows[r][1].append(load(os.path.join(run, "flock", r, "ate.json"))["ate_m"]["rmse"])
            # Each robot's map frame in the world: its first ground-truth pose.
            frames = {r: first_pose_in_world("%s/%s.%s.gt.tum" % (bags, sim, r),
                                             os.path.join(run, "flock", r, "trajectory.tum")) for r in robots}
            agree.append(maps.agreement(os.path.join(run, "flock", "merged", "map.yaml"), world_yaml, frames[robots[0]]))
            worst.append(max(merge_errors(reports, frames), default=float("nan")))
        for i, r in enumerate(robots):
            s, f = np.array(rows[r][0]), np.array(rows[r][1])
            lines.append("| %s | %s | %.4f ± %.4f | %.4f ± %.4f | %s | %s | %s |" % (
                sim, r, s.mean(), spread(s), f.mean(), spread(f), " ".join(accepted) if i == 0 else "",
                "%.3f ± %.3f" % (np.mean(agree), spread(agree)) if i == 0 else "",
                " ".join("%.2f" % w for w in worst) if i == 0 else ""))
    return lines


def demo_summary(out):
    odom, slam = load(out + "/odometry_ate.json"), load(out + "/slam_ate.json")
    summary = load(out + "/slam/summary.json")
    return ["== summary (SE(2)-aligned ATE against ground truth)",
            "  odometry  ATE RMSE %.3f m" % odom["ate_m"]["rmse"],
            "  SLAM      ATE RMSE %.3f m, %.2f ms/scan median CPU (p99 %.2f), peak RSS %.0f MB" % (
                slam["ate_m"]["rmse"], summary["per_scan_ms_median"], summary["per_scan_ms_p99"], summary["peak_rss_mb"])]


TABLES = {
    "filter": lambda args: filter_table(*args),
    "filter_freiburg": lambda args: filter_freiburg_table(args[0].split(), *args[1:]),
    "odometry_relations": lambda args: odometry_relations_row(*args),
    "odometry_ate": lambda args: odometry_ate_row(*args),
    "slam": lambda args: slam_table(args[0], args[1].split(), args[2].split()),
    "flock_sim": lambda args: flock_sim_table(args[0], args[1].split(), args[2]),
    "demo": lambda args: demo_summary(*args),
}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in TABLES:
        print(__doc__, file=sys.stderr)
        return 2
    print("\n".join(TABLES[argv[0]](argv[1:])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
