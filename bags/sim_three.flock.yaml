# Three simulated robots in the hall, meeting pairwise (the simulator's
# rendezvous file): ./flock offline --scenario bags/sim_three.flock.yaml --out out/sim_three
slam_config: ../config/slam.yaml
flock_config: ../config/flock.yaml
agents:
  - {name: robot1, bag: sim_three.bag, scan_topic: /robot1/scan}
  - {name: robot2, bag: sim_three.bag, scan_topic: /robot2/scan}
  - {name: robot3, bag: sim_three.bag, scan_topic: /robot3/scan}
rendezvous_file: sim_three.rendezvous.yaml
