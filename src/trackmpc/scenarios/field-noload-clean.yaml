name: field-noload-clean
description: >-
  Benign version of field-noload (white RTK/IMU noise only and none of the calibrated orchard's
  disturbances: the scenario before the field calibration).
  Paper Sec. 3.2.1 / Table 4 analogue: a near-straight, low-curvature 30 m run with no load on
  compacted orchard soil, dynamic track-terrain plant, mild slope with random undulation.
seed: 2
reference:
  shape: s_curve
  params: {amplitude_m: 0.4, length_m: 30.0}
  speed_mps: 0.4
terrain:
  kind: composite
  parts:
    - {kind: plane, slope_x: 0.02, slope_y: 0.03}
    - {kind: random, amplitude_m: 0.04, correlation_length_m: 2.0, seed: 11, extent_m: 120.0}
payload: {mass_kg: 0.0}
plant: {model: dynamic, soil: compacted_orchard}
controller: {variant: improved}
