"""No fault locks the controller out for good: recovery from a wrong pose estimate with healthy
sensors (issue 14), the start-up gate, a heading flipped at start-up, and dead reckoning over the
measurement timestamps.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from conftest import run_closed_loop
from fakeclock import FakeClock
from trackmpc import (
    ControllerConfig,
    Measurement,
    Reference,
    Status,
    TrackingController,
    VehicleParams,
)
from trackmpc.control.supervisor.screen import MeasurementScreen, ScreenConfig
from trackmpc.estimation.lm import LMSlipEstimator, SlipEstimate, StopReason
from trackmpc.model.kinematics import Integrator, discrete_step, wrap_angle
from trackmpc.model.slip_map import SlipMap

VEH = VehicleParams()
#: A bad slip estimate: y_l - y_r = 0.17 m, the model yaws 4x faster than an ideal vehicle.
K_BAD = np.array([0.0, -0.255, 0.0, 0.255, 0.0, 0.0])
#: A heavily loaded vehicle: y_l - y_r = 1.88 m, a yaw-rate gain of 0.36.
K_LOADED = [0.0, 0.6, 0.0, -0.6, 0.0, 0.0]


class BadEstimator(LMSlipEstimator):
    """An LM estimator that starts from, and keeps reporting, the bad estimate K_BAD as a
    converged fit (what a diverged paper-exact estimator left behind)."""

    def reset(self, k=None):
        super().reset(K_BAD if k is None else k)

    def update(self):
        real = super().update()
        if not real.updated:
            return real
        self.k = K_BAD.copy()
        return SlipEstimate(
            k=K_BAD.copy(),
            iterations=5,
            cost=0.5 * real.initial_cost,
            initial_cost=real.initial_cost,
            converged=True,
            reason=StopReason.GRADIENT,
            updated=True,
        )


def lockout_controller(ref):
    config = ControllerConfig.preset("improved-paper-lm")
    slip_map = SlipMap(track_gauge_m=VEH.track_gauge_m, contact_length_m=VEH.contact_length_m)
    estimator = BadEstimator(slip_map, config.estimator)
    estimator.reset()
    return TrackingController(VEH, config, ref, estimator=estimator, clock=FakeClock())


def test_the_lockout_sequence_of_issue_14_recovers_with_healthy_gnss():
    """A bad slip estimate and a near-pivot command (the vehicle starts facing backwards) made the
    prediction yaw 8x faster than the loaded vehicle: the dead-reckoned heading ran away, every
    GNSS heading was rejected as an outlier, the controller stopped (no_usable_pose) and, with
    the dead-reckoned heading frozen ~180 deg from the truth, stayed stopped for good with perfect
    sensors (measured on the code before issue 14: 701 of 717 steps no_usable_pose)."""
    ref = Reference.from_shape("orchard_rows", 0.4, n_rows=2, row_length_m=6.0, row_spacing_m=3.0)
    steps = int(ref.duration_s / 0.1) + 300
    out = run_closed_loop(
        lockout_controller(ref), k_true=K_LOADED, steps=steps, start_offset=(0.0, 0.0, math.pi)
    )
    statuses = [c.status for c in out["cmd"]]
    faults = Counter(f for c in out["cmd"] for f in c.faults)
    assert faults["no_usable_pose"] < 20, faults
    assert statuses.count(Status.STOPPED) < 20
    assert statuses[-1] is Status.END_OF_PATH  # it drove the whole path
    end = ref.sample(ref.end_time_s)
    assert math.hypot(out["pose"][-1][0] - end.x_m, out["pose"][-1][1] - end.y_m) < 0.3


def screen_m(t, x=0.0, y=0.0, th=0.0, v=0.0):
    return Measurement(t_s=t, x_m=x, y_m=y, theta_rad=th, v_sl_mps=v, v_sr_mps=v)


def test_a_wrong_dead_reckoned_heading_is_not_frozen_while_standing_still():
    """Standing still there is no motion to arbitrate: consistent fixes 3 rad from the
    dead-reckoned heading are rejected at first (a flip looks like that) but adopted once the
    dead-reckoned heading's uncertainty has grown past the difference -- it never freezes."""
    cfg = ScreenConfig()
    screen = MeasurementScreen(cfg, 0.1)
    screen.screen(screen_m(0.0), None)
    predicted = np.zeros(3)
    adopted = None
    for k in range(1, 400):
        r = screen.screen(screen_m(0.1 * k, th=3.0), predicted, np.zeros(2))
        if r.full_fix:
            adopted = 0.1 * k
            assert "gnss_reinitialised" in r.faults
            break
    # 3 rad - 90 deg at the least drift rate of 0.1 rad/s: 14.3 s
    expected = (3.0 - cfg.heading_reacquire_max_rad) / cfg.heading_drift_radps
    assert adopted == pytest.approx(expected, abs=0.6)


def test_a_short_flip_while_standing_still_is_not_adopted():
    screen = MeasurementScreen(ScreenConfig(), 0.1)
    screen.screen(screen_m(0.0), None)
    for k in range(1, 31):  # 3 s of antennas swapped, vehicle stopped
        r = screen.screen(screen_m(0.1 * k, th=math.pi), np.zeros(3), np.zeros(2))
        assert not r.full_fix and "gnss_heading_outlier" in r.faults
    assert screen.screen(screen_m(3.1), np.zeros(3), np.zeros(2)).full_fix


def drive_straight(screen, headings, predicted_heading, speed=0.4, x0=0.0):
    """Fixes of a vehicle driving along +x at ``speed`` with the given GNSS headings, screened
    against a dead-reckoned pose on the true position with ``predicted_heading``."""
    results = []
    for i, th in enumerate(headings):
        x = x0 + speed * 0.1 * (i + 1)
        results.append(
            screen.screen(
                screen_m(0.1 * (i + 1), x=x, th=th, v=speed),
                np.array([x, 0.0, predicted_heading]),
                np.full(2, speed),
            )
        )
    return results


def test_driving_a_flipped_heading_disagrees_with_the_course_and_is_never_adopted():
    screen = MeasurementScreen(ScreenConfig(), 0.1)
    screen.screen(screen_m(0.0), None)
    results = drive_straight(screen, [math.pi] * 200, 0.0)
    assert not any(r.full_fix for r in results)
    assert "gnss_heading_course_mismatch" in results[-1].faults
    assert all(r.pose is not None and r.pose[2] == 0.0 for r in results)  # position used


def test_driving_the_course_confirms_gnss_over_a_wrong_dead_reckoned_heading():
    """Moving, the course over ground arbitrates: the GNSS heading agrees with the motion and the
    dead-reckoned heading (pi off) does not, so the pose takes the course at once and the GNSS
    heading is adopted after gate_reacquire_samples consistent fixes."""
    screen = MeasurementScreen(ScreenConfig(), 0.1)
    screen.screen(screen_m(0.0), None)
    results = drive_straight(screen, [0.0] * 10, math.pi)
    first_full = next(i for i, r in enumerate(results) if r.full_fix)
    assert first_full == 4 and "gnss_reinitialised" in results[first_full].faults
    courses = [r for r in results[:first_full] if "heading_from_course" in r.faults]
    assert all(abs(r.pose[2]) < 0.1 for r in courses)


def test_the_first_fix_is_gated_by_the_next_ones():
    cfg = ScreenConfig()
    screen = MeasurementScreen(cfg, 0.1)
    outlier = screen.screen(screen_m(0.0, x=2.0), None)  # multipath on the very first fix
    assert outlier.pose is None and "gnss_initialising" in outlier.faults
    results = [
        screen.screen(screen_m(0.1 * k), None) for k in range(1, cfg.initial_fix_samples + 1)
    ]
    assert [r.full_fix for r in results] == [False] * (cfg.initial_fix_samples - 1) + [True]
    assert results[-1].pose[0] == 0.0


def test_the_controller_holds_still_until_the_first_fixes_agree(closed_loop):
    ref = Reference.from_shape("straight", 0.4, length_m=4.0)

    def hook(k, meas):  # the first fix is 2 m off
        return (
            Measurement(
                t_s=meas.t_s,
                x_m=meas.x_m + 2.0,
                y_m=meas.y_m,
                theta_rad=0.3,
                v_sl_mps=0.0,
                v_sr_mps=0.0,
            )
            if k == 0
            else meas
        )

    out = closed_loop(
        TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock()),
        steps=40,
        measurement_hook=hook,
    )
    n = ScreenConfig().initial_fix_samples
    assert np.all(out["u"][:n] == 0.0)
    first = out["cmd"][n]
    assert first.status is Status.OK and abs(first.predicted_poses[0][0]) < 0.05
    assert out["cte"].max() < 0.01


def test_a_heading_flipped_at_start_up_is_corrected_once_the_vehicle_moves(closed_loop):
    """The dual-antenna heading is flipped for the first 2 s: the start-up gate sees consistent
    (flipped) fixes and adopts them; when the true heading returns it is first rejected (pi
    from the believed heading), the course over ground replaces the believed heading (or the
    grown dead-reckoning uncertainty lets the fixes in), and tracking recovers -- before issue 14
    the flip stayed until reset()."""
    ref = Reference.from_shape("straight", 0.4, length_m=8.0)

    def hook(k, meas):
        if k < 20:
            return Measurement(
                t_s=meas.t_s,
                x_m=meas.x_m,
                y_m=meas.y_m,
                theta_rad=float(wrap_angle(meas.theta_rad + math.pi)),
                v_sl_mps=meas.v_sl_mps,
                v_sr_mps=meas.v_sr_mps,
            )
        return meas

    steps = int(ref.duration_s / 0.1) + 150
    out = closed_loop(
        TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock()),
        steps=steps,
        measurement_hook=hook,
    )
    faults = Counter(f for c in out["cmd"] for f in c.faults)
    assert faults["gnss_heading_outlier"] >= 1  # the true heading, pi from the believed one
    assert faults["gnss_reinitialised"] + faults["heading_from_course"] >= 1
    assert out["cmd"][-1].status is Status.END_OF_PATH
    end = ref.sample(ref.end_time_s)
    assert math.hypot(out["pose"][-1][0] - end.x_m, out["pose"][-1][1] - end.y_m) < 0.3


def test_dead_reckoning_integrates_over_the_measurement_timestamps():
    """A controller called every 0.2 s (a slow loop) during a GNSS outage: the dead-reckoned
    pose advances by the timestamps' 0.2 s, not by the nominal 0.1 s period."""
    ref = Reference.from_shape("straight", 0.4, length_m=20.0)
    ctrl = TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
    slip_map = SlipMap(track_gauge_m=VEH.track_gauge_m)
    pose, u, t, dt = np.zeros(3), np.zeros(2), 0.0, 0.1
    errors = []
    for k in range(120):
        outage = 60 <= k < 65
        nan = math.nan
        meas = Measurement(
            t_s=t,
            x_m=nan if outage else pose[0],
            y_m=nan if outage else pose[1],
            theta_rad=nan if outage else pose[2],
            v_sl_mps=u[0],
            v_sr_mps=u[1],
        )
        cmd = ctrl.step(meas)
        if outage:
            errors.append(abs(cmd.predicted_poses[0][0] - pose[0]))
        if k == 59:
            dt = 0.2  # from here on the loop runs at 5 Hz
        u = cmd.u
        icr = slip_map.icr(np.zeros(6), u[0], u[1])
        pose = discrete_step(pose, u, icr, dt, integrator=Integrator.RK4)
        t += dt
    assert max(errors) < 0.01  # with a fixed 0.1 s step it lagged 4 cm per step


@pytest.mark.parametrize(
    "limit_mps,given,speed,implausible",
    [
        (0.6, None, 2.9, False),  # Table 2's limit: 5 x 0.6 = 3 m/s, as before
        (0.6, None, 3.1, True),
        (2.0, None, 4.0, False),  # a faster vehicle's encoders are not rejected
        (2.0, None, 10.5, True),
        (2.0, 3.0, 4.0, True),  # an explicit limit wins
    ],
)
def test_the_encoder_plausibility_limit_follows_the_track_speed_limit(
    limit_mps, given, speed, implausible
):
    from trackmpc.control.supervisor.screen import PLAUSIBLE_SPEED_FACTOR

    screen = MeasurementScreen(ScreenConfig(max_track_speed_mps=given), 0.1, limit_mps)
    expected = given if given is not None else PLAUSIBLE_SPEED_FACTOR * limit_mps
    assert screen.max_track_speed_mps == expected
    r = screen.screen(screen_m(0.0, v=speed), None)
    assert ("encoder_implausible" in r.faults) is implausible


def test_a_controller_for_a_faster_vehicle_takes_its_encoders():
    """The supervisor hands its own track speed limit to the screen: 4 m/s encoders are
    plausible for tracks limited to 2 m/s, not for Table 2's 0.6 m/s."""
    from fakeclock import FakeClock
    from trackmpc.control.registry import ControllerContext, build_controller
    from trackmpc.model.limits import InputLimits
    from trackmpc.reference import Reference

    ref = Reference.from_shape("straight", 0.4, length_m=5.0)
    for limit, flagged in ((2.0, False), (0.6, True)):
        limits = InputLimits(max_speed_mps=limit, max_increment_mps=0.1)
        context = ControllerContext(vehicle=VEH, reference=ref, limits=limits, clock=FakeClock())
        controller = build_controller("kanayama", context)
        cmd = controller.step(screen_m(0.0, v=4.0))
        assert ("encoder_implausible" in cmd.faults) is flagged
