# For the Freiburg logs (5 Hz, 180 beams over 180°, 0.1–0.3 m and up to 85°
# between scans): while the robot moves, consecutive scans differ and are
# kept; what gets dropped is the time spent standing or creeping. The window
# follows the travel per scan (k = 27 / v²; k = 1 above 5 cm per scan), and
# a scan is kept whenever odometry has moved 0.1 m since the last kept one
# (along a straight corridor the angle histogram hardly changes).
filter: correlation
correlation_filter:
  histogram: angle_mean
  bins: 30
  window: 0
  max_window: 10
  p_pair: 0.99
  p_common: 0.95
  max_consecutive_drops: 5
  max_travel_m: 0.1
