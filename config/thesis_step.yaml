# The thesis's per-scan step (method.md §2), the default until issue 18's
# eighth step (docs/benchmarks.md, "Speed"): every beam frees the cells it
# crosses, every return is a point, the sampled search runs to its budget,
# and the map's first scans weigh as much as any. flock offline --config
# config/thesis_step.yaml, or a node's ~config_file. Every other key keeps
# its default (config/slam.yaml). About twice the default's instructions
# per scan (intel 5.71 M against 3.24 M).
matcher:
  refine_iterations: 0     # samples to the budget
scan_points:
  merge_within_m: 0.0      # every return a point
map_update:
  free_once_per_scan: false  # a free observation per beam
young_map:
  travel_m: 0.0            # the prior's weight as the matcher's from the first scan
