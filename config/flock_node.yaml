# The MultiAgentHandler's ROS parameters (~flock/ of flock_slam_node, loaded
# when ~agent_id is set). The matching, the merging and the protocol's
# timings are in config/flock.yaml, named by ~flock_config: the one file
# flock offline reads too. A ~flock/<key> of its `protocol:` section
# (exchange_timeout_s, cooldown_s, retry_period_s, ...) overrides it for one
# node (a launch file, a test).
exchange_topic: /flock/exchange      # OFFER / REPLY between agents (flock_slam/FlockExchange)
rendezvous_topic: /flock/rendezvous  # flock_slam/Rendezvous: the greater name computes
reports_topic: /flock/merge_reports  # flock_slam/MergeReport, one per agent per exchange
rendezvous_file: ""                  # replays: the simulator's schedule (bag times of closest approach)
max_peer_map_mb: 256.0               # a bigger map from a peer is rejected
presence_topic: /flock/presence      # flock_slam/Presence heartbeat (agent, map version, pose)
presence_period_s: 1.0
