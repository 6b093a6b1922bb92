# Two robots in the office, each on its own loop, sharing the cross corridor
# in opposite directions: their routes cross several times. A 541-beam 270°
# lidar at 10 Hz keeps the bag small.
world: ../worlds/office.yaml
seed: 2
start_time_s: 100.0
duration_s: 240.0
physics_rate_hz: 1000
rendezvous_distance_m: 3.0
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
    start: [9.0, 5.0, 0.0]
    linear_speed_mps: 0.7
    laps: 3
    route: [[14.7, 5.0], [14.7, 15.0], [5.0, 15.0], [5.0, 5.0, 1.0], [9.0, 5.0]]
  - name: robot2
    start: [21.0, 15.0, 180.0]
    linear_speed_mps: 0.7
    laps: 3
    odometry: {scale_error: -0.01, angular_scale_error: 0.015, heading_bias_rad_per_m: -0.003,
               translation_noise_m_per_sqrt_m: 0.01, rotation_noise_rad_per_sqrt_rad: 0.02,
               rotation_noise_rad_per_sqrt_m: 0.005}
    route: [[15.3, 15.0], [15.3, 5.0], [25.0, 5.0], [25.0, 15.0, 1.0], [21.0, 15.0]]
