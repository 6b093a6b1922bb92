# flock_slam_node's ROS parameters (private namespace ~). The SLAM core's own
# parameters are in config/slam.yaml, named by ~config_file.
scan_topic: scan                # sensor_msgs/LaserScan in
map_frame: map                  # REP-105: map -> odom is what this node publishes
odom_frame: odom                # odometry frame (odom -> base_link from tf)
base_frame: base_link
map_publish_period_s: 2.0       # latched map (+ map_metadata) and ~path; ~pose goes out per scan
odometry_wait_s: 5.0            # a scan waits for odometry at its stamp until the clock is this far past it (bag time
                                # under use_sim_time); past it the scan alone places it, and the next ones, until odometry is back
transform_timeout_s: 1.0        # wall time a wait lasts while the clock stands still (a bag paused or ended), and for the laser mount
tf_publish_period_s: 0.05       # map -> odom re-sent this often between scans
queue_size: 100                 # scans waiting to be processed; beyond, the scan nearest its neighbours in time is dropped (counted)
save_prefix_on_shutdown: ""     # e.g. /tmp/map: writes .yaml/.pgm/.tbm and the trajectory .tum on exit
seed: -1                        # >= 0 overrides config/slam.yaml's seed
autosave_prefix: ""             # e.g. ~/.ros/flock_slam/robot1: <prefix>.tbm + .resume.yaml, atomically
autosave_period_s: 10.0         # wall time between saves (only when the map changed), and on exit
resume: false                   # start from <autosave_prefix> when it is there (a restart)
load_map: ""                    # start from this prefix's .tbm (+ .resume.yaml); it must exist
