# How near a peer is, as this robot measures it (a range sensor, a beacon, a
# radio's signal strength): on the agent's `proximity` topic. A reading within
# the handler's threshold (~flock/proximity_max_distance_m, or
# ~flock/proximity_min_signal_dbm) starts a rendezvous with the peer.
std_msgs/Header header
string peer_id
float64 distance_m             # NaN when not measured
float64 signal_dbm             # NaN when not measured
