name: figure-eight-nominal
description: >-
  Sanity check: a 3 m figure-eight at 0.4 m/s on flat ground with an ideal (slip-free) kinematic
  plant and no sensor noise; both controllers should track to millimetres.
seed: 0
reference:
  shape: figure_eight
  params: {radius_m: 3.0}
  speed_mps: 0.4
terrain: {kind: flat}
plant:
  model: kinematic
  slip: {base_shift_m: 0.0, turning_shift_m: 0.0, lateral_accel_shift_m: 0.0, cog_pole_gain: 0.0,
         pole_shift_friction: .inf, slip_ratio_base: 0.0, slip_ratio_grade_gain: 0.0}
sensors: {noise: false}
actuators: {model: first_order, time_constant_s: 0.05, transport_delay_s: 0.0}
controller: {variant: improved}
