# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: mppi-tuned
description: mppi tuned by trackmpc tune on set tune (trial 0 of study mppi@tune)
controller:
  variant: mppi
  params: {samples: 1000, horizon_steps: 20, iterations: 1, temperature: 1.0, speed_noise_mps: 0.05, yaw_rate_noise_radps: 0.1,
    path_weight: 400.0, progress_weight: 100.0, heading_weight: 10.0, smoothness_weight: 20.0, delay_compensation_s: 0.0,
    delay_source: assumed, lever_arm_compensation: true}
tuned: {study: mppi@tune, storage: 'sqlite:///docs/tuning/mppi-r4/study.db', trial: 0, value: 1.8579231535853324,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: 45f4399097b0a55b,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
