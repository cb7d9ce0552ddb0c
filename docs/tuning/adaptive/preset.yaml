# trackmpc controller preset, written by `trackmpc tune`.
# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));
# a scenario: paste the controller block (or pass it as overrides).
name: adaptive-tuned
description: adaptive tuned by trackmpc tune on set tune (trial 21 of study adaptive@tune)
controller:
  variant: adaptive
  # the frame of the position error as the study ran it, without the far-lag weights that
  # need the path frame (the built-in adaptive has the path frame with a lag weight of 2..20,
  # 300 with saturated drives, since: docs/tuning.md, "Lag and contour", "Far behind" and
  # "Saturated drives")
  params:
    error_frame: world
    lag_weight_far: null
    lag_weight_saturated: null
    horizon_steps: 8
    estimator_k_random_walk_sigma: 0.013120133374421548
    estimator_pose_process_sigma: 0.057767160788607656
    delay_compensation_s: 0.06295498906290321
    delay_source: assumed
    offset_integral_gain_per_s: 0.01939935318078031
    q_weights: [50.0, 50.0, 56.78649116895186]
    q_weights_rtk_fixed: [50.0, 50.0, 4.203888027606501]
    r_weights: [0.1476518921019117, 0.1476518921019117]
    s_weights: [5.8921892712406345, 5.8921892712406345]
tuned: {study: adaptive@tune, storage: 'sqlite:///docs/tuning/adaptive/study.db', trial: 21, value: 1.2156981474927322,
  objective: lateral_cm.mean + heading_rad.mean, reference: conventional, set: tune, set_digest: 58bfafcc5dae77ae,
  seeds: 2, duration_s: null, trials: 24, trackmpc: 0.1.0}
