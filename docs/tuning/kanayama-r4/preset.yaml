# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: kanayama-tuned
description: kanayama tuned by trackmpc tune on set tune (trial 6 of study kanayama@tune)
controller:
  variant: kanayama
  params: {k_x_per_s: 0.5912265552638886, k_y_per_m2: 25.802209864815463, k_theta_per_m: 16.33592965368351,
    delay_compensation_s: 0.04435010500251102, delay_source: assumed, assumed_fix_age_s: 0.06205582631683279,
    lever_arm_compensation: true}
tuned: {study: kanayama@tune, storage: 'sqlite:///docs/tuning/kanayama-r4/study.db', trial: 6, value: 1.5745729642309867,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: 45f4399097b0a55b,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
