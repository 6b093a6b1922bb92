# Two robots in the office that never meet: both drive the west loop the
# same way round, half a loop apart (10-20 m), so no rendezvous comes, and
# each maps what the other mapped half a minute before. Place recognition's
# online test (flock_places.test) and its offline twin (sim_places.flock.yaml).
world: ../worlds/office.yaml
seed: 3
start_time_s: 100.0
duration_s: 75.0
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
    laps: 1
    route: [[14.7, 5.0], [14.7, 15.0], [5.0, 15.0], [5.0, 5.0, 1.0], [9.0, 5.0]]
  - name: robot2
    start: [10.0, 15.0, 180.0]
    linear_speed_mps: 0.7
    laps: 1
    odometry: {scale_error: -0.01, angular_scale_error: 0.015, heading_bias_rad_per_m: -0.003,
               translation_noise_m_per_sqrt_m: 0.01, rotation_noise_rad_per_sqrt_rad: 0.02,
               rotation_noise_rad_per_sqrt_m: 0.005}
    route: [[5.0, 15.0], [5.0, 5.0, 1.0], [14.7, 5.0], [14.7, 15.0], [10.0, 15.0]]
