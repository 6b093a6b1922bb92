#!/bin/bash
# The main job on the shipped data: the simulated single-robot bag (1040-beam
# 270° lidar at 40 Hz) through odometry dead reckoning and through the
# single-agent SLAM, both evaluated against the simulator's ground truth.
# Results in out/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"  # flock_slam_tools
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

/usr/bin/python3 -m flock_slam_tools.bench_tables demo "$out"
echo "demo results are in $(pwd)/$out/ (odometry*, slam/ with trajectory.tum, map.yaml/pgm, map.tbm, timings.csv, summary.json)"
