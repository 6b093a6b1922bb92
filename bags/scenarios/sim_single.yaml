# One robot in the office with the sensor the method was designed for: a
# 1040-beam 270° lidar at 40 Hz (like a Hokuyo UTM-30LX). It drives the west
# loop (ring corridor + cross corridor), visits a room, and closes the loop.
world: ../worlds/office.yaml
seed: 1
start_time_s: 100.0
duration_s: 120.0
physics_rate_hz: 1000
lidar:
  beams: 1040
  fov_deg: 270
  rate_hz: 40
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
    start: [8.0, 5.0, 0.0]
    linear_speed_mps: 0.8
    angular_speed_radps: 1.2
    route:
      - [15.0, 5.0]
      - [15.0, 15.0]
      - [5.0, 15.0, 1.5]
      - [5.0, 5.0]
      - [7.0, 5.0]
      - [7.0, 2.6, 2.0]
      - [7.0, 5.0]
      - [15.0, 5.0]
      - [15.0, 9.0]
