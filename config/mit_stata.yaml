# The MIT Stata Center 2011 sequences as they come (docs/mit_stata.md): the
# PR2's base laser on /base_scan (1040 beams, ~20 Hz), odometry from tf
# odom_combined -> base_footprint (robot_pose_ekf). The bags also carry
# /tilt_scan, so the scan topic must be named. Used by
#   ./flock offline --bag 2011-01-19-07-49-38.bag --config config/mit_stata.yaml --out DIR
#   roslaunch flock_slam mit_stata.launch bag:=$PWD/2011-01-19-07-49-38.bag
# Unverified against a real bag here (none is available): check the frames
# with `rosbag info` and `tf_echo` first (docs/mit_stata.md).
input:
  scan_topic: /base_scan
  odom_source: tf
  odom_frame: odom_combined
  base_frame: base_footprint
cell_model: tbm          # tbm (Dempster-Shafer, §2.1) | bayes (running mean, thesis eq. 3.5)
cell_size_m: 0.05
use_odometry: true       # prior = last pose + odometry step; false: last pose
seed: 1                  # the Monte-Carlo matcher's random stream

filter: none             # none | correlation: drop redundant scans before matching [§3]
correlation_filter:      # used when filter: correlation (presets: config/filter_*.yaml)
  histogram: angle_mean  # range_count | range_median | angle_mean | angle_variance
  bins: 30
  window: 5              # k; 0 = automatic from the travel per scan, k = 27 / v^2 (v in cm)
  max_window: 30
  p_pair: 0.96           # drop only when every pair correlates at least this much
  p_common: 0.8          # ... and the product of the pairs at least this much
  max_consecutive_drops: 10
  max_travel_m: 0.0      # > 0: keep a scan once odometry moved this far since the last kept one
  max_turn_rad: 0.0      # > 0: the same once odometry turned this far (sum of |dtheta|)
  max_range_m: 0.0       # range bins up to this (0: the scan's range_max)
  corridor: true         # never drop a scan the corridor detector flags [§4.4]
  corridor_range_accuracy_m: 0.03   # the lidar's range error, for the alpha spacing
  corridor_threshold: 0.5
  corridor_max_width_m: 0.0   # > 0: also walls closer than this on opposite sides (2.5 in a 2 m corridor world)
  corridor_min_length_m: 3.0  # ... with this much open space along them

map_update:              # [§2.1] how one scan is added to the grid
  hit_probability: 0.95  # occupancy of a hit before the beam split
  hit_quality: 0.04      # observation masses (p*q, (1-p)*q, 1-q)
  free_probability: 0.01
  free_quality: 0.003
  beam_split: true       # hit occupancy scaled by b/(a+b) of the cell's chord
  min_hit_fraction: 0.5  # lower bound of b/(a+b)
  blur_m: 0.3            # weakening occupied blur in front of each hit
  blur_strength: 0.6     # the blur's peak as a share of the hit's occupancy
  no_return_free_m: 3.0  # beams with no return free space this far
  max_range_m: 0.0       # > 0: returns beyond are treated as no return
  free_once_per_scan: true  # a scan frees a cell once, however many of its beams cross it; false: once per beam, as the thesis (config/thesis_step.yaml)

scan_points:             # [§2.2] the points the matcher scores
  weighted: true         # favour points straight ahead, times sqrt(range)
  min_spacing_m: 0.0     # thin consecutive points closer than this
  max_range_m: 0.0       # > 0: ignore returns beyond
  merge_within_m: 0.05   # > 0: consecutive points this close become one (weighted centroid, summed weight); 0: every point, as the thesis

matcher:                 # [§2.3] Monte-Carlo scan matcher
  budget_evaluations: 400
  sigma_translation_m: 0.25   # spread of the first level, halved per level
  sigma_rotation_rad: 0.2
  failures_per_level: 60      # consecutive failures before halving
  levels: 6
  bilinear: true              # interpolate occupancy between cell centres
  prior_translation_weight: 1.0   # cost per m² of leaving the prior
  prior_rotation_weight: 1.0      # cost per rad²
  prior_translation_scale_m: 0.0  # odometry step at which that weight halves (0: constant)
  prior_rotation_scale_rad: 0.1   # ... turn at which the rotation weight halves
  prior_min_share: 0.1            # the scaled weights never drop below this share

min_valid_points: 10     # fewer valid returns: the scan is ignored (with a warning)
max_odom_jump_m: 2.0     # larger odometry steps between scans are ignored (warning)
max_odom_jump_rad: 1.5
min_update_travel_m: 0.0       # add a scan to the map only after this much motion
min_update_rotation_rad: 0.0
occupied_threshold: 0.65 # map.pgm: map_server's trinary thresholds
free_threshold: 0.196
