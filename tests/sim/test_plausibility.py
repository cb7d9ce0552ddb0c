"""The plausibility guards: heavy clay on the dynamic plant is refused with the reason, the
monitor names implausible motion in the log's warnings, a diverging run is ended."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import trackmpc.sim.plausibility as plausibility
from trackmpc.cli import main
from trackmpc.errors import InvalidParameterError
from trackmpc.scenario.run import prepare, run, run_setup
from trackmpc.sim.base import PlantState, PlantStep
from trackmpc.sim.plausibility import PlausibilityMonitor, check_setup, turning_ratio


def _setup(soil, mass_kg=0.0, scenario="field-noload-clean"):
    return prepare(
        scenario,
        overrides={"plant": {"model": "dynamic", "soil": soil}, "payload": {"mass_kg": mass_kg}},
    )[1]


def test_turning_ratio_matches_the_closed_form_for_heavy_clay():
    setup = _setup("heavy_clay")
    v = setup.vehicle
    weight = 220.0 * 9.81  # Table 1 mass, no payload
    shear = 68.95e3 * 0.15 * 0.95 + 0.5 * weight * math.tan(math.radians(34.0))
    expected = (2 * shear * 0.95 / 4) / (2 * (60.0 / 0.11) * 0.34)
    assert v.mass_properties().mass_kg == 220.0
    assert turning_ratio(setup) == pytest.approx(expected, rel=1e-9)
    assert turning_ratio(prepare("paper-sim")[1]) is None  # the kinematic plant has no soil


@pytest.mark.parametrize("soil", ["compacted_orchard", "lete_sand", "sandy_loam"])
def test_the_other_soils_are_accepted_up_to_100_kg(soil):
    for mass in (0.0, 100.0):
        check_setup(_setup(soil, mass))


def test_heavy_clay_on_field_noload_is_refused_with_the_reason(tmp_path, capsys):
    with pytest.raises(
        InvalidParameterError,
        match=r"soil 'heavy_clay' is not allowed: turning "
        r"on it needs 13\.5x the yaw moment",
    ):
        run("field-noload-clean", overrides={"plant": {"soil": "heavy_clay"}}, duration_s=1.0)
    spec = tmp_path / "clay.yaml"
    spec.write_text("extends: field-noload-clean\nplant: {model: dynamic, soil: heavy_clay}\n")
    assert main(["simulate", str(spec), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot skid-steer" in err


def test_the_monitor_names_what_goes_wrong_on_heavy_clay(monkeypatch):
    # what the refused combination did before: both commands forward, the vehicle backwards,
    # "completed" with no warning; the monitor now says so
    monkeypatch.setattr(plausibility, "MAX_TURNING_RATIO", math.inf)
    result = run("field-noload-clean", overrides={"plant": {"soil": "heavy_clay"}}, duration_s=12.0)
    log = result.log
    both_forward = (log["cmd_v_sl_mps"] > 0.3) & (log["cmd_v_sr_mps"] > 0.3)
    assert np.mean(log["true_vx_mps"][both_forward] < 0) > 0.5  # independent of the monitor
    warnings = log.metadata["warnings"]
    assert any(w.startswith("moving against both track commands") for w in warnings)
    assert any("ran against its command" in w for w in warnings)


def test_plausible_runs_have_no_warnings():
    for name in ("paper-sim", "field-50kg"):
        assert run(name, duration_s=15.0).log.metadata["warnings"] == []


def _state(**kw):
    return PlantState(**kw)


def test_monitor_checks_on_one_second_means():
    setup = prepare("paper-sim")[1]
    monitor = PlausibilityMonitor(setup)
    forward = np.array([0.5, 0.5])
    for k in range(1, 30):  # 2.9 s: the left track alternates +0.25/-0.45 (mean -0.1)
        t = 0.1 * k
        left = 0.25 if k % 2 else -0.45
        assert monitor.observe(t, _state(v_x_mps=-0.05), np.array([left, 0.5]), forward) is None
    text = monitor.warnings()
    assert len(text) == 3, text
    assert text[0].startswith("moving against both track commands") and "2.9 s" in text[0]
    assert text[1].startswith("left track ran against its command at 0.10 m/s")
    assert text[2].startswith("left track speed 0.60 m/s (1-s mean) from its command")
    quiet = PlausibilityMonitor(setup)
    for k in range(1, 9):  # shorter than the window: nothing to report
        quiet.observe(0.1 * k, _state(v_x_mps=-0.05), np.array([-0.3, 0.5]), forward)
    assert quiet.warnings() == []


def test_energy_blow_up_ends_the_run():
    setup = prepare("paper-sim", duration_s=5.0)[1]
    monitor = PlausibilityMonitor(setup)
    reason = monitor.observe(1.0, _state(v_x_mps=1.8), np.zeros(2), np.zeros(2))
    assert reason is not None and reason.startswith("energy blow-up at t = 1.0 s")
    assert monitor.observe(1.1, _state(v_x_mps=1.2), np.zeros(2), np.zeros(2)) is None

    class Diverging:
        """The set-up's plant, except that from 2 s the body speed doubles every step."""

        def __init__(self, plant):
            self.plant, self.kind, self.models_inertia = plant, plant.kind, plant.models_inertia

        def initial_state(self, pose, t_s=0.0):
            return self.plant.initial_state(pose, t_s)

        def step(self, state, speeds, dt):
            out = self.plant.step(state, speeds, dt)
            if out.state.t_s > 2.0:
                fast = out.state.replace(v_x_mps=2.0 * max(state.v_x_mps, 0.1))
                return PlantStep(state=fast, load_torque_nm=out.load_torque_nm, icr=out.icr)
            return out

    log = run_setup(replace(setup, plant=Diverging(setup.plant))).log
    assert log.end_reason.startswith("implausible: energy blow-up at t = 2.")
    assert len(log) < 30 and log.metadata["steps"] == len(log)
