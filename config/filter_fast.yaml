# The thesis's fast-robot setting (§4.5.2): k = 5, P_pair 0.96, P_common 0.8, 30 columns.
filter: correlation
correlation_filter:
  histogram: range_count
  bins: 30
  window: 5
  p_pair: 0.96
  p_common: 0.8
