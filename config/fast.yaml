# The per-scan step at a little over half of the default's instructions
# (issue 18, docs/benchmarks.md "Speed": intel 3.28 M against 5.71 M, a
# 1040-beam scan 9.72 M against 24.77 M): flock offline --config
# config/fast.yaml, or a node's ~config_file. Every other key keeps its
# default (config/slam.yaml). Opt-in, not the default: seeds 1-10 it is
# better on aces, intel and mit-csail and 3 % worse on fr079 (the free-once
# update), and in the thesis's experiments aces 2's backward part is worse
# with it (0.092 m against 0.053), and after a merge its agents sit further
# above their own parts alone when they tracked the composed map (intel 2 forward 1.17 x, the default then
# 1.08 x; since issue 19's eighth step the flock's agents track their own map and both are 1.000;
# docs/benchmarks.md, issue 19's seventh step).
matcher:
  refine_iterations: 30  # below one cell of spread, Newton steps on the objective instead of samples
scan_points:
  merge_within_m: 0.05   # consecutive points this close become one (weighted centroid, summed weight)
map_update:
  free_once_per_scan: true  # a scan frees a cell once, however many of its beams cross it
