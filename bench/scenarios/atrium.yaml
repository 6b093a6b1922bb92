# The robustness benchmark's open hall (issue 15): a 90 m x 60 m atrium with
# columns, counters and a courtyard block, seen by a long-range lidar like the
# unseen log A's (181 beams over 180°, returns out to 80 m): far, sparse
# returns everywhere. Two different laps, about 370 m. The world is drawn by
# `scripts/make_worlds.py --bench out/bench/worlds`.
world: ../../out/bench/worlds/atrium.yaml
seed: 1
start_time_s: 100.0
duration_s: 400.0
physics_rate_hz: 500
lidar:
  beams: 181
  fov_deg: 180
  rate_hz: 10
  range_min_m: 0.05
  range_max_m: 80.0
  noise_std_m: 0.02
  no_return_probability: 0.02
  mount: [0.15, 0.0, 0.0]
odometry:
  rate_hz: 50
  scale_error: 0.015
  angular_scale_error: -0.02
  heading_bias_rad_per_m: 0.004
  translation_noise_m_per_sqrt_m: 0.01
  rotation_noise_rad_per_sqrt_rad: 0.02
  rotation_noise_rad_per_sqrt_m: 0.005
robots:
  - name: robot1
    start: [10.0, 10.0, 0.0]
    linear_speed_mps: 1.2
    angular_speed_radps: 1.0
    route:
      - [80.0, 10.0]
      - [80.0, 46.0]
      - [10.0, 46.0]
      - [10.0, 10.0]
      - [45.0, 20.0]
      - [45.0, 30.0, 2.0]
      - [45.0, 20.0]
      - [70.0, 20.0]
      - [70.0, 42.0]
      - [20.0, 42.0]
      - [20.0, 8.0]
      - [12.0, 8.0]
