name: orchard-uturns
description: >-
  Three 9 m orchard rows 3.5 m apart joined by 1.75 m-radius headland U-turns, dynamic plant on
  the field scenarios' soil, slope and undulation (extends field-noload); a tuning scenario.
extends: field-noload
reference:
  shape: orchard_rows
  params: {n_rows: 3, row_length_m: 9.0, row_spacing_m: 3.5}
  speed_mps: 0.4
  max_lateral_accel_mps2: 0.06
