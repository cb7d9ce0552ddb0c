# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: kanayama-tuned
description: kanayama tuned by trackmpc tune on set tune (trial 22 of study kanayama@tune)
controller:
  variant: kanayama
  # after the study, by the rule every tuned controller was given (docs/tuning.md, "Measured
  # delay"): the study's 62 ms assumed delay replaced by each fix's measured age (no further
  # drive delay); 62 ms is the age used until a fix with an epoch time arrives
  params: {k_x_per_s: 0.6091559809522077, k_y_per_m2: 23.016811091849323, k_theta_per_m: 13.58658148521204,
    delay_compensation_s: 0.0, delay_source: measured, assumed_fix_age_s: 0.06205582631683279,
    lever_arm_compensation: true}
tuned: {study: kanayama@tune, storage: 'sqlite:///docs/tuning/kanayama/study.db', trial: 22, value: 1.614469704384564,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: 58bfafcc5dae77ae,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
