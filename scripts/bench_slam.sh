#!/bin/bash
# Single-agent SLAM on the four Freiburg logs: TBM and Bayes cells, several
# seeds. Prints a markdown table of the relations metric, per-scan CPU time
# and peak RSS; JSON and trajectories land in out/bench/slam/.
#   scripts/bench_slam.sh [SEEDS] [MODELS]    (default "1 2 3 4 5" "tbm bayes")
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"  # flock_slam_tools
seeds=${1:-1 2 3 4 5}
models=${2:-tbm bayes}
datasets=${FLOCK_DATASETS:-../shared/datasets}
out=out/bench/slam
mkdir -p "$out"
for model in $models; do
  printf 'cell_model: %s\n' "$model" > "$out/$model.yaml"
  for log in aces intel fr079 mit-csail; do
    bag="$datasets/freiburg/$log.sort.bag"
    [[ -f "$bag" ]] || { echo "skipped $log: $bag not found" >&2; continue; }
    for seed in $seeds; do
      run="$out/$model/$log/seed$seed"
      mkdir -p "$run"
      echo "bench_slam: $model $log seed $seed" >&2
      ./flock offline --bag "$bag" --out "$run" --config "$out/$model.yaml" --seed "$seed" >/dev/null 2>"$run.log" || true
      ./flock eval relations --relations "$datasets/freiburg/$log.relations" --est "$run/trajectory.tum" \
        --json "$run/relations.json" >/dev/null
    done
  done
done
/usr/bin/python3 -m flock_slam_tools.bench_tables slam "$out" "$models" "$seeds"
