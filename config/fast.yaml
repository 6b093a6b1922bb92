# The per-scan step at a little over half of the default's instructions
# (issue 18, docs/benchmarks.md "Speed": intel 3.28 M against 5.74 M, a
# 1040-beam scan 9.72 M against 24.77 M): flock offline --config
# config/fast.yaml, or a node's ~config_file. Every other key keeps its
# default (config/slam.yaml). Opt-in, not the default: on intel, fr079 and
# mit-csail it keeps the relations error, but on aces the Newton steps cost
# accuracy (seeds 1-10: 0.060 m mean and one seed failing, against 0.052 m;
# the other two changes alone do not), and in the simulated office two of
# twelve drifted laps ended worse after a loop correction: not yet
# understood, so the default stays the thesis's search and update.
matcher:
  refine_iterations: 30  # below one cell of spread, Newton steps on the objective instead of samples
scan_points:
  merge_within_m: 0.05   # consecutive points this close become one (weighted centroid, summed weight)
map_update:
  free_once_per_scan: true  # a scan frees a cell once, however many of its beams cross it
