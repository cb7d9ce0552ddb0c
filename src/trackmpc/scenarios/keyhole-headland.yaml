name: keyhole-headland
description: >-
  Three 8 m rows only 2 m apart joined by keyhole (bulb) headland turns of 1.5 m radius (swing
  away 34 deg, round 248 deg, away 34 deg), dynamic plant (extends field-noload).
extends: field-noload
reference:
  shape: keyhole_rows
  params: {n_rows: 3, row_length_m: 8.0, row_spacing_m: 2.0, turn_radius_m: 1.5}
  speed_mps: 0.4
  max_lateral_accel_mps2: 0.06
