"""Supervision beyond the sensors (issue 14): tracking loss and the slip-estimate divergence
guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import START_STEPS, run_closed_loop
from fakeclock import FakeClock
from trackmpc import (
    ControllerConfig,
    Measurement,
    Reference,
    Status,
    TrackingController,
    VehicleParams,
)
from trackmpc.control.supervisor.tracking_loss import (
    TrackingLossMonitor,
    TrackingLossReaction,
    slow_down,
)
from trackmpc.estimation.guard import estimate_problem, fallback_estimate, path_turning_ratio
from trackmpc.estimation.lm import LMSlipEstimator, SlipEstimate, SlipSample, StopReason, WindowData
from trackmpc.model.kinematics import Integrator, discrete_step
from trackmpc.model.slip_map import SlipMap

VEH = VehicleParams()
SLIP_MAP = SlipMap(
    track_gauge_m=VEH.track_gauge_m, contact_length_m=VEH.contact_length_m, max_yaw_rate_gain=1.0
)
K_PLANT = np.array([0.05, 0.06, 0.04, -0.06, 0.03, 0.02])


# ------------------------------------------------------------------ tracking loss


def test_path_errors_are_the_cross_track_and_heading_error_at_the_closest_point():
    ref = Reference.from_shape("straight", 0.4, length_m=10.0)
    monitor = TrackingLossMonitor(ref, 1.0, 0.5 * math.pi, 2.0, 5.0)
    cross, heading = monitor.errors(np.array([4.0, 0.5, 0.2]), 5.0)
    assert cross == pytest.approx(0.5) and heading == pytest.approx(0.2)
    cross, heading = monitor.errors(np.array([4.0, -3.0, math.pi - 0.1]), 5.0)
    assert cross == pytest.approx(-3.0) and heading == pytest.approx(math.pi - 0.1)


def test_slow_down_keeps_the_turning_ratio():
    u = slow_down(np.array([0.6, 0.3]), 0.2)
    np.testing.assert_allclose(u, [0.2, 0.1])
    np.testing.assert_array_equal(slow_down(np.array([0.1, -0.15]), 0.2), [0.1, -0.15])


def lateral_start(reaction, steps=200, **overrides):
    """A straight path, the vehicle starting 3 m to its right (re-sync off: pure pursuit of the
    timed reference)."""
    ref = Reference.from_shape("straight", 0.4, length_m=20.0)
    config = ControllerConfig.improved(
        tracking_loss_reaction=reaction, resync_distance_m=None, **overrides
    )
    return run_closed_loop(
        TrackingController(VEH, config, ref, clock=FakeClock()),
        k_true=K_PLANT,
        steps=steps,
        start_offset=(0.0, -3.0, 0.0),
    )


def test_tracking_loss_is_reported_after_the_configured_time_and_clears_on_the_path():
    out = lateral_start(TrackingLossReaction.CONTINUE)
    statuses = [c.status for c in out["cmd"]]
    lost = [i for i, c in enumerate(out["cmd"]) if "tracking_lost" in c.faults]
    assert lost[0] == START_STEPS + 19  # 2 s of 20 steps beyond 1 m from the first pose on
    assert all(statuses[i] is Status.TRACKING_LOST for i in lost)
    assert lost == list(range(lost[0], lost[-1] + 1))  # until it is within the bounds again
    assert out["cte"][lost[-1] - 1] > 0.9 and statuses[-1] is Status.OK
    # the oracle: "continue" only reports -- the commands are those of a controller whose
    # bounds are never exceeded
    quiet = lateral_start(TrackingLossReaction.CONTINUE, tracking_loss_cross_track_m=100.0)
    np.testing.assert_array_equal(out["u"], quiet["u"])
    assert all(c.status is Status.OK for c in quiet["cmd"][START_STEPS:])


def test_slow_down_caps_the_track_speeds_while_lost():
    out = lateral_start(TrackingLossReaction.SLOW_DOWN)
    lost = np.flatnonzero(["tracking_lost" in c.faults for c in out["cmd"]])
    assert lost.size > 10
    # down to 0.2 m/s within the increment limit (0.1 m/s per step from 0.6), then held there
    assert np.max(np.abs(out["u"][lost[4:]])) <= 0.2 + 1e-12
    assert out["cmd"][-1].status is Status.OK and out["cte"][-1] < 1.0  # regained


def test_stop_holds_the_vehicle_while_lost_and_resumes_when_the_pose_is_back():
    """A GNSS bias of 2 m (re-acquired by the gate: consistent fixes) makes the pose estimate
    leave the path; the controller stops.  When the bias goes, the true fixes re-initialise the
    pose, the errors are back inside the bounds and tracking resumes."""
    ref = Reference.from_shape("straight", 0.4, length_m=20.0)
    config = ControllerConfig.improved(tracking_loss_reaction=TrackingLossReaction.STOP)

    def hook(k, meas):
        return (
            Measurement(
                t_s=meas.t_s,
                x_m=meas.x_m,
                y_m=meas.y_m + 2.0,
                theta_rad=meas.theta_rad,
                v_sl_mps=meas.v_sl_mps,
                v_sr_mps=meas.v_sr_mps,
            )
            if 30 <= k < 90
            else meas
        )

    out = run_closed_loop(
        TrackingController(VEH, config, ref, clock=FakeClock()),
        k_true=K_PLANT,
        steps=200,
        measurement_hook=hook,
    )
    statuses = [c.status for c in out["cmd"]]
    assert "tracking_lost" in out["cmd"][60].faults
    assert statuses[80] is Status.STOPPED and np.all(out["u"][70:90] == 0.0)
    resumed = next(i for i in range(90, 200) if statuses[i] is Status.OK)
    assert resumed < 100 and "recovered" in out["cmd"][resumed].faults
    assert statuses[-1] is Status.OK and out["cte"].max() < 0.6


# ------------------------------------------------------------------ divergence guard


def window_of(k, u_left, u_right, seed=0, n=20):
    """A window of n noise-free-ish samples of an Eq. 5 vehicle with geometry k."""
    rng = np.random.default_rng(seed)
    pose = np.zeros(3)
    samples = [SlipSample(0.0, pose.copy(), np.array([u_left, u_right]))]
    for i in range(1, n):
        u = np.array([u_left, u_right])
        icr = SLIP_MAP.icr(k, u[0], u[1])
        for _ in range(10):
            pose = discrete_step(pose, u, icr, 0.01, integrator=Integrator.RK4)
        noisy = pose + rng.normal(0.0, [0.005, 0.005, 0.002])
        samples.append(SlipSample(0.1 * i, noisy, u))
    return WindowData.from_samples(samples)


def estimate(k, cost=1.0, initial=2.0):
    return SlipEstimate(
        k=np.asarray(k, float),
        iterations=5,
        cost=cost,
        initial_cost=initial,
        converged=True,
        reason=StopReason.GRADIENT,
        updated=True,
    )


GUARD = {"max_slip_parameter": 2.0, "turning_ratio": 0.34, "yaw_rate_tolerance_radps": 0.02}


def test_the_guard_accepts_the_true_geometry_and_names_each_problem():
    window = window_of(K_PLANT, 0.3, 0.45)
    assert estimate_problem(SLIP_MAP, estimate(K_PLANT), window, **GUARD) is None
    assert estimate_problem(SLIP_MAP, estimate(np.full(6, np.nan)), window, **GUARD) == "nonfinite"
    assert estimate_problem(SLIP_MAP, estimate(np.full(6, 3.0)), window, **GUARD) == "too_large"
    assert (
        estimate_problem(SLIP_MAP, estimate(K_PLANT, cost=3.0), window, **GUARD) == "cost_increased"
    )
    # 4x the ideal yaw rate: outside the yaw-rate gain bound
    k_fast = [0.0, -0.255, 0.0, 0.255, 0.0, 0.0]
    assert estimate_problem(SLIP_MAP, estimate(k_fast), window, **GUARD) == "nonphysical"
    # physical in this right turn (rho = 0.2), but 1.2 m of x_c in the path's left turns
    # (rho = -0.34; measured on paper-sim)
    k_extrapolates = [0.0, 0.0, 0.0, 0.0, -1.85, 0.54]
    right_turn = window_of(np.zeros(6), 0.45, 0.3)
    assert SLIP_MAP.is_physical(k_extrapolates, [0.45], [0.3])
    assert (
        estimate_problem(SLIP_MAP, estimate(k_extrapolates), right_turn, **GUARD) == "nonphysical"
    )
    # physical, but the vehicle turned 25 % slower than this geometry says
    k_wide = [0.0, 0.12, 0.0, -0.12, 0.0, 0.0]
    assert (
        estimate_problem(SLIP_MAP, estimate(k_wide), window_of(np.zeros(6), 0.3, 0.45), **GUARD)
        == "yaw_rate_disagrees"
    )


def test_the_guard_falls_back_to_the_last_good_estimate_or_the_prior():
    window = window_of(K_PLANT, 0.3, 0.45)
    np.testing.assert_array_equal(
        fallback_estimate(
            SLIP_MAP, K_PLANT, window, turning_ratio=0.34, yaw_rate_tolerance_radps=0.02
        ),
        K_PLANT,
    )
    contradicted = [0.0, 0.2, 0.0, -0.2, 0.0, 0.0]  # the window shows a faster turn
    np.testing.assert_array_equal(
        fallback_estimate(
            SLIP_MAP, contradicted, window, turning_ratio=0.34, yaw_rate_tolerance_radps=0.02
        ),
        np.zeros(6),
    )


def test_path_turning_ratio():
    assert path_turning_ratio(np.array([0.0, 1.0 / 1.5, -0.2]), 0.68) == pytest.approx(0.34)
    assert path_turning_ratio(np.zeros(5), 0.68) == 0.1
    assert path_turning_ratio(np.array([10.0]), 0.68) == 1.0


class WildEstimator(LMSlipEstimator):
    """Reports a wild but 'converged' fit on every update."""

    WILD = np.array([1.7, -0.14, 0.9, -0.45, 0.2, 0.12])  # the paper-exact LM's, paper-sim

    def update(self):
        real = super().update()
        if not real.updated:
            return real
        self.k = self.WILD.copy()
        return estimate(self.WILD, cost=0.5 * real.initial_cost, initial=real.initial_cost)


def test_a_diverging_estimate_never_reaches_the_model():
    ref = Reference.from_shape("orchard_rows", 0.4, n_rows=2, row_length_m=5.0, row_spacing_m=3.0)
    config = ControllerConfig.preset("improved-paper-lm", estimator_guard=True)
    slip_map = SlipMap(track_gauge_m=VEH.track_gauge_m, contact_length_m=VEH.contact_length_m)
    ctrl = TrackingController(
        VEH, config, ref, estimator=WildEstimator(slip_map, config.estimator), clock=FakeClock()
    )
    out = run_closed_loop(ctrl, k_true=K_PLANT, steps=int(ref.duration_s / 0.1) + 30)
    used = np.array([c.slip_k for c in out["cmd"]])
    assert not np.any(np.all(used == WildEstimator.WILD, axis=1))
    assert any("estimator_diverged" in c.faults for c in out["cmd"])
    assert out["cte"].max() < 0.1
