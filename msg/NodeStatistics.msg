# flock_slam_node's ~statistics (latched): what became of every scan received.
# received = processed + dropped_behind + the sum of skipped_counts + the scans still queued.
std_msgs/Header header
uint64 received
uint64 processed                   # given to the SLAM core (its pose is in ~path and the saved .tum)
uint64 processed_without_odometry  # of those: odometry had a gap past ~odometry_wait_s, the scan alone placed it
uint64 dropped_behind              # thinned from the queue because processing fell behind
string[] skipped_reasons           # why the others were not processed: a scan defect (beam_count, no_frame, ...),
uint64[] skipped_counts            # odometry_too_old, mount_unknown, or the core's skipped (slam_skipped)
