# The per-scan step at about 40 % of its default instructions (issue 18,
# docs/benchmarks.md "Speed"): flock offline --config config/fast.yaml, or a
# node's ~config_file. Every other key keeps its default (config/slam.yaml).
# Opt-in, not the default: on the Freiburg logs it keeps the relations error
# (seeds 1-5, table there), but in the simulated office the local SLAM it
# gives leaves the loop-closure tests' loops mostly closed already, and on two
# of twelve drifted laps a loop correction made the second lap worse: not yet
# understood, so the default stays the thesis's search and update.
matcher:
  refine_iterations: 30  # below one cell of spread, Newton steps on the objective instead of samples
scan_points:
  merge_within_m: 0.05   # consecutive points this close become one (weighted centroid, summed weight)
map_update:
  free_once_per_scan: true  # a scan frees a cell once, however many of its beams cross it
