# Single-agent SLAM: flock_slam_node's ~config_file, flock offline --config.
# Every key with its default: deleting a line keeps the same behaviour.
# Units are in the names; method.md sections in brackets.

input:                   # how flock offline reads a bag ("": found from the bag; the command line wins)
  scan_topic: ""         # the bag's only sensor_msgs/LaserScan topic
  odom_source: auto      # auto | tf | odom_topic | none
  odom_topic: ""         # the bag's only nav_msgs/Odometry topic
  odom_frame: ""         # base_frame's parent in /tf
  base_frame: ""         # the laser frame's static parent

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
  travel_smoothing: 0.1  # window 0: each scan's travel enters the moving average with this weight
  max_beams: 256         # a scan of more beams is read every floor(n/256)-th beam (histogram, corridor signs); 0: all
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
  ahead_cos: 0.9         # |cos(beam angle)| above this: straight ahead, angular weight ahead_weight
  ahead_weight: 3.0
  near_ahead_cos: 0.8    # above this: near_ahead_weight; else |sin| + |cos|
  near_ahead_weight: 2.0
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
  far_restarts: 3                 # > 0: a match this far from the prior is searched again this many times (best kept)
  far_translation_m: 0.3
  far_rotation_rad: 0.15
  refine_iterations: 30           # > 0: below one cell of spread, at most this many Newton steps instead of samples; 0: samples to the budget, as the thesis

odometry_gate:           # a match further from odometry's prior than both allow is disputed: the next scan is also matched from odometry's pose for it
  enabled: true
  translation_per_m: 0.1     # odometry's translation error per metre of the step
  translation_per_rad: 0.05  # ... per radian turned (m/rad)
  rotation_per_rad: 0.3      # its heading error per radian turned
  rotation_per_m: 0.05       # ... per metre driven (rad/m)
  scan_sigma_m: 0.05         # the match's own uncertainty
  scan_sigma_rad: 0.05       # ... (heading: odometry stamped a little off in a turn errs this much on the Freiburg logs)
  sigmas: 3.0                # allowed: this many times both
  constant_velocity: true    # also search from the motion kept until now when odometry's step disputes it

young_map:               # until the robot has left its first scans' blur, odometry is the better witness of where it went
  travel_m: 0.3                 # > 0: until a map scan was this far from the map's first pose (and odometry is there) ...
  prior_translation_weight: 20.0  # ... the prior's translation weight is at least this (per m²); a resumed map is not young

loop_closure:            # the global layer (docs/loop_closure.md): submaps, loop search, pose graph
  enabled: true
  submap_scans: 40       # map scans per submap, a node of the pose graph
  search_every_scans: 10 # a loop search every this many map scans
  query_scans: 15        # the query: the last this many map scans' points, in the current scan's frame ...
  query_spacing_m: 0.15  # ... one per square of this size ...
  query_max_range_m: 15.0  # ... up to this range (0: all)
  min_travel_m: 8.0      # a submap is searched once the robot drove this far since it
  near_m: 3.0            # ... and is this close to the circle holding its poses
  max_candidates: 2      # submaps searched per search, nearest first
  window_m: 0.3          # search window +- around the local estimate: this ...
  window_per_m: 0.02     # ... plus this per metre driven between the submap and the robot, along the graph (the local SLAM's drift) ...
  window_max_m: 2.5      # ... at most this
  window_rad: 0.05       # the same for the heading
  window_rad_per_m: 0.001
  window_max_rad: 0.2
  min_score: 0.40        # a match scores at least this (weighted mean occupancy, nearest cell) ...
  max_ambiguity: 0.85    # ... and no pose apart from it this share of that or more
  runner_up_distance_m: 0.4   # "apart": this far ...
  runner_up_rotation_rad: 0.1 # ... or turned this much
  spread_cells: 10       # how well a match is fixed: the spread of the poses within this many cells (steps) ...
  spread_share: 0.95     # ... scoring at least this share of it, plus loop_sigma_* as a floor
  agree_chi2: 9.0        # a match this close to the local estimate, in those sigmas, is kept as an anchor: nothing moves
  confirmations: 2       # a match that moves the robot waits for this many matches putting it at the same place ...
  confirm_m: 0.1         # ... within this ...
  confirm_rad: 0.02      # ... and this ...
  confirm_within_searches: 6  # ... found within this many searches of the first
  sequential_sigma_m: 0.01        # the local SLAM between consecutive submaps: sigma = base + per metre driven
  sequential_sigma_per_m: 0.005
  sequential_sigma_rad: 0.002
  sequential_sigma_rad_per_m: 0.001
  loop_sigma_m: 0.03     # a loop match's own noise (measured: 1.4 cm mean error on the simulated office)
  loop_sigma_rad: 0.005
  max_loop_chi2: 25.0    # after optimising, a loop edge still this far off (chi2, 3 dof) is dropped
  rerender_m: 0.02       # the grid is rendered again from the stored scans when one moved this far
  cached_submap_grids: 2 # submap grids kept for searching
  submap_range_m: 15.0   # a searched submap's grid holds returns up to this range
  background: true       # searches run on a worker thread, off the scan path ...
  apply_after_scans: 1   # ... and are acted on this many map scans after they start (waiting if not done): same result on any machine (docs/loop_closure.md: why 1)

min_valid_points: 10     # fewer valid returns: the scan is ignored (with a warning)
max_odom_jump_m: 2.0     # larger odometry steps between scans are ignored (warning)
max_odom_jump_rad: 1.5
min_update_travel_m: 0.0       # add a scan to the map only after this much motion
min_update_rotation_rad: 0.0
occupied_threshold: 0.65 # map.pgm: map_server's trinary thresholds
free_threshold: 0.196
