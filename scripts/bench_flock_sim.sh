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
      -e "s#bag: #bag: $root/bags/#" -e "s#^rendezvous_file: #rendezvous_file: $root/bags/#" bags/$sim.flock.yaml > "$scenario"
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
/usr/bin/python3 - "$out" "$seeds" "$singles" <<'PY'
import json, os, sys, math
import numpy as np
import yaml
out, seeds, singles = sys.argv[1], sys.argv[2].split(), sys.argv[3]

def read_pgm(path):
    data = open(path, "rb").read()
    fields, i = [], 0
    while len(fields) < 4:
        while data[i:i + 1].isspace():
            i += 1
        if data[i:i + 1] == b"#":
            while data[i:i + 1] != b"\n":
                i += 1
            continue
        j = i
        while not data[j:j + 1].isspace():
            j += 1
        fields.append(data[i:j])
        i = j
    w, h = int(fields[1]), int(fields[2])
    return np.frombuffer(data[i + 1:i + 1 + w * h], dtype=np.uint8).reshape(h, w)

def load_map(yaml_path):
    meta = yaml.safe_load(open(yaml_path))
    return read_pgm(os.path.join(os.path.dirname(yaml_path), meta["image"])), meta

def agreement(map_yaml, world_yaml, map_in_world):
    """Share of the map's known cells that agree with the world: a wall cell
    within 0.1 m of a world wall, a free cell not on a world wall."""
    m, meta = load_map(map_yaml)
    w, wmeta = load_map(world_yaml)
    walls = w < 128
    # Dilate the world's walls by 2 pixels (0.1 m).
    d = walls.copy()
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            d |= np.roll(np.roll(walls, dy, 0), dx, 1)
    h, wd = m.shape
    rows, cols = np.nonzero(m != 205)
    x = meta["origin"][0] + (cols + 0.5) * meta["resolution"]
    y = meta["origin"][1] + (h - 1 - rows + 0.5) * meta["resolution"]
    c, s = math.cos(map_in_world[2]), math.sin(map_in_world[2])
    wx = map_in_world[0] + c * x - s * y
    wy = map_in_world[1] + s * x + c * y
    res = wmeta["resolution"]
    wc = np.floor((wx - wmeta["origin"][0]) / res).astype(int)
    wr = w.shape[0] - 1 - np.floor((wy - wmeta["origin"][1]) / res).astype(int)
    inside = (wc >= 0) & (wr >= 0) & (wc < w.shape[1]) & (wr < w.shape[0])
    occupied = m[rows, cols] == 0
    ok = np.zeros(len(rows), dtype=bool)
    ok[inside & occupied] = d[wr[inside & occupied], wc[inside & occupied]]
    ok[inside & ~occupied] = ~walls[wr[inside & ~occupied], wc[inside & ~occupied]]
    return float(ok.mean()) if len(ok) else 0.0

print("| bag | robot | single-agent ATE [m] | after merging [m] | merges accepted | merged map agrees with world |")
print("|---|---|---|---|---|---|")
for sim in ["sim_two", "sim_three"]:
    scenario = yaml.safe_load(open("bags/%s.flock.yaml" % sim))
    robots = [a["name"] for a in scenario["agents"]]
    world_yaml = os.path.normpath(os.path.join("bags/scenarios", yaml.safe_load(open("bags/scenarios/%s.yaml" % sim))["world"]))
    accepted, agree = [], []
    rows = {r: ([], []) for r in robots}
    for seed in seeds:
        run = os.path.join(out, sim, "seed" + seed)
        reports = json.load(open(os.path.join(run, "flock", "merge_reports.json")))
        accepted.append("%d/%d" % (sum(r["accepted"] for r in reports), len(reports)))
        for r in robots:
            rows[r][0].append(json.load(open(os.path.join(singles, sim, "seed" + seed, "single_" + r, "ate.json")))["ate_m"]["rmse"])
            rows[r][1].append(json.load(open(os.path.join(run, "flock", r, "ate.json")))["ate_m"]["rmse"])
        # robot1's map frame in the world: its first ground-truth pose.
        gt = np.loadtxt("bags/%s.%s.gt.tum" % (sim, robots[0]))
        first = np.loadtxt(os.path.join(run, "flock", robots[0], "trajectory.tum"))[0, 0]
        g = gt[np.argmin(abs(gt[:, 0] - first))]
        agree.append(agreement(os.path.join(run, "flock", "merged", "map.yaml"), world_yaml,
                               (g[1], g[2], 2 * math.atan2(g[6], g[7]))))
    for i, r in enumerate(robots):
        s, f = np.array(rows[r][0]), np.array(rows[r][1])
        print("| %s | %s | %.4f ± %.4f | %.4f ± %.4f | %s | %s |" % (
            sim, r, s.mean(), s.std(ddof=1) if len(s) > 1 else 0, f.mean(), f.std(ddof=1) if len(f) > 1 else 0,
            " ".join(accepted) if i == 0 else "", ("%.3f ± %.3f" % (np.mean(agree), np.std(agree, ddof=1) if len(agree) > 1 else 0)) if i == 0 else ""))
PY
