# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: stanley-tuned
description: stanley tuned by trackmpc tune on set tune (trial 19 of study stanley@tune)
controller:
  variant: stanley
  params: {k_heading_per_s: 10.758176923374341, k_cross_per_s: 0.5190882108003569, softening_speed_mps: 0.059255091012268016,
    k_along_per_s: 3.54257608958888, delay_compensation_s: 0.04569791013919403, delay_source: assumed,
    lever_arm_compensation: true}
tuned: {study: stanley@tune, storage: 'sqlite:///docs/tuning/stanley-r4/study.db', trial: 19, value: 1.693814310608077,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: 45f4399097b0a55b,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
