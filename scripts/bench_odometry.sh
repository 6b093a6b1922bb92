#!/bin/bash
# Odometry-only baseline (dead reckoning), the first page of
# docs/benchmarks.md: the Freiburg relations metric on the four logs (when
# ../shared/datasets is there, or $FLOCK_DATASETS) and ATE on the shipped
# simulated bags. JSON reports land in out/bench/odometry/.
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"  # flock_slam_tools
out=out/bench/odometry
mkdir -p "$out"
datasets=${FLOCK_DATASETS:-../shared/datasets}

echo "| log | relations | translational error [m] | rotational error [deg] |"
echo "|---|---|---|---|"
for log in aces intel mit-csail fr079; do
  bag="$datasets/freiburg/$log.sort.bag"
  if [[ ! -f "$bag" ]]; then
    echo "| $log | (skipped: $bag not found) | | |"
    continue
  fi
  ./flock odom --bag "$bag" --out "$out/$log.tum" >/dev/null 2>&1
  ./flock eval relations --relations "$datasets/freiburg/$log.relations" --est "$out/$log.tum" \
    --label "$log" --json "$out/$log.relations.json" --plots "$out/$log" >/dev/null
  /usr/bin/python3 -m flock_slam_tools.bench_tables odometry_relations "$out/$log.relations.json"
done

echo
echo "| bag | robot | scans | path [m] | ATE RMSE [m] (SE(2)-aligned) | RPE over 1 s [m / deg] |"
echo "|---|---|---|---|---|---|"
for bag in bags/sim_single.bag bags/sim_two.bag bags/sim_three.bag; do
  name=$(basename "$bag" .bag)
  for gt in bags/"$name".*.gt.tum; do
    robot=$(basename "$gt" .gt.tum)
    robot=${robot#"$name".}
    ./flock odom --bag "$bag" --scan-topic "/$robot/scan" --out "$out/$name.$robot.tum" >/dev/null 2>&1
    ./flock eval ate --gt "$gt" --est "$out/$name.$robot.tum" --label "$name/$robot" \
      --json "$out/$name.$robot.ate.json" >/dev/null
    /usr/bin/python3 -m flock_slam_tools.bench_tables odometry_ate "$out/$name.$robot.ate.json" "$name" "$robot"
  done
done
