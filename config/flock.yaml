# The flock (method.md §4): relative pose at a rendezvous, conflict
# detection, merging, and the rendezvous protocol's timings. Every key with
# its default: deleting a line keeps the same behaviour. Used by flock
# offline --scenario and by flock_slam_node's MultiAgentHandler
# (~flock_config): both run the same protocol (src/flock/exchange.cpp).

relative_pose:                # branch and bound over the whole window, then a fine search
  window_translation_m: 5.0   # ± around this agent's pose (the two are near each other)
  window_rotation_rad: 3.141592653589793   # any heading
  coarsen: 3                  # the global search runs on cells this many map cells a side
  levels: 5                   # its pyramid: the coarsest node covers 2^levels of those
  search_point_spacing_m: 0.15 # query points thinned to this for the global search
  search_max_range_m: 15.0    # and cut at this range (sets the angular step)
  refine_window_m: 0.3        # the fine search around the global result, at full resolution
  refine_window_rad: 0.05
  refine_point_spacing_m: 0.05
  polish_evaluations: 300     # then Monte-Carlo on interpolated occupancy, below a cell (0: off)
  polish_sigma_rad: 0.01      # its rotation step (its translation step: one cell)
  polish_levels: 3            # its step halvings
  polish_max_turn_rad: 0.02   # a polish moving more than a cell or turning more than this is not taken
  polish_seed: 1              # fixed: the same query always gives the same pose
  min_score: 0.45             # accept: fine score (mean occupancy at the points) at least this ...
  score_observed_only: true   # ... over every point (true: over those on cells this map observed) ...
  min_observed_share: 0.5     # ... (true: when at least this share of the points is on such cells)
  max_ambiguity: 0.9          # ... and no pose apart scoring more than this share of the best (fine scores)
  ambiguity_min_t: 2.0        # > 0: instead a pose apart competes unless the best leads it by this many standard
  ambiguity_block_m: 0.5      # errors, per-point score differences averaged over blocks this size (0: the ratio above)
  coarse_share: 0.8           # poses apart above this share of the coarse best are refined as runner-ups ...
  max_candidates: 16          # ... at most this many (more: ambiguous)
  runner_up_min_distance_m: 0.5   # "apart": this far ...
  runner_up_min_rotation_rad: 0.2 # ... or turned this much
  min_points: 30
  unknown_score: 0.0          # what a cell this map never observed scores
  map_query_radius_m: 8.0     # the query adds a virtual 360° scan of the peer's own map (0: scan only)
  map_query_rays: 720
  map_query_occupied: 0.6
  map_query_visible_only: true  # only the first wall along each virtual ray (false: every wall cell in the radius)
  recent_scans: 0             # the query adds the peer's last this many scans at its local SLAM's poses (0: none) ...
  recent_spacing_m: 0.3       # ... kept this far apart ...
  recent_turn_rad: 0.2        # ... or turned this much (a loop closure of the peer starts them afresh)
  hypothesis_tolerance_m: 0.25  # an ambiguous match is taken when its best alone puts the peer where the last merge with
  hypothesis_tolerance_rad: 0.1 # it does (before one: a candidate of the last attempt), within these (either 0: off)
  range_tolerance_m: 0.3      # a proximity reading's distance (range beacon) limits the search to the peer's bases at
  range_speed_mps: 1.0        # that distance from this agent's, ± this (0: readings unused) plus this per second either
  range_max_age_s: 1.0        # robot moved since the reading; older readings, and none at all, leave it unlimited

merge:
  rule: dempster              # dempster (TBM combination) | half_sum | cautious (idempotent)
  conflict_weight: 0.0        # the peer's evidence in conflicting regions: 0 left out, else discounted to this share
  layers: true                # each peer's last map kept apart and composed over this agent's own: a peer met again
                              # replaces its layer instead of being fused a second time; false: fused for good
  track_composed: false       # with layers: true, the local matcher tracks against the composed map; false: against
                              # this agent's own evidence (the layers only in what it shows, saves and offers)
  refine_every_scans: 10      # with layers: every this many map scans this agent's scan is matched in each layer near
                              # where its relation puts it, and the relation refitted to all such matches (0: off;
                              # meant with track_composed: false, whose scans do not follow the layer)
  refine_window_m: 1.0        # that match: ± around the relation's pose ...
  refine_window_rad: 0.15
  refine_min_score: 0.45      # ... accepted at this score over its points on cells the layer observed
  refine_min_samples: 5       # the relation moves once this many matches agree
  refine_backlog_per_scan: 1  # this agent's map scans from before the merge matched a step (every refine_every_scans-th)
  refine_sigma_m: 0.05        # a match's position and heading in the fit
  refine_sigma_rad: 0.01
  refine_line_samples: false  # true: an ambiguous match along a corridor (rivals along one line, same heading) counts across it
  refine_local_m: 2.0         # > 0: fitted place by place, each block of this map weighing the matches by a Gaussian
  refine_block_m: 1.0         # this wide around it, in blocks this size (0: one rigid relation)

conflicts:                    # ORB on the two maps' walls, clusters of displaced matches
  enabled: true
  orb_features: 2000
  occupied: 0.65              # a cell drawn as wall
  consistent_tolerance_m: 0.15
  min_offset_m: 0.3
  max_offset_m: 3.0
  cluster_tolerance_m: 0.15
  cluster_radius_m: 6.0
  min_cluster_matches: 4
  region_margin_m: 0.6
  max_hamming: 64             # matches: within max_offset_m, mutual best, at most this Hamming distance ...
  ratio: 1.0                  # ... and this share of the next best within reach (1: no ratio test; the walls decide)
  grow_m: 3.0                 # a region is fitted to the displaced walls this far around its keypoints ...
  block_m: 2.0                # ... in blocks of this size where they outnumber the walls in place (0: every displaced wall counts)
  seed_min_walls: 20          # a block of block_m with this many walls of the peer's that contradict this map (0: off, ORB only) ...
  seed_explained: 0.8         # ... is searched for one offset that puts this share of them on this map's walls, in (0, 1]

places:                       # place recognition between agents, no meeting needed (place_recognition.h)
  enabled: false              # flock offline: the scenario's place_recognition key too; the node: ~flock/place_recognition too
  spacing_m: 4.0              # a place every this many metres driven: ORB on this agent's walls ...
  radius_m: 8.0               # ... in a square of ± this around its pose (a descriptor: 32 B + 36 B a keypoint)
  orb_features: 200           # keypoints kept, the strongest
  min_keypoints: 30           # fewer: the place is not described
  occupied: 0.65              # a cell drawn as wall
  max_hamming: 64             # a match: mutual best, at most this Hamming distance ...
  ratio: 0.8                  # ... and this share of the next best
  max_matches: 100            # the best this many enter the transform search (every pair of them)
  inlier_tolerance_m: 0.25    # a match agrees with a transform within this
  min_inliers: 12             # a candidate: at least this many matches agree
  agree_m: 0.5                # verified (relative_pose search around the candidate) only when it puts the peer this
  agree_rad: 0.15             # near where the candidate does, and turned at most this
  max_verifications_per_min: 4.0  # per agent: each costs a meeting's search
  max_comparisons_per_min: 3000.0  # per agent and minute of its clock: a heard place against one own place each (~0.5 ms); 0: unbounded
  confirm_m: 2.0              # a verified place merges when a second one confirms it: another own place, a peer
  confirm_rad: 0.1            # place this far from the first's, the peer put within these of the first's relation
  confirm_separation_m: 8.0   # at both (a symmetric corridor passes the search alone)
  max_flagged_share: 0.02     # a place relation whose conflict check flags more of the maps is not taken

protocol:                     # the rendezvous protocol (include/flock_slam/flock/exchange.h); offline on the flock clock
  exchange_timeout_s: 10.0    # a peer's offer or reply must come this soon (wall time on a robot)
  proximity_max_distance_m: 3.0   # a proximity reading this near starts a rendezvous ...
  proximity_min_signal_dbm: -50.0 # ... or a signal this strong
  proximity_fresh_s: 2.0      # a near reading counts this long (retries need a fresh one)
  cooldown_s: 30.0            # proximity starts nothing with a peer this long after a merge (or failed retries)
  retry_period_s: 1.0         # a weak or ambiguous match is tried again this often ...
  retry_window_s: 5.0         # ... for this long after the first attempt, while the two are still together
  schedule_grace_s: 1.0       # a scheduled meeting is still announced this long after its end (s of bag time)
  tick_period_s: 0.1          # how often a node checks timeouts, retries and the schedule
  offer_wait_s: 0.5           # a node's offer waits at most this long for its map to reach the rendezvous' stamp
  hold_max_s: 1.0             # from sending its offer (or taking one) to the merge, a node holds newer scans at
                              # most this long (wall): the meeting is atomic for its map, as offline (0: no hold)
