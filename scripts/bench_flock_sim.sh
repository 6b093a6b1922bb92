#!/bin/bash
# The flock on the simulated multi-robot bags (docs/benchmarks.md): for each
# seed, the flock run (flock offline --scenario bags/sim_*.flock.yaml) and
# each robot alone with the same seed; ATE against ground truth for both,
# and the share of the merged map's known cells that agree with the world.
#   scripts/bench_flock_sim.sh [SEEDS]      (default "1 2 3 4 5")
# FLOCK_CONFIG=config/other.yaml runs the flock with another flock config,
# into out/bench/flock_sim_<its name>; the single-agent runs (which do not
# depend on it) are kept in out/bench/flock_sim and reused.
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"  # flock_slam_tools
root=$PWD
seeds=${1:-1 2 3 4 5}
singles=out/bench/flock_sim
out=$singles
[[ -n ${FLOCK_CONFIG:-} ]] && out=out/bench/flock_sim_$(basename "$FLOCK_CONFIG" .yaml)
mkdir -p "$out"
for sim in sim_two sim_three; do
  robots=$(sed -n 's/^ *- {name: \([a-z0-9]*\),.*/\1/p' bags/$sim.flock.yaml)
  scenario=bags/$sim.flock.yaml
  if [[ -n ${FLOCK_CONFIG:-} ]]; then
    scenario=$out/$sim.flock.yaml
    sed -e "s#^flock_config: .*#flock_config: $(readlink -f "$FLOCK_CONFIG")#" -e "s#^slam_config: \.\./#slam_config: $root/#" \
      -e "s#bag: #bag: $root/bags/#" -e "s#ground_truth: #ground_truth: $root/bags/#" \
      -e "s#^rendezvous_file: #rendezvous_file: $root/bags/#" bags/$sim.flock.yaml > "$scenario"
  fi
  for seed in $seeds; do
    run="$out/$sim/seed$seed"
    single_run="$singles/$sim/seed$seed"
    mkdir -p "$run" "$single_run"
    echo "bench_flock_sim: $sim seed $seed" >&2
    ./flock offline --scenario "$scenario" --out "$run/flock" --seed "$seed" > "$run/flock.log" 2>&1
    k=0
    for robot in $robots; do
      if [[ ! -f $single_run/single_$robot/ate.json ]]; then
        ./flock offline --bag bags/$sim.bag --scan-topic /$robot/scan --out "$single_run/single_$robot" \
          --seed $((seed + k)) > "$single_run/single_$robot.log" 2>&1
        ./flock eval ate --gt bags/$sim.$robot.gt.tum --est "$single_run/single_$robot/trajectory.tum" \
          --json "$single_run/single_$robot/ate.json" > /dev/null
      fi
      ./flock eval ate --gt bags/$sim.$robot.gt.tum --est "$run/flock/$robot/trajectory.tum" \
        --json "$run/flock/$robot/ate.json" > /dev/null
      k=$((k + 1))
    done
  done
done
/usr/bin/python3 -m flock_slam_tools.bench_tables flock_sim "$out" "$seeds" "$singles"
