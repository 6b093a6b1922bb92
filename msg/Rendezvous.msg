# Two agents met (or are told to merge): the start of an exchange, on
# /flock/rendezvous, in either order. The one with the greater name computes
# the relative pose and merges first; the other offers its scan and map, then
# merges the reply (flock offline runs the same protocol, flock::Exchange).
time stamp                     # the announcer's latest scan: the other offers its map once it has reached it
string agent_a
string agent_b
string source                  # command | proximity | schedule | retry
float64 distance_m             # proximity: the measured distance (or signal) that triggered it; else NaN
