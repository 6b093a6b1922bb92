# The robustness benchmark's corridor (issue 15): 60 m long, 2.2 m wide, a door
# recess every 4 m on alternating sides. Along it the scan fixes the lateral
# position and the heading; only the recesses (and the ends, when within the
# lidar's 30 m) fix the position along it. Down, back and down again, 168 m.
# The world is drawn by `scripts/make_worlds.py --bench out/bench/worlds`.
world: ../../out/bench/worlds/corridor.yaml
seed: 1
start_time_s: 100.0
duration_s: 225.0
physics_rate_hz: 500
lidar:
  beams: 541
  fov_deg: 270
  rate_hz: 10
  range_min_m: 0.05
  range_max_m: 30.0
  noise_std_m: 0.01
  no_return_probability: 0.01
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
    start: [3.0, 3.1, 0.0]
    linear_speed_mps: 0.8
    angular_speed_radps: 1.0
    route:
      - [59.0, 3.1]
      - [3.0, 3.1]
      - [59.0, 3.1]
