# The per-scan step at a little over half of the default's instructions
# (issue 18, docs/benchmarks.md "Speed": intel 3.28 M against 5.71 M, a
# 1040-beam scan 9.72 M against 24.77 M): flock offline --config
# config/fast.yaml, or a node's ~config_file. Every other key keeps its
# default (config/slam.yaml). Opt-in, not the default (docs/benchmarks.md,
# "Speed", seventh step): over 30 seeds its mean is lower on all four
# Freiburg logs and it fails as many runs at half rate (27 of 80 each; the
# 3 % on fr079 and aces 2's backward part at ten and five seeds were the
# draw), but a robot starting from standstill keeps its first half second's
# lag behind odometry more often with it (sim_two robot2 0.13 m, sim_three
# robot3 0.13 m for good; the thesis's step lags too and mostly jumps back),
# which the flock tests of sim_three's first meeting see.
matcher:
  refine_iterations: 30  # below one cell of spread, Newton steps on the objective instead of samples
scan_points:
  merge_within_m: 0.05   # consecutive points this close become one (weighted centroid, summed weight)
map_update:
  free_once_per_scan: true  # a scan frees a cell once, however many of its beams cross it
