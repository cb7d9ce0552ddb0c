"""Seeded closed-loop logs agree with the recorded golden runs within the tolerance of
tests/golden.py (1e-9 in SI units, relative above magnitude 1; discrete columns exactly).

The tolerance is checked from both sides: small behaviour changes -- a weight changed by one part
in a million, an increment limit 1 % tighter, one control period more sensor latency -- are
caught, and a float-level perturbation of the plant (a payload mass 1e-13 heavier, of the order
of the drift a dependency release brings) is not.
"""

from __future__ import annotations

import numpy as np
import pytest

from golden import RUNS, TOLERANCE, differences, load, record


@pytest.mark.parametrize("stem,scenario,variant,duration", RUNS, ids=[r[0] for r in RUNS])
def test_log_matches_golden(stem, scenario, variant, duration):
    found = differences(record(scenario, variant, duration), load(stem))
    assert not found, f"columns differ from the golden run: {found}"


#: Each changes behaviour a little; the first 6 s of paper-sim must then differ from golden.
BEHAVIOUR_CHANGES = {
    "heading weight +1e-6": {"controller": {"q_weights": [50.0, 50.0, 10.0 * (1 + 1e-6)]}},
    "increment limit -1 %": {"controller": {"max_increment_mps": 0.099}},
    "one step of latency": {"sensors": {"latency_s": 0.1}},
}


@pytest.mark.parametrize("change", sorted(BEHAVIOUR_CHANGES))
def test_the_tolerance_catches_a_small_behaviour_change(change):
    now = record("paper-sim", "conventional", 6.0, BEHAVIOUR_CHANGES[change])
    found = differences(now, load("paper-sim_conventional"))
    assert any(name.startswith(("cmd_v_sl_mps", "cmd_v_sr_mps")) for name in found), found


def test_the_tolerance_absorbs_a_float_level_perturbation():
    mass = 50.0 * (1 + 1e-13)  # the clean field's payload, perturbed in its last bits
    now = record("field-50kg-clean", "conventional", 6.0, {"payload": {"mass_kg": mass}})
    golden = load("field-50kg_conventional")
    assert differences(now, golden) == []
    # ... while the perturbation did reach the logs: the comparison is not vacuous
    assert differences(now, golden, exact=True)
    deviation = np.nanmax(np.abs(now["true_yl_m"] - golden["true_yl_m"][: len(now["true_yl_m"])]))
    assert 0.0 < deviation < TOLERANCE


def test_the_comparison_reports_discrete_and_shape_changes():
    golden = load("paper-sim_conventional")
    now = {name: values.copy() for name, values in golden.items()}
    assert differences(now, golden) == [] and differences(now, golden, exact=True) == []
    now["status"][7] = "stopped"
    now["iterations"][3] += 1  # one more iteration: allowed
    assert differences(now, golden) == ["status: differs from row 7"]
    now["iterations"][4] += 2
    assert differences(now, golden)[0].startswith("iterations: differs by 2")
    del now["status"]
    assert differences(now, golden)[0] == "columns only in one log: ['status']"
