# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: pure-pursuit-tuned
description: pure-pursuit tuned by trackmpc tune on set tune (trial 0 of study pure-pursuit@tune)
controller:
  variant: pure-pursuit
  params: {lookahead_m: 0.2, lookahead_time_s: 1.0, k_along_per_s: 3.0, delay_compensation_s: 0.0, delay_source: assumed,
    lever_arm_compensation: true}
tuned: {study: pure-pursuit@tune, storage: 'sqlite:///docs/tuning/pure-pursuit-r4/study.db', trial: 0,
  value: 1.9976329129020294, objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune,
  set_digest: 45f4399097b0a55b, seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
