# Times (s) at which two simulated robots were within distance_m of each other.
# Poses are ground truth (world frame) at the closest approach: [x_m, y_m, yaw_rad].
distance_m: 4.000000
events:
  - robots: [robot2, robot3]
    begin: 116.700000000
    end: 119.900000000
    closest: 118.300000000
    closest_distance_m: 2.994249
    line_of_sight: true
    pose_a: [20.000000, 18.320400, 1.570796]
    pose_b: [22.993737, 18.375789, -1.570367]
  - robots: [robot1, robot2]
    begin: 170.800000000
    end: 174.000000000
    closest: 172.400000000
    closest_distance_m: 3.028344
    line_of_sight: true
    pose_a: [18.024159, 12.999075, 0.000468]
    pose_b: [18.052760, 9.970867, 3.134404]
  - robots: [robot2, robot3]
    begin: 177.200000000
    end: 181.700000000
    closest: 179.300000000
    closest_distance_m: 3.503923
    line_of_sight: true
    pose_a: [14.028728, 9.999793, 3.134404]
    pose_b: [14.040940, 13.503695, -0.000933]
  - robots: [robot1, robot3]
    begin: 181.800000000
    end: 184.600000000
    closest: 184.600000000
    closest_distance_m: 2.061958
    line_of_sight: true
    pose_a: [19.971235, 12.999987, 0.000468]
    pose_b: [17.970827, 13.500027, -0.000933]
