controller: mppi
dimensions:
  samples:
    targets:
    - samples
    low: 500
    high: 2000
    log: false
    type: int
    default: 1000
  horizon_steps:
    targets:
    - horizon_steps
    low: 10
    high: 40
    log: false
    type: int
    default: 20
  iterations:
    targets:
    - iterations
    low: 1
    high: 2
    log: false
    type: int
    default: 1
  temperature:
    targets:
    - temperature
    low: 0.1
    high: 10.0
    log: true
    type: float
    default: 1.0
  speed_noise_mps:
    targets:
    - speed_noise_mps
    low: 0.005
    high: 0.5
    log: true
    type: float
    default: 0.05
  yaw_rate_noise_radps:
    targets:
    - yaw_rate_noise_radps
    low: 0.01
    high: 1.0
    log: true
    type: float
    default: 0.1
  path_weight:
    targets:
    - path_weight
    low: 40.0
    high: 4000.0
    log: true
    type: float
    default: 400.0
  progress_weight:
    targets:
    - progress_weight
    low: 10.0
    high: 1000.0
    log: true
    type: float
    default: 100.0
  heading_weight:
    targets:
    - heading_weight
    low: 1.0
    high: 100.0
    log: true
    type: float
    default: 10.0
  smoothness_weight:
    targets:
    - smoothness_weight
    low: 2.0
    high: 200.0
    log: true
    type: float
    default: 20.0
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
