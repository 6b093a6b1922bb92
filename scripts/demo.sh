#!/bin/bash
# The main job on the shipped data: the simulated single-robot bag (1040-beam
# 270° lidar at 40 Hz) through odometry dead reckoning, evaluated against the
# simulator's ground truth. Results in out/demo/.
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

echo "demo results are in $(pwd)/$out/ (odometry.tum, odometry_ate.json, odometry/*.png)"
