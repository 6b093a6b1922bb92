# Four robots in the open hall (sim_three and a fourth): the online flock with
# four agents (make bench-flock-four; the bag is generated into out/, not shipped).
# 541-beam 270° lidar at 10 Hz.
world: ../bags/worlds/hall.yaml
seed: 3
start_time_s: 100.0
duration_s: 90.0
physics_rate_hz: 1000
rendezvous_distance_m: 4.0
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
    start: [4.0, 7.0, 0.0]
    linear_speed_mps: 0.8
    route: [[13.0, 7.0], [13.0, 19.0], [4.0, 19.0, 1.0], [4.0, 13.0], [20.0, 13.0]]
  - name: robot2
    start: [20.0, 4.0, 90.0]
    linear_speed_mps: 0.8
    route: [[20.0, 20.0], [33.5, 20.0], [33.0, 13.0, 1.0], [24.0, 10.0], [14.0, 10.0]]
  - name: robot3
    start: [33.0, 21.0, 180.0]
    linear_speed_mps: 0.8
    route: [[23.0, 21.0], [23.0, 4.0, 1.0], [9.0, 4.0], [9.0, 13.5], [18.0, 13.5]]
  - name: robot4
    start: [8.0, 22.0, 0.0]
    linear_speed_mps: 0.8
    route: [[17.5, 22.0], [17.5, 16.5, 1.0], [6.5, 16.5], [6.5, 7.5], [17.5, 7.5]]
