#!/bin/bash
# Single-agent SLAM on the four Freiburg logs: TBM and Bayes cells, several
# seeds. Prints a markdown table of the relations metric, per-scan CPU time
# and peak RSS; JSON and trajectories land in out/bench/slam/.
#   scripts/bench_slam.sh [SEEDS] [MODELS]    (default "1 2 3 4 5" "tbm bayes")
set -euo pipefail
cd "$(dirname "$0")/.."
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
/usr/bin/python3 - "$out" "$models" "$seeds" <<'PY'
import json, os, sys
import numpy as np
out, models, seeds = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
print("| cell | log | seeds | translational error [m], mean over seeds ± std across seeds | rotational error [deg] | per-scan CPU median [ms] | peak RSS [MB] |")
print("|---|---|---|---|---|---|---|")
for model in models:
    for log in ["aces", "intel", "fr079", "mit-csail"]:
        t, r, ms, rss = [], [], [], []
        for seed in seeds:
            d = os.path.join(out, model, log, "seed" + seed)
            if not os.path.exists(d + "/relations.json"):
                continue
            rel = json.load(open(d + "/relations.json"))
            s = json.load(open(d + "/summary.json"))
            t.append(rel["trans_m"]["mean"]); r.append(rel["rot_deg"]["mean"])
            ms.append(s["per_scan_ms_median"]); rss.append(s["peak_rss_mb"])
        if t:
            print("| %s | %s | %d | %.3f ± %.3f | %.2f ± %.2f | %.2f | %.0f |" % (
                model, log, len(t), np.mean(t), np.std(t), np.mean(r), np.std(r), np.median(ms), max(rss)))
PY
