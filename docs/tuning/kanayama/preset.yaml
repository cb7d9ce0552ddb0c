# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: kanayama-tuned
description: kanayama tuned by trackmpc tune on set tune (trial 22 of study kanayama@tune)
controller:
  variant: kanayama
  params: {k_x_per_s: 0.33534640124413184, k_y_per_m2: 5.161682110198316, k_theta_per_m: 25.1122399225317,
    delay_compensation_s: 0.0668969676905623, lever_arm_compensation: true}
tuned: {study: kanayama@tune, storage: 'sqlite:///docs/tuning/kanayama/study.db', trial: 22, value: 1.462572727818886,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: b0b7d9c505007e55,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
