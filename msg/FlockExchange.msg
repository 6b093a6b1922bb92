# One step of a rendezvous exchange, on /flock/exchange: every agent listens
# and keeps what is addressed to it (one topic, connected from the start, so
# that nothing is lost to a publisher still connecting).
#   OFFER: the agent that does not compute -> the one that does (the greater
#          name of the Rendezvous): its latest scan with its pose, and its map.
#   REPLY: the computing agent -> the other: the report and, when merged, its
#          map as it was before the merge and the conflicting regions, so that
#          the other merges the same evidence the other way round.
uint8 OFFER=0
uint8 REPLY=1
uint8 kind
string from_agent
string to_agent
uint32 session                 # the offering agent's counter: a reply names the offer it answers
string note                    # OFFER without a map: why (e.g. "no map yet")
AgentScan scan                 # OFFER
float32[] recent_points        # OFFER: its recent scans' points (flock::RecentScans), x y pairs in its
                               # base frame at scan.pose; empty when it keeps none
TbmMap map                     # OFFER; REPLY when merged
MergeReport report             # REPLY
int32[] conflict_boxes         # REPLY: regions left out, in cells of the replying agent's map,
                               # 4 per box: min_x, min_y, max_x, max_y (inclusive)
