controller: kanayama
dimensions:
  k_x_per_s:
    targets:
    - k_x_per_s
    low: 0.06091559809522077
    high: 6.091559809522077
    log: true
    type: float
    default: 0.6091559809522077
  k_y_per_m2:
    targets:
    - k_y_per_m2
    low: 2.3016811091849325
    high: 230.16811091849323
    log: true
    type: float
    default: 23.016811091849323
  k_theta_per_m:
    targets:
    - k_theta_per_m
    low: 1.358658148521204
    high: 135.8658148521204
    log: true
    type: float
    default: 13.58658148521204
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
    default: measured
fixed:
  assumed_fix_age_s: 0.06205582631683279
  lever_arm_compensation: true
