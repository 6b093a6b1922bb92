# Two simulated robots in the office, merging where their routes cross
# (the simulator's rendezvous file): ./flock offline --scenario bags/sim_two.flock.yaml --out out/sim_two
slam_config: ../config/slam.yaml
flock_config: ../config/flock.yaml
agents:
  - {name: robot1, bag: sim_two.bag, scan_topic: /robot1/scan, ground_truth: sim_two.robot1.gt.tum}
  - {name: robot2, bag: sim_two.bag, scan_topic: /robot2/scan, ground_truth: sim_two.robot2.gt.tum}
# The simulator's range beacon: each pair's true distance at 10 Hz
# (flock_sim_proximity online), used by the relative pose search
# (flock.yaml relative_pose.range_*).
proximity_rate_hz: 10
rendezvous_file: sim_two.rendezvous.yaml
