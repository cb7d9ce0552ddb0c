"""The baselines in the project's own pipeline: registry, run, metadata, closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from baseline_harness import TickClock

from trackmpc.control.baselines import (
    BASELINES,
    KanayamaConfig,
    MppiConfig,
    PurePursuitConfig,
    StanleyConfig,
)
from trackmpc.control.registry import ControllerChoice, ControllerContext, controller_names, resolve
from trackmpc.control.supervisor.screen import ScreenConfig
from trackmpc.errors import InvalidParameterError
from trackmpc.scenario.run import controller_config, prepare, run

NAMES = ("pure-pursuit", "stanley", "kanayama", "mppi")
CONFIGS = {
    "pure-pursuit": PurePursuitConfig,
    "stanley": StanleyConfig,
    "kanayama": KanayamaConfig,
    "mppi": MppiConfig,
}
#: Stated bounds on paper-sim (first 50 s: the first row and the first headland U-turn), cm.
LATERAL_MEAN_CM, LATERAL_MAX_CM = 1.2, 5.0
#: The time to start from rest and catch the schedule (s) before the along-track bound holds.
LONGITUDINAL_MEAN_CM = 2.0


def test_the_registry_knows_the_baselines():
    names = controller_names()
    for name in NAMES:
        assert names[name] == "baseline"
        entry = resolve(name)
        assert entry.kind == "baseline" and entry.description
    assert list(BASELINES) == list(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_config_of_a_baseline_takes_its_params(name):
    _, setup = prepare("paper-sim")
    cfg = controller_config(setup, name)
    assert isinstance(cfg, CONFIGS[name]) and cfg.name == name
    assert cfg.slip_estimation is False
    entry = resolve(name)
    context = ControllerContext(vehicle=setup.controller_vehicle, reference=setup.reference)
    changed = entry.config(context, {"min_turn_radius_m": 0.8})
    assert changed.min_turn_radius_m == 0.8
    with pytest.raises(InvalidParameterError, match="does not take parameter"):
        entry.config(context, {"no_such_gain": 1.0})


@pytest.mark.parametrize("name", NAMES)
def test_each_baseline_follows_paper_sim(name):
    result = run("paper-sim", controller=name, duration_s=50.0, clock=TickClock())
    m = result.metrics
    assert result.controller_name == name
    assert m.end_reason == "completed"
    assert m.constraint_violations == 0
    assert m.lateral_cm.mean < LATERAL_MEAN_CM
    assert m.lateral_cm.max < LATERAL_MAX_CM
    assert m.longitudinal_cm.mean < LONGITUDINAL_MEAN_CM
    # the start-up gate holds the vehicle until initial_fix_samples fixes agree, then: tracking
    gate = ScreenConfig().initial_fix_samples - 1
    assert set(result.log["status"][:gate]) <= {"stopped"}
    assert set(result.log["status"][gate:]) <= {"ok"}
    meta = result.log.metadata["controller"]
    assert meta["name"] == name
    assert meta["class"].startswith("trackmpc.control.baselines.")
    assert meta["params"]["name"] == name


def test_baseline_runs_are_deterministic():
    logs = [
        run("paper-sim", controller="mppi", duration_s=12.0, clock=TickClock()).log
        for _ in range(2)
    ]
    for column in ("cmd_v_sl_mps", "cmd_v_sr_mps", "true_x_m", "true_y_m", "true_theta_rad"):
        np.testing.assert_array_equal(logs[0][column], logs[1][column])
    other = run(
        "paper-sim",
        controller=ControllerChoice(name="mppi", params={"seed": 5}),
        duration_s=12.0,
        clock=TickClock(),
    ).log
    assert not np.array_equal(other["cmd_v_sl_mps"], logs[0]["cmd_v_sl_mps"])


@pytest.mark.parametrize("name", ("pure-pursuit", "stanley", "kanayama"))
def test_the_turning_radius_limit_holds_in_closed_loop(name):
    """With R_min = 2 m (tighter than paper-sim's 1.5 m U-turns) no law output turns tighter
    than 2 m, and the limit is what shapes the turn (the increment limit, applied after it by
    the supervisor, may still cut a command)."""
    from trackmpc.scenario.run import make_controller, run_setup

    _, setup = prepare("paper-sim", duration_s=50.0)
    ctrl = make_controller(
        setup, ControllerChoice(name=name, params={"min_turn_radius_m": 2.0}), clock=TickClock()
    )
    outputs = []
    compute = ctrl.law.compute

    def recording(sit):
        out = compute(sit)
        outputs.append(out.u)
        return out

    ctrl.law.compute = recording
    run_setup(setup, ctrl)
    u = np.array(outputs)
    v, omega = 0.5 * (u[:, 0] + u[:, 1]), (u[:, 1] - u[:, 0]) / 0.68
    assert np.all(np.abs(omega) <= np.abs(v) / 2.0 + 1e-12)
    at_bound = (np.abs(omega) >= np.abs(v) / 2.0 - 1e-12) & (v > 0.1)
    assert at_bound.sum() > 20
