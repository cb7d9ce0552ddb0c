"""Reference and measurement edge cases of the controller (closed loop on an Eq. 5 plant).

Sharp corners, the end of the path, starts far off the path or facing backwards, a vehicle held
back (reference re-sync), reversing waypoints (cusps), and the measurement-screen gates that must
neither adopt a faulty sensor nor lock the controller out.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import START_STEPS, ScriptedEstimator, ScriptedOcp
from fakeclock import FakeClock
from trackmpc import (
    ControllerConfig,
    Measurement,
    Reference,
    Status,
    TrackingController,
    VehicleParams,
)
from trackmpc.control.nmpc.ocp import TrackingOcp
from trackmpc.control.supervisor.screen import MeasurementScreen, ScreenConfig
from trackmpc.estimation.lm import LMSlipEstimator
from trackmpc.model.kinematics import Integrator, discrete_step, wrap_angle
from trackmpc.model.slip_map import SlipMap
from trackmpc.reference import InvalidReferenceError

VEH = VehicleParams()
K_PLANT = [0.05, 0.06, 0.04, -0.06, 0.03, 0.02]
SLIP_MAP = SlipMap(track_gauge_m=VEH.track_gauge_m)


def assert_limits(cmds, limit=0.6, inc=0.1):
    """Finite, inside the amplitude limit and one increment from the previous command (from
    rest), on every step -- stops included."""
    u = np.array([[0.0, 0.0]] + [c.u for c in cmds])
    assert np.all(np.isfinite(u))
    assert np.all(np.abs(u) <= limit + 1e-12)
    assert np.all(np.abs(np.diff(u, axis=0)) <= inc + 1e-12)


def corner_waypoints(spacing_m):
    """Two 5 m legs meeting at a 90 deg corner, sampled every ``spacing_m``, no smoothing."""
    xs = np.arange(0.0, 5.0 + 1e-9, spacing_m)
    return [[x, 0.0] for x in xs] + [[5.0, y] for y in xs[1:]]


def end_distance(ref, pose):
    end = ref.sample(ref.end_time_s)
    return math.hypot(pose[0] - float(end.x_m), pose[1] - float(end.y_m))


# ------------------------------------------------------------------ sharp corners


@pytest.mark.parametrize("spacing_m", [1.0, 0.1])
def test_sharp_corner_keeps_commands_bounded_and_the_vehicle_gets_round(spacing_m, closed_loop):
    ref = Reference.from_waypoints(corner_waypoints(spacing_m), 0.4)
    assert np.max(np.abs(ref.curvature_per_m)) > 4.0  # a curvature spike: R < 25 cm
    out = closed_loop(
        TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock()),
        k_true=K_PLANT,
        steps=int(ref.duration_s / 0.1) + 60,
    )
    assert_limits(out["cmd"])
    assert out["cte"].max() < 0.2  # cuts the corner by a hand's width at most
    assert out["cte"][-30:].max() < 0.01  # and is back on the second leg
    assert end_distance(ref, out["pose"][-1]) < 0.05
    assert out["cmd"][-1].status is Status.END_OF_PATH


# ------------------------------------------------------------------ end of path


def test_vehicle_comes_to_rest_at_the_end_of_the_path_and_stays_there(closed_loop):
    ref = Reference.from_shape("straight", 0.4, length_m=4.0)
    n_path = int(ref.duration_s / 0.1)
    ctrl = TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
    out = closed_loop(ctrl, k_true=K_PLANT, steps=n_path + 150)
    assert_limits(out["cmd"])
    statuses = [c.status for c in out["cmd"]]
    assert all(s is Status.END_OF_PATH for s in statuses[n_path + 10 :])
    assert np.all(out["u"][n_path + 20 :] == 0.0)  # exactly at rest, no creeping or hunting
    assert end_distance(ref, out["pose"][-1]) < ctrl.config.end_of_path_tolerance_m
    assert np.ptp(out["pose"][n_path + 20 :, :2], axis=0).max() < 1e-9  # it stays there


def test_a_vehicle_that_lags_at_the_end_still_drives_to_the_end_point(closed_loop):
    ref = Reference.from_shape("straight", 0.4, length_m=3.0)
    ctrl = TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
    out = closed_loop(ctrl, steps=int(ref.duration_s / 0.1) + 100, start_offset=(-1.5, 0.0, 0.0))
    assert_limits(out["cmd"])
    assert end_distance(ref, out["pose"][-1]) < 0.25
    assert out["cmd"][-1].status is Status.END_OF_PATH and np.all(out["u"][-10:] == 0.0)


# ------------------------------------------------------------------ far off the path


def settle_time_s(cte, tol=0.03):
    """Time after which the cross-track error stays below ``tol`` (s)."""
    bad = np.flatnonzero(cte > tol)
    return 0.1 * (bad[-1] + 1) if bad.size else 0.0


@pytest.mark.parametrize(
    "resync,limit_s", [(1.0, 18.0), (None, 35.0)], ids=["resync", "time-indexed"]
)
@pytest.mark.parametrize(
    "offset",
    [(0.0, -3.0, 0.0), (0.0, 0.0, math.pi), (0.0, -3.0, math.pi)],
    ids=["3m-lateral", "facing-backwards", "both"],
)
def test_start_far_off_the_path_or_backwards_converges_within_the_limits(
    offset, resync, limit_s, closed_loop
):
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0)  # offsets point away from the centre
    ctrl = TrackingController(
        VEH, ControllerConfig.improved(resync_distance_m=resync), ref, clock=FakeClock()
    )
    out = closed_loop(ctrl, k_true=K_PLANT, steps=int(ref.duration_s / 0.1), start_offset=offset)
    assert_limits(out["cmd"])
    # measured: 3 m lateral settles in 14 s with the re-sync, 32 s chasing the time-indexed
    # reference; facing backwards (pivot turn first) 11 s either way
    assert settle_time_s(out["cte"]) < limit_s
    if resync is not None and offset[1] != 0.0:
        assert "reference_resynced" in out["cmd"][START_STEPS + 1].faults


def held_then_released(config, hold_steps=60, steps=300):
    """Orchard U-turn; the vehicle is held at the start for ``hold_steps`` (stuck, or waiting for
    an operator) while the controller runs, then released."""
    ref = Reference.from_shape("orchard_rows", 0.4, n_rows=2, row_length_m=3.0, row_spacing_m=3.0)
    ctrl = TrackingController(VEH, config, ref, clock=FakeClock())
    pose = np.zeros(3)
    cmds, cte = [], []
    for k in range(steps):
        cmd = ctrl.step(
            Measurement(
                t_s=0.1 * k,
                x_m=pose[0],
                y_m=pose[1],
                theta_rad=float(wrap_angle(pose[2])),
                v_sl_mps=0.0,
                v_sr_mps=0.0,
            )
        )
        cmds.append(cmd)
        if k >= hold_steps:
            icr = SLIP_MAP.icr(np.zeros(6), cmd.u[0], cmd.u[1])
            pose = discrete_step(pose, cmd.u, icr, 0.1, integrator=Integrator.RK4)
        cte.append(abs(ref.project(pose[0], pose[1])[1]))
    return cmds, np.array(cte)


def test_resync_keeps_a_held_back_vehicle_from_cutting_the_next_turn():
    cmds, cte = held_then_released(ControllerConfig.improved())
    assert_limits(cmds)
    assert cte.max() < 0.03
    assert any("reference_resynced" in c.faults for c in cmds)
    # the oracle: pure time indexing chases the point 2.4 m ahead, across the U-turn
    _, cte_time_indexed = held_then_released(ControllerConfig.improved(resync_distance_m=None))
    assert cte_time_indexed.max() > 0.1


def test_resync_is_inactive_in_normal_tracking(closed_loop):
    ref = Reference.from_shape("figure_eight", 0.4, radius_m=3.0)
    a = closed_loop(
        TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock()), k_true=K_PLANT
    )
    b = closed_loop(
        TrackingController(
            VEH, ControllerConfig.improved(resync_distance_m=None), ref, clock=FakeClock()
        ),
        k_true=K_PLANT,
    )
    np.testing.assert_array_equal(a["u"], b["u"])  # the paper's behaviour, bit for bit


# ------------------------------------------------------------------ reversing waypoints

REVERSING = {
    "collinear": [[0.0, 0.0], [5.0, 0.0], [2.0, 0.0]],
    "overlapping-legs": [[0.0, 0.0], [4.0, 0.0], [5.0, 0.0], [4.0, 0.01], [0.0, 0.01]],
    "u-turn-0.5m": [[0.0, 0.0], [5.0, 0.0], [5.0, 0.5], [2.0, 0.5]],
}


#: What each must give: a cusp the controller refuses (its message names where), or a loop.
REVERSING_OUTCOME = {"collinear": "cusp", "overlapping-legs": "cusp", "u-turn-0.5m": "loop"}


@pytest.mark.parametrize("name", sorted(REVERSING))
def test_reversing_waypoints_are_refused_as_a_cusp_or_become_a_drivable_loop(name, closed_loop):
    """The reference always drives forwards.  Waypoints that double back are refused at
    construction with the reversal point named, or give a forward loop that the vehicle tracks
    within the limits -- never a silent reversal."""
    ref = Reference.from_waypoints(REVERSING[name], 0.4)
    if REVERSING_OUTCOME[name] == "cusp":
        with pytest.raises(InvalidReferenceError, match=r"\(a cusp: the path reverses there\)"):
            TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
        return
    ctrl = TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
    assert np.max(np.abs(np.diff(ref.theta_rad))) < math.radians(170.0)  # a loop, no cusp
    out = closed_loop(ctrl, steps=int(ref.duration_s / 0.1) + 50)
    assert_limits(out["cmd"])
    assert end_distance(ref, out["pose"][-1]) < 0.25


def test_cusp_detection_names_the_reversal_point():
    ref = Reference.from_waypoints(REVERSING["collinear"], 0.4)
    with pytest.raises(InvalidReferenceError, match=r"180 deg at s = 5\.0\d m \(a cusp"):
        TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())


# ------------------------------------------------------------------ screen: gates reopen,
# faults are not adopted


def m(t, x=0.0, y=0.0, th=0.0, pitch=0.0, roll=0.0):
    return Measurement(
        t_s=t,
        x_m=x,
        y_m=y,
        theta_rad=th,
        pitch_rad=pitch,
        roll_rad=roll,
        v_sl_mps=0.3,
        v_sr_mps=0.3,
    )


def test_a_persistent_heading_flip_is_never_adopted_but_the_position_is_used():
    screen = MeasurementScreen(ScreenConfig(), 0.1)
    predicted = np.array([0.0, 0.0, 0.0])
    screen.screen(m(0.0), None)
    for k in range(1, 30):  # antennas swapped: heading + pi for 3 s
        r = screen.screen(m(0.1 * k, x=0.01 * k, th=math.pi), predicted)
        assert "gnss_heading_outlier" in r.faults and not r.heading_measured
        assert r.pose is not None and r.pose[0] == pytest.approx(0.01 * k) and r.pose[2] == 0.0
    r = screen.screen(m(3.0, th=0.01), predicted)  # the flip clears: accepted at once
    assert r.full_fix and not r.faults


def test_a_moderate_heading_step_is_reacquired_after_consistent_samples():
    screen = MeasurementScreen(ScreenConfig(), 0.1)
    screen.screen(m(0.0), None)
    results = [screen.screen(m(0.1 * k, th=0.8), np.zeros(3)) for k in range(1, 6)]
    assert not any(r.full_fix for r in results[:4])
    assert results[4].full_fix and "gnss_reacquired" in results[4].faults


def test_a_bogus_future_timestamp_does_not_lock_the_controller_out(closed_loop):
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0)

    def hook(k, meas):
        return (
            Measurement(
                t_s=1e9,
                x_m=meas.x_m,
                y_m=meas.y_m,
                theta_rad=meas.theta_rad,
                v_sl_mps=meas.v_sl_mps,
                v_sr_mps=meas.v_sr_mps,
            )
            if k == 40
            else meas
        )

    out = closed_loop(
        TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock()),
        steps=120,
        measurement_hook=hook,
    )
    assert_limits(out["cmd"])
    faults = [f for c in out["cmd"][40:50] for f in c.faults]
    assert "timestamp_jump" in faults and "timestamp_resynced" in faults
    statuses = [c.status for c in out["cmd"]][START_STEPS:]  # after the start-up gate
    assert Status.STOPPED not in statuses and Status.STOPPING not in statuses
    assert all(s is Status.OK for s in statuses[50:])
    assert out["cte"].max() < 0.02


def test_a_clock_reset_backwards_is_resynchronised():
    screen = MeasurementScreen(ScreenConfig(), 0.1)
    for k in range(10):
        assert screen.screen(m(100.0 + 0.1 * k), None).fresh
    fresh = [screen.screen(m(0.1 * k), None).fresh for k in range(10)]  # receiver rebooted
    assert fresh == [False] * 4 + [True] * 6


def test_a_real_attitude_change_after_an_imu_outage_is_reaccepted():
    screen = MeasurementScreen(ScreenConfig(), 0.1)
    screen.screen(m(0.0), None)
    nan = math.nan
    for k in range(1, 20):  # IMU out while the vehicle drives onto a 15 deg side slope
        screen.screen(
            Measurement(t_s=0.1 * k, x_m=0, y_m=0, theta_rad=0, pitch_rad=nan, roll_rad=nan), None
        )
    roll = math.radians(15.0)
    results = [screen.screen(m(2.0 + 0.1 * k, roll=roll), None) for k in range(6)]
    assert results[0].attitude is None and "imu_spike" in results[0].faults
    assert results[-1].attitude is not None and results[-1].attitude[1] == pytest.approx(roll)
    spike = screen.screen(m(3.0, roll=roll + 0.3), None)  # and single spikes are still rejected
    assert spike.attitude is None


def test_implausible_positions_are_not_used():
    screen = MeasurementScreen(ScreenConfig(initial_fix_samples=1), 0.1)  # no start-up gate
    r = screen.screen(m(0.0, x=1e300), None)
    assert r.pose is None and "gnss_position_implausible" in r.faults
    assert screen.screen(m(0.1, x=5e5, y=5.3e6), None).pose is not None  # UTM is fine


# ------------------------------------------------------------------ solver fallbacks are bounded


def test_open_loop_fallbacks_are_bounded_in_time_then_stop_then_recover(closed_loop):
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0)
    config = ControllerConfig.improved(fallback_limit_s=1.5)
    ocp = ScriptedOcp(
        TrackingOcp(
            config.ocp,
            SlipMap(track_gauge_m=VEH.track_gauge_m, contact_length_m=VEH.contact_length_m),
        ),
        fail_calls=range(40 - START_STEPS, 80 - START_STEPS),
    )  # steps 40-79 fail
    ctrl = TrackingController(VEH, config, ref, ocp=ocp, clock=FakeClock())
    out = closed_loop(ctrl, steps=130)
    assert_limits(out["cmd"])
    statuses = [c.status for c in out["cmd"]]
    assert statuses[40] is Status.SOLVER_FAILED_PLAN
    assert Status.SOLVER_FAILED_FEEDFORWARD in statuses[40:56]
    assert all(s in (Status.STOPPING, Status.STOPPED) for s in statuses[56:80])
    assert "fallback_limit" in out["cmd"][60].faults
    assert np.all(out["u"][70:80] == 0.0)
    assert statuses[80] is Status.OK and "recovered" in out["cmd"][80].faults
    assert all(s is Status.OK for s in statuses[81:])
    assert out["cte"][90:].max() < 0.03


def test_reset_sanitises_the_last_command():
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0)
    ctrl = TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
    ctrl.reset(last_command=np.array([math.nan, 7.0]))
    cmd = ctrl.step(Measurement(t_s=0.0, x_m=math.nan, y_m=0.0, theta_rad=0.0))
    assert np.all(np.isfinite(cmd.u)) and np.all(np.abs(cmd.u) <= 0.6)
    np.testing.assert_allclose(cmd.u, [0.0, 0.5])  # from [0, 0.6] by one increment


def test_stopping_freezes_the_reference_so_the_vehicle_resumes_where_it_stopped(closed_loop):
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0)
    ctrl = TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
    nan = math.nan

    def hook(k, meas):  # a 6 s GNSS outage: 1 s dead reckoning, then a stop
        return Measurement(t_s=meas.t_s, x_m=nan, y_m=nan, theta_rad=nan) if 40 <= k < 100 else meas

    out = closed_loop(ctrl, steps=160, measurement_hook=hook)
    assert_limits(out["cmd"])
    tau = np.array([c.reference_time_s for c in out["cmd"]])
    assert tau[99] - tau[55] < 0.3  # the clock followed the stopped vehicle, it did not run on
    assert out["cmd"][100].status is Status.OK
    assert out["cte"].max() < 0.03


def test_an_internal_error_stops_within_the_limits_and_tracking_recovers(closed_loop):
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0)
    config = ControllerConfig.improved()
    slip_map = SlipMap(track_gauge_m=VEH.track_gauge_m, contact_length_m=VEH.contact_length_m)
    # a bug that bites on steps 40-59 (an exception nobody catches below the supervisor)
    estimator = ScriptedEstimator(
        LMSlipEstimator(slip_map, config.estimator), range(40 - START_STEPS, 60 - START_STEPS)
    )
    ctrl = TrackingController(VEH, config, ref, estimator=estimator, clock=FakeClock())
    out = closed_loop(ctrl, steps=100)
    assert_limits(out["cmd"])
    assert "internal_error:ZeroDivisionError" in out["cmd"][40].faults
    assert out["cmd"][59].status is Status.STOPPED and np.all(out["u"][50:60] == 0.0)
    assert out["cmd"][60].status is Status.OK and "recovered" in out["cmd"][60].faults


def test_a_failing_solve_observer_does_not_stop_the_vehicle(closed_loop):
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0)

    def observer(*args):
        raise RuntimeError("broken logger")

    out = closed_loop(
        TrackingController(
            VEH, ControllerConfig.improved(), ref, solve_observer=observer, clock=FakeClock()
        ),
        steps=30,
    )
    assert all(
        c.status is Status.OK and "observer_failed" in c.faults for c in out["cmd"][START_STEPS:]
    )
