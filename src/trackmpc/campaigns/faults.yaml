name: faults
description: >-
  The fault campaign (trackmpc faults --campaign): every fault case of the fault study on every
  built-in scenario (the orchard rows of paper-sim, the three field scenarios on the dynamic
  track-terrain plant, the figure-eight) with the payload at 0 and 100 kg, 10 noise seeds per
  point, the improved controller. The fault cases and the fault-free pair of each run are
  added by trackmpc.analysis.reliability.campaign; each run lasts 25 s beyond its fault start (2 s before
  the scenario's first turn).
scenarios: [paper-sim, field-noload, field-50kg, field-100kg, figure-eight-nominal]
grid:
  payload.mass_kg: [0, 100]
variants: [improved]
seeds: {count: 10, base: 20260914}
