name: validate
role: validate
description: >-
  Checks a choice made on the tune set: the tune set's path families with other geometry, 25 and
  75 kg, a stronger soil on another path family (once with a hard patch in the turn), other
  seeds.  Not for choosing weights (that is the tune set's job).
seeds: {count: 5, base: 2000}
entries:
  - scenario: orchard-uturns
    label: rows4-75kg
    overrides:
      reference: {params: {n_rows: 4, row_length_m: 7.0, row_spacing_m: 3.0}}
      payload: {mass_kg: 75.0}
  - scenario: orchard-uturns
    label: rows4-25kg-tight-turns
    overrides:
      # 1 m-radius headland turns joined by a 1 m leg
      reference: {params: {n_rows: 4, row_length_m: 7.0, row_spacing_m: 3.0, turn_radius_m: 1.0}}
      payload: {mass_kg: 25.0}
  - scenario: slalom-trees
    label: slalom-wide-25kg-sand
    overrides:
      reference: {params: {n_gates: 5, gate_spacing_m: 4.5, amplitude_m: 0.35}}
      payload: {mass_kg: 25.0}
      plant: {soil: lete_sand}
  - scenario: keyhole-headland
    label: keyhole-wide-75kg
    overrides:
      reference: {params: {row_spacing_m: 2.4, turn_radius_m: 1.6}}
      payload: {mass_kg: 75.0, position_m: [0.05, 0.0, 0.45]}
  - scenario: keyhole-headland
    label: keyhole-75kg-firm-soil
    overrides:
      # the soil uniformly 20 % stronger (inside Wong, Theory of Ground Vehicles, Table 2.3)
      payload: {mass_kg: 75.0, position_m: [0.05, 0.0, 0.45]}
      plant: {soil_strength: 1.2}
  - scenario: keyhole-headland
    label: keyhole-75kg-hard-patch
    overrides:
      # the firm soil with another realisation of the +-25 % soil patches, one with a hard
      # patch in the keyhole turn (checks the saturation response chosen on the tune set's
      # rows-100kg-hard-patch on another path family)
      payload: {mass_kg: 75.0, position_m: [0.05, 0.0, 0.45]}
      plant: {soil_strength: 1.2, soil_variation: {seed: 202}}
  - scenario: keyhole-undulating
    label: keyhole-kinematic-25kg
    overrides:
      payload: {mass_kg: 25.0}
