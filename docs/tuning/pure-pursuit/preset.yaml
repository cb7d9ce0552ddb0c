# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: pure-pursuit-tuned
description: pure-pursuit tuned by trackmpc tune on set tune (trial 17 of study pure-pursuit@tune)
controller:
  variant: pure-pursuit
  params: {lookahead_m: 0.3776176461941557, lookahead_time_s: 1.3787564487528423, k_along_per_s: 0.5867846832465113,
    delay_compensation_s: 0.1001822649820231, lever_arm_compensation: true}
tuned: {study: pure-pursuit@tune, storage: 'sqlite:///docs/tuning/pure-pursuit/study.db', trial: 17, value: 2.7352655115827376,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: b0b7d9c505007e55,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
