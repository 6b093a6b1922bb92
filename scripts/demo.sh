#!/bin/bash
# The main job on the shipped data: the simulated single-robot bag (1040-beam
# 270° lidar at 40 Hz) through odometry dead reckoning and through the
# single-agent SLAM, both evaluated against the simulator's ground truth.
# Results in out/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
out=out/demo
rm -rf "$out"
mkdir -p "$out"
bag=bags/sim_single.bag
gt=bags/sim_single.robot1.gt.tum

echo "== odometry (dead reckoning) on $bag"
./flock odom --bag "$bag" --out "$out/odometry.tum"
./flock eval ate --gt "$gt" --est "$out/odometry.tum" --label odometry \
  --json "$out/odometry_ate.json" --plots "$out/odometry"

echo "== single-agent SLAM (TBM grid + Monte-Carlo matcher) on $bag"
./flock offline --bag "$bag" --out "$out/slam" --config config/slam.yaml
./flock eval ate --gt "$gt" --est "$out/slam/trajectory.tum" --label slam \
  --json "$out/slam_ate.json" --plots "$out/slam/plots"

/usr/bin/python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
odom = json.load(open(out + "/odometry_ate.json"))
slam = json.load(open(out + "/slam_ate.json"))
summary = json.load(open(out + "/slam/summary.json"))
print("== summary (SE(2)-aligned ATE against ground truth)")
print("  odometry  ATE RMSE %.3f m" % odom["ate_m"]["rmse"])
print("  SLAM      ATE RMSE %.3f m, %.2f ms/scan median CPU (p99 %.2f), peak RSS %.0f MB" % (
    slam["ate_m"]["rmse"], summary["per_scan_ms_median"], summary["per_scan_ms_p99"], summary["peak_rss_mb"]))
PY
echo "demo results are in $(pwd)/$out/ (odometry*, slam/ with trajectory.tum, map.yaml/pgm, map.tbm, timings.csv, summary.json)"
