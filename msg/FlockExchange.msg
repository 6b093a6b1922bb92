# One step of a rendezvous exchange or of place recognition, on
# /flock/exchange: every agent listens and keeps what is addressed to it (one
# topic, connected from the start, so that nothing is lost to a publisher
# still connecting).
#   OFFER: the agent that does not compute -> the one that does (the greater
#          name of the Rendezvous): its latest scan with its pose, and its map.
#   REPLY: the computing agent -> the other: the report and, when merged, its
#          map as it was before the merge and the conflicting regions, so that
#          the other merges the same evidence the other way round.
# Place recognition (flock::PlaceRecognizer, flock.yaml places:), no meeting:
#   PLACE: an agent -> every agent (to_agent empty): a place it described
#          (place_id, place_pose, place_keypoints_cm, place_descriptors).
#   PLACE_REQUEST: an agent with a candidate -> the peer: its map and the scan
#          of its place place_id (session: the requester's counter).
#   PLACE_OFFER: the answer: map, scan (pose: the place's pose now), place_id.
#   PLACE_VERIFIED: the verifier -> the peer: a relation the search bore out,
#          waiting for a second place (place_id: the receiver's place at
#          place_pose, other_place: the sender's at other_pose, relation: the
#          receiver's map frame in the sender's).
#   PLACE_REPLY: the verifier -> the peer once confirmed: as REPLY.
uint8 OFFER=0
uint8 REPLY=1
uint8 PLACE=2
uint8 PLACE_REQUEST=3
uint8 PLACE_OFFER=4
uint8 PLACE_VERIFIED=5
uint8 PLACE_REPLY=6
uint8 kind
string from_agent
string to_agent
uint32 session                 # the offering agent's counter: a reply names the offer it answers
string note                    # OFFER without a map: why (e.g. "no map yet")
AgentScan scan                 # OFFER, PLACE_OFFER
float32[] recent_points        # OFFER: its recent scans' points (flock::RecentScans), x y pairs in its
                               # base frame at scan.pose; empty when it keeps none
TbmMap map                     # OFFER, PLACE_OFFER; REPLY, PLACE_REPLY when merged
MergeReport report             # REPLY, PLACE_REPLY
int32[] conflict_boxes         # REPLY, PLACE_REPLY: regions left out, in cells of the replying agent's map,
                               # 4 per box: min_x, min_y, max_x, max_y (inclusive)
int32 place_id                 # PLACE*: see above
int32 other_place              # PLACE_VERIFIED
geometry_msgs/Pose2D place_pose    # PLACE: where it described it (its map); PLACE_VERIFIED
geometry_msgs/Pose2D other_pose    # PLACE_VERIFIED
geometry_msgs/Pose2D relation      # PLACE_VERIFIED
int16[] place_keypoints_cm     # PLACE: x y offsets from place_pose, cm (flock::keypoint_offsets_cm)
uint8[] place_descriptors      # PLACE: ORB, 32 bytes a keypoint
