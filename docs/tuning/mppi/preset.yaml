# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: mppi-tuned
description: mppi tuned by trackmpc tune on set tune (trial 15 of study mppi@tune)
controller:
  variant: mppi
  params: {samples: 828, horizon_steps: 31, iterations: 1, temperature: 2.3072719447384515, speed_noise_mps: 0.037657592751447595,
    yaw_rate_noise_radps: 0.044599816986428446, path_weight: 647.3162610396336, progress_weight: 756.5749263103488,
    heading_weight: 54.90446252904634, smoothness_weight: 7.01116056427718, delay_compensation_s: 0.04219659776425035,
    lever_arm_compensation: true}
tuned: {study: mppi@tune, storage: 'sqlite:///docs/tuning/mppi/study.db', trial: 15, value: 2.234602042323473,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: b0b7d9c505007e55,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
