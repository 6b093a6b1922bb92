# The robustness benchmark's campus (issue 15): three buildings with ring
# corridors joined by paths across open ground, about 480 m of driving with a
# lap of each building's ring and a return to the first: several loops, the
# last one 400 m long. The world is drawn by `scripts/make_worlds.py --bench
# out/bench/worlds` (make bench-robust does it); odometry drifts as in the
# shipped scenarios.
world: ../../out/bench/worlds/campus.yaml
seed: 1
start_time_s: 100.0
duration_s: 650.0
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
    start: [44.0, 20.0, 3.14159]
    linear_speed_mps: 1.0
    angular_speed_radps: 1.2
    route:
      # Into building A by its east door, once round its ring, out again.
      - [38.0, 20.0]
      - [38.0, 17.0]
      - [35.0, 17.0]
      - [35.0, 15.0]
      - [15.0, 15.0]
      - [15.0, 25.0]
      - [35.0, 25.0]
      - [35.0, 17.0]
      - [38.0, 17.0]
      - [38.0, 20.0]
      # East along the lamp-lit path to building B's west door, round its ring.
      - [42.0, 20.0]
      - [44.0, 22.0]
      - [105.0, 22.0]
      - [108.0, 23.0]
      - [112.0, 23.0]
      - [112.0, 25.0]
      - [115.0, 25.0]
      - [115.0, 20.0]
      - [135.0, 20.0]
      - [135.0, 30.0]
      - [115.0, 30.0]
      - [115.0, 25.0]
      - [112.0, 25.0]
      - [112.0, 23.0]
      - [105.0, 23.0]
      # North across the open ground to building C's east door, one and a half
      # times round its ring, out by its west door.
      - [98.0, 45.0]
      - [92.0, 75.0]
      - [88.0, 75.0]
      - [88.0, 72.0]
      - [85.0, 72.0]
      - [85.0, 80.0]
      - [65.0, 80.0]
      - [65.0, 70.0]
      - [85.0, 70.0]
      - [85.0, 80.0]
      - [65.0, 80.0]
      - [65.0, 75.0]
      - [58.0, 75.0]
      # Back south-west to building A, in again and round its ring: the long loop.
      - [48.0, 60.0]
      - [43.0, 30.0]
      - [42.0, 21.0]
      - [42.0, 20.0]
      - [38.0, 20.0]
      - [38.0, 17.0]
      - [35.0, 17.0]
      - [35.0, 15.0]
      - [15.0, 15.0]
      - [15.0, 25.0]
      - [35.0, 25.0]
