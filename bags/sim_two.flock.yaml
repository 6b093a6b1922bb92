# Two simulated robots in the office, merging where their routes cross
# (the simulator's rendezvous file): ./flock offline --scenario bags/sim_two.flock.yaml --out out/sim_two
slam_config: ../config/slam.yaml
flock_config: ../config/flock.yaml
agents:
  - {name: robot1, bag: sim_two.bag, scan_topic: /robot1/scan}
  - {name: robot2, bag: sim_two.bag, scan_topic: /robot2/scan}
rendezvous_file: sim_two.rendezvous.yaml
