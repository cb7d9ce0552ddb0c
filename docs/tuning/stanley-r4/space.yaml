controller: stanley
dimensions:
  k_heading_per_s:
    targets:
    - k_heading_per_s
    low: 0.4
    high: 40.0
    log: true
    type: float
    default: 4.0
  k_cross_per_s:
    targets:
    - k_cross_per_s
    low: 0.1
    high: 10.0
    log: true
    type: float
    default: 1.0
  softening_speed_mps:
    targets:
    - softening_speed_mps
    low: 0.02
    high: 2.0
    log: true
    type: float
    default: 0.2
  k_along_per_s:
    targets:
    - k_along_per_s
    low: 0.4
    high: 40.0
    log: true
    type: float
    default: 4.0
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
