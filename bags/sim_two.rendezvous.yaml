# Times (s) at which two simulated robots were within distance_m of each other.
# Poses are ground truth (world frame) at the closest approach: [x_m, y_m, yaw_rad].
distance_m: 3.000000
events:
  - robots: [robot1, robot2]
    begin: 115.600000000
    end: 119.700000000
    closest: 117.700000000
    closest_distance_m: 0.597308
    line_of_sight: true
    pose_a: [14.703322, 10.034303, 1.571465]
    pose_b: [15.296678, 9.965697, -1.570127]
  - robots: [robot1, robot2]
    begin: 180.900000000
    end: 185.000000000
    closest: 183.000000000
    closest_distance_m: 0.593486
    line_of_sight: true
    pose_a: [14.703340, 10.007004, 1.571465]
    pose_b: [15.296660, 9.992996, -1.570127]
  - robots: [robot1, robot2]
    begin: 246.300000000
    end: 250.400000000
    closest: 248.300000000
    closest_distance_m: 0.594671
    line_of_sight: true
    pose_a: [14.703358, 9.979704, 1.571465]
    pose_b: [15.296642, 10.020296, -1.570127]
