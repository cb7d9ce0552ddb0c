name: tune
role: tune
description: >-
  Every choice of weights, gains and options is made here: orchard rows with U-turns (1.2 and
  1.75 m radius) and with sub-metre headland turns (0.9 m quarter circles joined by a leg),
  slaloms and keyhole headland turns at 0/50/100 kg, compacted orchard soil (and, on the 100 kg
  rows, the same soil 15 % stronger, once with a hard patch in a headland turn) and (on a gentle slalom) loose sand, the field's mild slope
  and a 4 % one, dynamic and kinematic plants; the field's sourced receiver (RTK-float episodes
  under canopy) and, on one entry and the kinematic one, precise RTK-fixed GNSS.
# Seed i of an entry: trackmpc.analysis.campaign.derive_seed(1000, scenario, {}, i).
# Only paths the vehicle can follow are here: on the dynamic plant's Wong soils (lete_sand,
# sandy_loam, heavy_clay) no controller turns tighter than a few metres (docs/tuning.md).
seeds: {count: 5, base: 1000}
entries:
  - scenario: orchard-uturns
    label: rows-0kg-open-sky
    overrides:
      # precise GNSS: RTK fixed throughout (no canopy over these rows) and tighter 1.2 m U-turns
      reference: {params: {row_spacing_m: 2.4}}
      sensors: {canopy: {float_rate_per_m: 0.0}}
  - scenario: orchard-uturns
    label: rows-100kg
    overrides:
      payload: {mass_kg: 100.0, position_m: [0.1, 0.0, 0.45]}
  - scenario: orchard-uturns
    label: rows-100kg-firm-soil
    overrides:
      # the soil uniformly 15 % stronger (c and tan(phi) x 1.15, K / 1.15; inside the loams of
      # Wong, Theory of Ground Vehicles, Table 2.3): the outer drive reaches its torque limit in
      # the U-turns and the vehicle falls behind its reference
      payload: {mass_kg: 100.0, position_m: [0.1, 0.0, 0.45]}
      plant: {soil_strength: 1.15}
  - scenario: orchard-uturns
    label: rows-100kg-hard-patch
    overrides:
      # the firm soil with another realisation of the field's +-25 % soil patches (the sourced
      # field model, docs/field-calibration.md), one that puts a hard patch in a headland turn:
      # the outer drive saturates for seconds (every controller measured falls behind; drives
      # that cannot follow are what the saturation response is chosen on)
      payload: {mass_kg: 100.0, position_m: [0.1, 0.0, 0.45]}
      plant: {soil_strength: 1.15, soil_variation: {seed: 103}}
  - scenario: orchard-uturns
    label: rows-50kg-tight-turns
    overrides:
      # sub-metre headland turns: a 0.9 m-radius quarter circle, a 1.7 m headland leg and
      # another quarter circle (slowed to 0.23 m/s), the corners the test set's loop asks for
      reference: {params: {turn_radius_m: 0.9}}
      payload: {mass_kg: 50.0}
  - scenario: slalom-trees
    label: slalom-50kg
    overrides:
      payload: {mass_kg: 50.0}
  - scenario: slalom-trees
    label: slalom-gentle-sand
    overrides:
      reference: {params: {n_gates: 5, gate_spacing_m: 4.0, amplitude_m: 0.3}}
      plant: {soil: lete_sand}
  - scenario: keyhole-headland
    label: keyhole-50kg
    overrides:
      payload: {mass_kg: 50.0}
  - scenario: keyhole-headland
    label: keyhole-0kg-slope
    overrides:
      terrain:
        kind: composite
        parts:
          - {kind: plane, slope_x: 0.04, slope_y: 0.02}
          - {kind: random, amplitude_m: 0.04, correlation_length_m: 2.0, seed: 11, extent_m: 120.0}
  - scenario: keyhole-undulating
    label: keyhole-kinematic
