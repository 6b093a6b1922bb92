# flock_dds_link's ~stats (latched, once a second and on every rejection).
std_msgs/Header header
string agent_id
uint64 sent                    # ROS messages sent into the DDS domain
uint64 received                # DDS messages accepted and published on this robot's master
uint64 bytes_sent
uint64 bytes_received
uint64 rejected_truncated      # payload shorter or longer than its declared size
uint64 rejected_oversized      # declared or actual payload above ~max_payload_mb
uint64 rejected_version        # wrong magic or wire version
uint64 rejected_corrupted      # checksum mismatch, or a payload that does not decode as its kind
uint64 rejected_unknown_kind
uint64 rejected_sender         # sender not the robot the DDS writer's partition (its permissions) names, or the message speaks for another robot
uint64 unauthenticated_participants  # DDS participants refused by authentication (no or a foreign certificate)
uint64 send_failures           # DDS refused a write (e.g. history full)
bool secure                    # DDS Security on (authentication, access control, encryption)
string[] accepted_from         # senders whose envelopes were accepted ...
uint64[] accepted_counts       # ... and how many of each
string[] peers                 # agents whose heartbeats arrive
string[] lost_peers            # agents whose heartbeats stopped (~presence_timeout_s)
