controller: kanayama
dimensions:
  k_x_per_s:
    targets:
    - k_x_per_s
    low: 0.3
    high: 30.0
    log: true
    type: float
    default: 3.0
  k_y_per_m2:
    targets:
    - k_y_per_m2
    low: 1.0
    high: 100.0
    log: true
    type: float
    default: 10.0
  k_theta_per_m:
    targets:
    - k_theta_per_m
    low: 1.6
    high: 160.0
    log: true
    type: float
    default: 16.0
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
