# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: stanley-tuned
description: stanley tuned by trackmpc tune on set tune (trial 0 of study stanley@tune)
controller:
  variant: stanley
  params: {k_heading_per_s: 4.0, k_cross_per_s: 1.0, softening_speed_mps: 0.2, k_along_per_s: 4.0, delay_compensation_s: 0.0,
    delay_source: assumed, lever_arm_compensation: true}
tuned: {study: stanley@tune, storage: 'sqlite:///docs/tuning/stanley/study.db', trial: 0, value: 1.6724360871005592,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: 58bfafcc5dae77ae,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
