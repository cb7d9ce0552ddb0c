name: paper-question
description: >-
  Does the improved NMPC (terrain-aware model, online LM slip estimation, curvature feed-forward)
  track better than the conventional NMPC, and which part of it helps? Improved vs conventional
  plus the ablations improved-paper-lm, improved-plus and feedforward-only, on the field-50kg
  orchard-row scenario (dynamic track-terrain plant) with the payload at 0 / 50 / 100 kg on two
  soils (compacted orchard loam and LETE sand), 20 noise seeds per point (paired across
  variants). Runs are cut at 45 s: the first row and the headland U-turn. (Heavy clay, c = 69 kPa,
  is not used: its turning resistance exceeds what the 60 N m drives can deliver, so the vehicle
  cannot skid-steer on it at all, and the explicitly coupled drive/soil model oscillates there.)
  The project's recommended preset, adaptive, runs beside them. The dynamic plant runs on its
  compiled kernel (the same equations as the NumPy reference to rounding, about 2x faster).
scenarios: [field-50kg]
grid:
  payload.mass_kg: [0, 50, 100]
  plant.soil: [compacted_orchard, lete_sand]
variants: [conventional, improved, improved-paper-lm, improved-plus, feedforward-only, adaptive]
seeds: {count: 20, base: 20260816}
duration_s: 45
baseline: conventional
overrides: {plant: {kernel: compiled}}
