# What one agent made of a peer's map: the relative pose it found and what it
# did with the map, accepted or not and why.
std_msgs/Header header         # frame_id: this agent's map frame
string agent_id                # who computed it
string peer_id
uint32 peer_map_version
bool accepted
string reason                  # "merged", or why not (weak match, ambiguous, bad map: ...)
geometry_msgs/Pose2D relative_pose   # the peer's map frame in this agent's map frame
float64 score                  # of the best candidate
float64 runner_up_score        # of the best candidate clearly apart from it
float64 ambiguity              # runner_up_score / score: near 1 = ambiguous
float64 excluded_fraction      # share of the peer's known cells left out as conflicting
uint32 conflict_regions
float64 match_ms
float64 merge_ms
float64 exchange_ms            # wall time from the start of this attempt here (rendezvous seen, or the
                               # offer) to this report: transfer both ways, matching and merging
uint64 bytes_received
uint64 bytes_sent
# Place recognition's counts of the reporting agent so far (flock::PlaceRecognizer; all 0 without it)
uint32 places_described        # places it described and broadcast
uint64 place_bytes_sent        # those descriptors' bytes on the link (flock::PlaceDescriptor::encoded_bytes)
uint32 places_heard            # the peers' places it heard
uint64 place_comparisons       # pairs of places compared (at most places.max_comparisons_per_min a minute)
uint32 place_candidates
uint32 place_verifications     # requests for a peer's map and place scan (at most places.max_verifications_per_min)
uint64 place_request_bytes     # what those requests brought (maps and scans)
