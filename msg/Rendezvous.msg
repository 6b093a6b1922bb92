# Two agents met (or are told to merge): the start of an exchange.
time stamp
string agent_a
string agent_b
string source                  # command | proximity | schedule
float64 distance_m             # proximity: the measured distance (or signal) that triggered it; else NaN
