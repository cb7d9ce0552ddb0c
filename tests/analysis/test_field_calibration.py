"""The field scenarios: reproducible, harder than the clean ones, one sourced receiver model,
no pinned azimuth, a ledger that names what every level rests on (docs/gnss-model.md,
docs/field-calibration.md), and a robustness set that no tuning sees."""

from __future__ import annotations

import numpy as np
import pytest

from trackmpc.analysis.calibration import check_calibration
from trackmpc.scenario.run import run


def test_same_scenario_and_seed_give_a_bit_identical_log():
    a = run("field-noload", controller="conventional", duration_s=8.0, seed=5).log
    b = run("field-noload", controller="conventional", duration_s=8.0, seed=5).log
    c = run("field-noload", controller="conventional", duration_s=8.0, seed=6).log
    for name, values in a.columns.items():
        if name in ("solve_ms", "step_ms", "deadline_missed"):
            continue
        other = b.columns[name]
        if values.dtype.kind == "f":
            assert np.array_equal(values, other, equal_nan=True), name
        else:
            assert list(values) == list(other), name
    assert not np.array_equal(a["meas_x_m"], c["meas_x_m"])
    assert np.array_equal(a["true_x_m"][:1], c["true_x_m"][:1])  # same start, other noise


@pytest.mark.parametrize("name", ["field-noload", "field-50kg"])
def test_the_field_disturbances_move_the_vehicle_and_the_measurement(name):
    """Seeds 1 and 2, first 40 s: the field's disturbances at least double the true lateral
    deviation of the clean run, and what the GNSS reports is not the truth (lever arm,
    correlated error, float episodes under the rows)."""
    hard = [run(name, controller="conventional", seed=s, duration_s=40.0).metrics for s in (1, 2)]
    clean = [
        run(f"{name}-clean", controller="conventional", seed=s, duration_s=40.0).metrics
        for s in (1, 2)
    ]
    true = np.mean([m.lateral_cm.mean for m in hard])
    assert true > 2.0 * np.mean([m.lateral_cm.mean for m in clean])
    measured = np.mean([m.measured_lateral_cm.mean for m in hard])
    assert abs(measured - true) > 0.1 * true
    assert np.mean([m.rtk_fixed_fraction for m in hard]) < 1.0


def test_no_builtin_scenario_pins_an_azimuth():
    from trackmpc.scenario.spec import load_scenario
    from trackmpc.scenario.specfile import builtin_specs

    for name in builtin_specs("scenarios"):
        assert load_scenario(name).site_azimuth_deg == 0.0, name


def test_every_field_scenario_has_the_one_receiver_model():
    """The sensors block of every field scenario (and of the test scenarios built on them) is
    field-noload's, but for where the canopy is (zones: the rows)."""
    from trackmpc.scenario.spec import load_scenario

    def receiver(name):
        sensors = load_scenario(name).sensors.model_dump()
        sensors["canopy"].pop("zones")
        return sensors

    base = receiver("field-noload")
    assert base["canopy"]["float_rate_per_m"] > 0.0
    for name in ("field-50kg", "field-100kg", "corner-loop", "slalom-tight"):
        assert receiver(name) == base, name


def test_the_ledger_gives_every_receiver_level_of_the_field_a_source():
    from trackmpc.analysis.calibration_ledger import FIELD_LEVELS, ledger

    result = check_calibration(
        ["field-noload"], seeds=1, overrides={"duration_s": 4.0, "plant": {"kernel": "compiled"}}
    )
    book = ledger(result)
    field = [lv for lv in book.levels if lv.scenario == "field-noload"]
    receiver = [lv for lv in field if lv.key.startswith("sensors.")]
    assert len(receiver) >= 10 and all(lv.kind in ("sourced", "chosen") for lv in receiver)
    assert all(lv.basis for lv in book.levels) and len(book.levels) == len(FIELD_LEVELS)
    # values are the scenario's own, read from it (not restated)
    rates = {lv.scenario: lv.value for lv in book.levels if lv.key.endswith("float_rate_per_m")}
    assert rates == {"field-noload": "0.041"}
    assert all(lv.kind != "fitted" for lv in book.levels)
    assert {c.quantity for c in book.checks} == {
        "lateral std / mean",
        "lateral max cm",
        "lateral per heading m",
        "longitudinal cm",
    }


def test_the_robustness_set_shares_no_run_with_the_sets_choices_are_made_on():
    from trackmpc.analysis.tune import check_disjoint, load_set

    robustness = load_set("robustness")
    assert robustness.role.value == "robustness" and len(robustness.entries) >= 6
    check_disjoint(robustness, [load_set("tune"), load_set("validate")])
