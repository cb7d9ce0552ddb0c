name: smoke
description: >-
  A tiny campaign for CI and the README: conventional vs improved at 0 and 50 kg payload on the
  field-50kg scenario, 2 seeds, 8 s runs (8 runs, well under a minute on one core).
scenarios: [field-50kg]
grid:
  payload.mass_kg: [0, 50]
variants: [conventional, improved]
seeds: {count: 2, base: 1}
duration_s: 8
baseline: conventional
