# Two agents met (or are told to merge): the start of an exchange, on
# /flock/rendezvous. agent_b computes the relative pose and merges first;
# agent_a offers its scan and map, then merges what agent_b replies.
time stamp
string agent_a
string agent_b
string source                  # command | proximity | schedule | retry
float64 distance_m             # proximity: the measured distance (or signal) that triggered it; else NaN
