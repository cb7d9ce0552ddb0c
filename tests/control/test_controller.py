import math

import numpy as np
import pytest

from conftest import START_STEPS, ScriptedOcp
from fakeclock import FakeClock
from trackmpc import (
    Command,
    ControllerConfig,
    Measurement,
    Reference,
    Status,
    TrackingController,
    VehicleParams,
)
from trackmpc.control.nmpc.ocp import TrackingOcp
from trackmpc.control.nmpc.options import InputReference, PredictionModel
from trackmpc.model.slip_map import SlipMap

VEH = VehicleParams()


@pytest.fixture(scope="module")
def circle():
    return Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)


@pytest.fixture(scope="module")
def figure_eight():
    return Reference.from_shape("figure_eight", 0.4, radius_m=3.0)


def nominal(variant):
    # plant = prediction model: planar, ideal ICR, and RK4 plant vs Euler model differ by O(Ts^2)
    return ControllerConfig.preset(variant)


@pytest.mark.parametrize("variant", ["conventional", "improved"])
@pytest.mark.parametrize("shape", ["circle", "figure_eight"])
def test_nominal_tracking_steady_state_error_below_1cm(variant, shape, request, closed_loop):
    ref = request.getfixturevalue(shape)
    out = closed_loop(TrackingController(VEH, nominal(variant), ref, clock=FakeClock()))
    steady = out["cte"][50:-20]  # after the 5 s start transient, before the end
    assert steady.max() < 0.01
    assert all(c.status is Status.STOPPED for c in out["cmd"][:START_STEPS])  # start-up gate
    assert all(c.status in (Status.OK, Status.END_OF_PATH) for c in out["cmd"][START_STEPS:])


def assert_constraints(cmds, limit=0.6, inc=0.1):
    u = np.array([[0.0, 0.0]] + [c.u for c in cmds])
    assert np.all(np.isfinite(u))
    assert np.all(np.abs(u) <= limit + 1e-12)
    assert np.all(np.abs(np.diff(u, axis=0)) <= inc + 1e-9)
    assert all(c.slack <= 1e-12 for c in cmds)


@pytest.mark.parametrize("variant", ["conventional", "improved", "improved-plus"])
def test_constraints_hold_on_every_closed_loop_step(variant, figure_eight, closed_loop):
    out = closed_loop(
        TrackingController(VEH, ControllerConfig.preset(variant), figure_eight, clock=FakeClock()),
        k_true=[0.05, 0.06, 0.04, -0.06, 0.03, 0.02],
        start_offset=(0.3, -0.2, 0.3),
    )
    assert_constraints(out["cmd"])


def test_improved_settles_lower_than_conventional_on_an_offset_icr_plant(figure_eight, closed_loop):
    k_true = [0.0, 0.10, 0.0, -0.10, 0.0, 0.06]  # ICRs 10 cm outside the tracks, x_c = 6 cm
    errors = {}
    for variant in ("conventional", "improved", "improved-plus"):
        out = closed_loop(
            TrackingController(
                VEH, ControllerConfig.preset(variant), figure_eight, clock=FakeClock()
            ),
            k_true=k_true,
        )
        errors[variant] = float(np.mean(out["cte"][100:-20]))
    # Measured: conventional 1.6 cm, improved 1.2 cm.  With x_c != 0 the vehicle crabs, and the
    # paper's cost (body heading = path tangent) then leaves a lateral offset even with the exact
    # model; the side-slip-compensated heading of improved-plus removes it (0.05 cm).
    assert errors["improved"] < 0.85 * errors["conventional"]
    assert errors["improved-plus"] < 0.2 * errors["improved"]


def test_estimator_runs_inside_the_step_and_converges_to_the_plant(figure_eight, closed_loop):
    k_true = np.array([0.0, 0.10, 0.0, -0.10, 0.0, 0.06])
    ctrl = TrackingController(VEH, ControllerConfig.improved(), figure_eight, clock=FakeClock())
    out = closed_loop(ctrl, k_true=k_true, steps=300)
    icr_true = ctrl.slip_map.icr(k_true, 0.3, 0.45).as_array()
    icr_est = ctrl.slip_map.icr(ctrl.slip_k, 0.3, 0.45).as_array()
    np.testing.assert_allclose(icr_est, icr_true, atol=0.02)
    assert np.any(out["cmd"][-1].slip_k != 0)


def measurement_faults():
    nan = math.nan
    return {
        "nan_position": lambda m: Measurement(t_s=m.t_s, x_m=nan, y_m=m.y_m, theta_rad=m.theta_rad),
        "inf_heading": lambda m: Measurement(t_s=m.t_s, x_m=m.x_m, y_m=m.y_m, theta_rad=math.inf),
        "nan_imu": lambda m: Measurement(
            t_s=m.t_s,
            x_m=m.x_m,
            y_m=m.y_m,
            theta_rad=m.theta_rad,
            pitch_rad=nan,
            roll_rad=nan,
            v_sl_mps=m.v_sl_mps,
            v_sr_mps=m.v_sr_mps,
        ),
        "nan_time": lambda m: Measurement(t_s=nan, x_m=m.x_m, y_m=m.y_m, theta_rad=m.theta_rad),
        "repeated_time": lambda m: Measurement(
            t_s=39 * 0.1, x_m=m.x_m, y_m=m.y_m, theta_rad=m.theta_rad
        ),
        "old_time": lambda m: Measurement(t_s=1.0, x_m=m.x_m, y_m=m.y_m, theta_rad=m.theta_rad),
        "all_nan": lambda m: Measurement(
            t_s=nan,
            x_m=nan,
            y_m=nan,
            theta_rad=nan,
            pitch_rad=nan,
            roll_rad=nan,
            v_sl_mps=nan,
            v_sr_mps=nan,
        ),
    }


EXPECTED_FAULT = {
    "nan_position": "gnss_position_nonfinite",
    "inf_heading": "gnss_heading_nonfinite",
    "nan_imu": "imu_nonfinite",
    "nan_time": "timestamp_nonfinite",
    "repeated_time": "timestamp_repeated",
    "old_time": "timestamp_out_of_order",
    "all_nan": "timestamp_nonfinite",
}


@pytest.mark.parametrize("fault", sorted(EXPECTED_FAULT))
def test_bad_measurements_give_finite_bounded_commands_and_name_the_fault(
    fault, circle, closed_loop
):
    corrupt = measurement_faults()[fault]

    def hook(k, m):
        return corrupt(m) if 40 <= k < 45 else m

    out = closed_loop(
        TrackingController(VEH, ControllerConfig.improved(), circle, clock=FakeClock()),
        steps=80,
        measurement_hook=hook,
    )
    assert_constraints(out["cmd"])
    faulty = out["cmd"][40:45]
    assert all(EXPECTED_FAULT[fault] in c.faults for c in faulty)
    if fault != "nan_imu":
        assert all(c.status is Status.DEAD_RECKONING for c in faulty)
    assert all(c.status is Status.OK for c in out["cmd"][50:])  # recovered
    assert out["cte"][45:].max() < 0.05


def test_garbage_object_instead_of_measurement_does_not_raise(circle):
    ctrl = TrackingController(VEH, ControllerConfig.improved(), circle, clock=FakeClock())
    cmd = ctrl.step(None)
    assert isinstance(cmd, Command) and np.all(np.isfinite(cmd.u))
    assert cmd.status in (Status.STOPPED, Status.STOPPING)


def test_solver_failure_falls_back_to_the_shifted_plan_then_feedforward_then_stop(
    circle, closed_loop
):
    config = ControllerConfig.improved()
    ocp = ScriptedOcp(
        TrackingOcp(
            config.ocp,
            SlipMap(track_gauge_m=VEH.track_gauge_m, contact_length_m=VEH.contact_length_m),
        ),
        fail_calls=range(30 - START_STEPS, 10_000),
    )
    ctrl = TrackingController(VEH, config, circle, ocp=ocp, clock=FakeClock())
    closed_loop(ctrl, steps=30)
    m = Measurement(
        t_s=3.0,
        x_m=circle.sample(3.0).x_m,
        y_m=circle.sample(3.0).y_m,
        theta_rad=float(circle.sample(3.0).theta_rad),
    )
    statuses = []
    for i in range(14):
        cmd = ctrl.step(Measurement(t_s=3.0 + 0.1 * i, x_m=m.x_m, y_m=m.y_m, theta_rad=m.theta_rad))
        statuses.append(cmd.status)
        assert "solver_exception" in cmd.faults and np.all(np.isfinite(cmd.u))
    assert statuses[0] is Status.SOLVER_FAILED_PLAN
    assert statuses[-1] is Status.SOLVER_FAILED_FEEDFORWARD  # the 12-step plan is used up


def test_deadline_overrun_uses_the_shifted_plan(circle, closed_loop):
    # a clock on which every reading takes 50 ms: every step overruns its 100 ms deadline,
    # however fast the machine (and with the default 1 us tick, none does)
    ctrl = TrackingController(VEH, ControllerConfig.improved(), circle, clock=FakeClock(0.05))
    out = closed_loop(ctrl, steps=20)
    assert all(c.deadline_missed for c in out["cmd"][START_STEPS:])
    on_time = closed_loop(
        TrackingController(VEH, ControllerConfig.improved(), circle, clock=FakeClock()), steps=20
    )
    assert not any(c.deadline_missed for c in on_time["cmd"])
    assert out["cmd"][START_STEPS].status is Status.SOLVER_FAILED_FEEDFORWARD  # no plan yet
    assert_constraints(out["cmd"])


def test_dead_reckoning_is_bounded_then_controlled_stop_then_recovery(circle, closed_loop):
    ctrl = TrackingController(
        VEH, ControllerConfig.improved(dead_reckoning_limit_s=0.5), circle, clock=FakeClock()
    )
    nan = math.nan

    def hook(k, m):
        if 40 <= k < 70:
            return Measurement(t_s=m.t_s, x_m=nan, y_m=nan, theta_rad=nan)
        return m

    out = closed_loop(ctrl, steps=110, measurement_hook=hook)
    statuses = [c.status for c in out["cmd"]]
    assert statuses[40:45] == [Status.DEAD_RECKONING] * 5
    assert Status.STOPPED in statuses[45:70]
    assert np.allclose(out["u"][65:70], 0.0)
    assert statuses[-1] is Status.OK
    assert_constraints(out["cmd"])


def test_configuration_errors_raise_at_construction(circle):
    with pytest.raises(ValueError, match="model"):
        ControllerConfig(model="3d")
    with pytest.raises(ValueError, match="variant"):
        ControllerConfig.preset("fancy")
    with pytest.raises(ValueError, match="reference"):
        TrackingController(VEH, ControllerConfig.improved(), None, clock=FakeClock())
    with pytest.raises(ValueError, match="period"):
        TrackingController(
            VehicleParams(control_period_s=0.05),
            ControllerConfig.improved(),
            circle,
            clock=FakeClock(),
        )


def test_presets_are_what_the_paper_describes():
    # the improved NMPC is the conventional one plus exactly the paper's three features
    # (terrain-aware model, LM slip estimation, curvature feed-forward), nothing else
    from dataclasses import replace

    conv, imp = ControllerConfig.preset("conventional"), ControllerConfig.preset("improved")
    from trackmpc.control.nmpc.options import InitialGuess

    upgraded = replace(
        conv,
        name="improved",
        model=PredictionModel.TERRAIN,
        slip_estimation=True,
        input_reference=InputReference.CURVATURE,
        initial_guess=InitialGuess.FEEDFORWARD,
    )
    assert upgraded == imp
    assert conv != imp
