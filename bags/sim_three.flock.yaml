# Three simulated robots in the hall, meeting pairwise (the simulator's
# rendezvous file): ./flock offline --scenario bags/sim_three.flock.yaml --out out/sim_three
slam_config: ../config/slam.yaml
flock_config: ../config/flock.yaml
agents:
  - {name: robot1, bag: sim_three.bag, scan_topic: /robot1/scan, ground_truth: sim_three.robot1.gt.tum}
  - {name: robot2, bag: sim_three.bag, scan_topic: /robot2/scan, ground_truth: sim_three.robot2.gt.tum}
  - {name: robot3, bag: sim_three.bag, scan_topic: /robot3/scan, ground_truth: sim_three.robot3.gt.tum}
# The simulator's range beacon: each pair's true distance at 10 Hz
# (flock_sim_proximity online), used by the relative pose search
# (flock.yaml relative_pose.range_*).
proximity_rate_hz: 10
rendezvous_file: sim_three.rendezvous.yaml
