controller: adaptive
dimensions:
  q_heading:
    targets:
    - q_weights.2
    low: 9.79402601285109
    high: 979.402601285109
    log: true
    type: float
    default: 97.9402601285109
  q_heading_rtk_fixed:
    targets:
    - q_weights_rtk_fixed.2
    low: 3.0
    high: 300.0
    log: true
    type: float
    default: 30.0
  r:
    targets:
    - r_weights.0
    - r_weights.1
    low: 0.08468970398074924
    high: 8.468970398074925
    log: true
    type: float
    default: 0.8468970398074924
  s:
    targets:
    - s_weights.0
    - s_weights.1
    low: 0.8375435362765046
    high: 83.75435362765046
    log: true
    type: float
    default: 8.375435362765046
  horizon_steps:
    targets:
    - horizon_steps
    low: 6
    high: 25
    log: false
    type: int
    default: 19
  estimator_k_random_walk_sigma:
    targets:
    - estimator_k_random_walk_sigma
    low: 0.0021676134307601932
    high: 0.21676134307601932
    log: true
    type: float
    default: 0.021676134307601933
  estimator_pose_process_sigma:
    targets:
    - estimator_pose_process_sigma
    low: 0.0013134294394503945
    high: 0.13134294394503945
    log: true
    type: float
    default: 0.013134294394503945
  delay_compensation_s:
    targets:
    - delay_compensation_s
    low: 0.0
    high: 0.25
    log: false
    type: float
    default: 0.037
  delay_source:
    targets:
    - delay_source
    choices:
    - assumed
    - measured
    default: measured
  offset_integral_gain_per_s:
    targets:
    - offset_integral_gain_per_s
    low: 0.01
    high: 1.0
    log: true
    type: float
    default: 0.06267750487330472
fixed:
  q_weights.0: 50.0
  q_weights.1: 50.0
  q_weights_rtk_fixed.0: 50.0
  q_weights_rtk_fixed.1: 50.0
