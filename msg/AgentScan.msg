# One agent's scan with where the agent was when it took it, in its own map
# frame: what a pair exchanges at a rendezvous (method.md §4).
string agent_id
uint32 seq                     # the agent's own scan counter
sensor_msgs/LaserScan scan     # as measured; header.frame_id = the laser frame
geometry_msgs/Pose2D pose      # base_link in the agent's map frame at scan.header.stamp
geometry_msgs/Pose2D mount     # the laser in base_link
