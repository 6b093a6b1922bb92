# Two simulated robots in the office that never meet (bags/scenarios/sim_places.yaml):
# they merge by place recognition alone. ./flock offline --scenario bags/sim_places.flock.yaml --out out/sim_places
slam_config: ../config/slam.yaml
flock_config: ../config/flock.yaml
place_recognition: true
agents:
  - {name: robot1, bag: sim_places.bag, scan_topic: /robot1/scan, ground_truth: sim_places.robot1.gt.tum}
  - {name: robot2, bag: sim_places.bag, scan_topic: /robot2/scan, ground_truth: sim_places.robot2.gt.tum}
