# The thesis's slow-robot setting (§4.5.2): k = 9, P_pair 0.99, P_common 0.9, 15 columns.
filter: correlation
correlation_filter:
  histogram: range_count
  bins: 15
  window: 9
  p_pair: 0.99
  p_common: 0.9
