# Times (s) at which two simulated robots were within distance_m of each other.
# Poses are ground truth (world frame) at the closest approach: [x_m, y_m, yaw_rad].
distance_m: 3.000000
events:
  []
