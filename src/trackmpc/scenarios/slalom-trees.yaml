name: slalom-trees
description: >-
  A slalom past six trees 3 m apart, 0.5 m either side of the centre line (arcs of 2.5 m radius,
  heading swings of +-37 deg), 2 m lead-in and lead-out, dynamic plant (extends field-noload).
extends: field-noload
reference:
  shape: slalom
  params: {n_gates: 6, gate_spacing_m: 3.0, amplitude_m: 0.5, lead_m: 2.0}
  speed_mps: 0.4
  max_lateral_accel_mps2: 0.06
