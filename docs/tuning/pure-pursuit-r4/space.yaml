controller: pure-pursuit
dimensions:
  lookahead_m:
    targets:
    - lookahead_m
    low: 0.02
    high: 2.0
    log: true
    type: float
    default: 0.2
  lookahead_time_s:
    targets:
    - lookahead_time_s
    low: 0.1
    high: 10.0
    log: true
    type: float
    default: 1.0
  k_along_per_s:
    targets:
    - k_along_per_s
    low: 0.3
    high: 30.0
    log: true
    type: float
    default: 3.0
  delay_compensation_s:
    targets:
    - delay_compensation_s
    low: 0.0
    high: 0.25
    log: false
    type: float
    default: 0.0
  delay_source:
    targets:
    - delay_source
    choices:
    - assumed
    - measured
    default: assumed
fixed:
  lever_arm_compensation: true
