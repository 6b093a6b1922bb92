# flock_dds_link's ROS parameters (private namespace ~); robot.launch sets
# agent_id, domain_id, address, participant_index, peers and
# max_message_bytes from its arguments. docs/flock_dds.md explains them.
domain_id: 0                 # the flock's DDS domain (0 .. 232)
address: 127.0.0.1           # the only interface DDS uses and listens on (no multicast, no shared memory)
participant_index: 0         # well-known ports: discovery 7400 + 250 d + 10 + 2 i, data + 1; unique per host
peers: [127.0.0.1]           # where the others are: "ip" (indices 0 .. peer_indices-1) or "ip:port"
peer_indices: 8
max_message_bytes: 65500     # UDP datagram size; 1400 on lossy links (one packet each, retransmitted alone)
max_payload_mb: 64.0         # a bigger envelope is rejected unread
presence_timeout_s: 5.0      # no heartbeat this long (wall time): the peer is reported lost
rendezvous_topic: /flock/rendezvous
exchange_topic: /flock/exchange
reports_topic: /flock/merge_reports
presence_topic: /flock/presence
security: "on"               # DDS Security (authentication, access control, AES-GCM); "off" only for loopback tests
security_dir: ""             # the robot's flock folder (./flock keys add DIR ROBOT writes DIR/robots/ROBOT); required when on
