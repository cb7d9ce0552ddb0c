# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: stanley-tuned
description: stanley tuned by trackmpc tune on set tune (trial 19 of study stanley@tune)
controller:
  variant: stanley
  params: {k_heading_per_s: 5.3022631691523285, k_cross_per_s: 0.7860615309308587, softening_speed_mps: 0.858432908823795,
    k_along_per_s: 0.5827203083114056, delay_compensation_s: 0.06999160633767393, lever_arm_compensation: true}
tuned: {study: stanley@tune, storage: 'sqlite:///docs/tuning/stanley/study.db', trial: 19, value: 2.013041675354501,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: b0b7d9c505007e55,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
