"""The recommended preset's parts (issue 15): the EKF plugged into the supervisor, delay
compensation, fix-quality gating of the estimator, k's standard deviation in Command."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import START_STEPS, run_closed_loop
from fakeclock import FakeClock
from trackmpc import (
    ControllerConfig,
    Measurement,
    Reference,
    TrackingController,
    VehicleParams,
    check_controller,
)
from trackmpc.analysis.tune.default_spaces import default_space
from trackmpc.control.law import LawOutput
from trackmpc.control.nmpc.config import ErrorFrame
from trackmpc.control.nmpc.presets import PRESETS, adaptive_config
from trackmpc.control.registry import nmpc_config
from trackmpc.control.supervisor.config import SupervisorConfig
from trackmpc.control.supervisor.controller import SupervisedController
from trackmpc.control.supervisor.delay import DelaySource
from trackmpc.errors import InvalidParameterError
from trackmpc.estimation.ekf import EkfConfig, EkfSlipEstimator
from trackmpc.estimation.lm import LMConfig, LMSlipEstimator
from trackmpc.interfaces import FixQuality

VEH = VehicleParams()
K_PLANT = np.array([0.05, 0.06, 0.04, -0.06, 0.03, 0.02])


class RecordingLaw:
    """A law that drives straight at a fixed speed and records the pose it was given."""

    def __init__(self, speed: float = 0.4) -> None:
        self.speed = speed
        self.poses: list[np.ndarray] = []
        self.last_u: list[np.ndarray] = []

    def reset(self) -> None:
        self.poses.clear()
        self.last_u.clear()

    def compute(self, situation):
        self.poses.append(np.array(situation.pose, dtype=float))
        self.last_u.append(np.array(situation.last_u, dtype=float))
        return LawOutput(u=np.array([self.speed, self.speed]))


def supervised(config: SupervisorConfig, law, ref=None) -> SupervisedController:
    ref = ref if ref is not None else Reference.from_shape("straight", 0.4, length_m=20.0)
    limits = ControllerConfig().ocp.limits
    return SupervisedController(VEH, config, ref, law, limits, 0.1, clock=FakeClock())


def straight_measurements(n, speed=0.4, fix=FixQuality.RTK_FIXED):
    return [
        Measurement(
            t_s=0.1 * k,
            x_m=speed * 0.1 * k,
            y_m=0.0,
            theta_rad=0.0,
            v_sl_mps=speed,
            v_sr_mps=speed,
            fix_quality=fix,
        )
        for k in range(n)
    ]


def test_the_preset_is_registered_and_passes_the_controller_check():
    cfg = PRESETS["adaptive"]
    assert cfg.name == "adaptive" and isinstance(cfg.estimator, EkfConfig)
    assert cfg.lever_arm_compensation and cfg.estimator_fix_only
    assert cfg.delay_source is DelaySource.MEASURED  # each fix advanced over its own age
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    controller = TrackingController(VEH, cfg, ref, clock=FakeClock())
    assert isinstance(controller.estimator, EkfSlipEstimator)
    check_controller(controller)


@pytest.mark.parametrize("delay_s", [0.05, 0.15])
def test_delay_compensation_hands_the_law_the_pose_the_command_will_reach(delay_s):
    """Straight with the ideal geometry: the compensated pose is x + u * delay (closed form)
    for the command u in force (rate-limited after the start-up gate's stop)."""
    law = RecordingLaw(0.4)
    ctrl = supervised(SupervisorConfig(delay_compensation_s=delay_s), law)
    ctrl.reset(np.array([0.4, 0.4]))
    for m in straight_measurements(12):
        ctrl.step(m)
    assert len(law.poses) >= 12 - START_STEPS - 1
    x_meas = [0.04 * k for k in range(12)][-len(law.poses) :]
    applied = np.array([u[0] for u in law.last_u])
    assert applied[-1] == pytest.approx(0.4)
    np.testing.assert_allclose(
        [p[0] for p in law.poses], np.array(x_meas) + applied * delay_s, atol=1e-12
    )
    np.testing.assert_allclose([p[1] for p in law.poses], 0.0, atol=1e-12)


def test_without_delay_compensation_the_law_gets_the_measured_pose():
    law = RecordingLaw(0.4)
    ctrl = supervised(SupervisorConfig(), law)
    ctrl.reset(np.array([0.4, 0.4]))
    for m in straight_measurements(8):
        ctrl.step(m)
    x_meas = [0.04 * k for k in range(8)][-len(law.poses) :]
    np.testing.assert_allclose([p[0] for p in law.poses], x_meas, atol=1e-12)


@pytest.mark.parametrize("estimator", [LMConfig(window_samples=5), EkfConfig()])
def test_fix_only_gating_keeps_float_fixes_away_from_the_estimator(estimator):
    """30 steps of RTK float, then RTK fixed: the gated estimator sees no sample until the fix
    is back; the ungated one is fed throughout."""
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    lengths: dict[bool, list[int]] = {True: [], False: []}
    for gate in (True, False):
        ctrl = TrackingController(
            VEH,
            ControllerConfig.improved(
                estimator=estimator, estimator_fix_only=gate, estimator_guard=False
            ),
            ref,
            clock=FakeClock(),
        )

        def hook(k, m, ctrl=ctrl, gate=gate):
            lengths[gate].append(ctrl.estimator.window_length)
            return replace(m, fix_quality=FixQuality.RTK_FLOAT if k < 30 else FixQuality.RTK_FIXED)

        run_closed_loop(ctrl, k_true=K_PLANT, steps=40, measurement_hook=hook)
    assert max(lengths[True][:31]) == 0 and lengths[True][-1] > 0
    assert max(lengths[False][:31]) > 0


def test_the_ekf_reports_the_standard_deviation_of_k_and_the_lm_does_not():
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    # the filter's documented defaults (the preset's tuned random walk lets k move faster)
    ekf = TrackingController(VEH, adaptive_config(estimator=EkfConfig()), ref, clock=FakeClock())
    out = run_closed_loop(ekf, k_true=K_PLANT, steps=60)
    std = out["cmd"][-1].slip_k_std
    assert std.shape == (6,) and np.all(np.isfinite(std)) and np.all(std > 0)
    # the filter learns what a circle identifies best: the spread d = y_l - y_r (the yaw-rate
    # gain), B + (k1 - k3) rho + (k2 - k4) at the circle's turning ratio rho
    u = out["u"][-1]
    rho = float(ekf.slip_map.turning_ratio(u[0], u[1]))
    c = np.array([rho, 1.0, -rho, -1.0, 0.0, 0.0])
    d_std = math.sqrt(c @ ekf.estimator.covariance @ c)
    assert d_std < 0.6 * EkfConfig().initial_k_sigma * np.linalg.norm(c)
    np.testing.assert_allclose(std, ekf.estimator.k_std)
    lm = TrackingController(VEH, ControllerConfig.improved(), ref, clock=FakeClock())
    out = run_closed_loop(lm, k_true=K_PLANT, steps=30)
    assert np.all(np.isnan(out["cmd"][-1].slip_k_std))


def test_the_adaptive_preset_learns_the_slip_and_tracks_an_eq5_plant():
    """Closed loop on the noise-free Eq. 5 plant with known k: with the filter's documented
    noise levels the EKF's k reproduces the plant's ICR at the circle's inputs to millimetres;
    with the preset's tuned ones (a faster random walk and more pose noise, chosen for noisy
    GNSS: the ICR then wanders by about 2 cm) the tracking error still settles at
    millimetres."""
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    no_delay = {"delay_source": DelaySource.ASSUMED, "delay_compensation_s": 0.0}
    for estimator in (EkfConfig(), None):
        extra = {} if estimator is None else {"estimator": estimator}
        ctrl = TrackingController(VEH, adaptive_config(**no_delay, **extra), ref, clock=FakeClock())
        out = run_closed_loop(ctrl, k_true=K_PLANT, steps=300)
        assert float(np.mean(out["cte"][-100:])) < 0.005
        if estimator is not None:
            u = out["u"][-1]
            est = ctrl.slip_map.icr(ctrl.slip_k, u[0], u[1]).as_array()
            true = ctrl.slip_map.icr(K_PLANT, u[0], u[1]).as_array()
            np.testing.assert_allclose(est, true, atol=0.01)


def test_estimator_shortcuts_follow_the_preset_estimator():
    cfg = nmpc_config(
        "adaptive", {"estimator_k_random_walk_sigma": 0.002, "estimator_guard": False}
    )
    assert cfg.estimator.k_random_walk_sigma == 0.002 and cfg.estimator_guard is False
    with pytest.raises(InvalidParameterError, match="estimator_window_samples.*EkfConfig"):
        nmpc_config("adaptive", {"estimator_window_samples": 30})
    assert nmpc_config("improved", {"estimator_window_samples": 30}).estimator.window_samples == 30


def test_the_supervisor_builds_the_estimator_its_config_names():
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    lm = supervised(SupervisorConfig(slip_estimation=True), RecordingLaw(), ref)
    ekf = supervised(
        SupervisorConfig(slip_estimation=True, estimator=EkfConfig()), RecordingLaw(), ref
    )
    assert isinstance(lm.estimator, LMSlipEstimator)
    assert isinstance(ekf.estimator, EkfSlipEstimator)
    with pytest.raises(InvalidParameterError, match="estimator"):
        SupervisorConfig(estimator="ekf")
    with pytest.raises(InvalidParameterError, match="delay_compensation_s"):
        SupervisorConfig(delay_compensation_s=-0.1)
    with pytest.raises(InvalidParameterError, match="delay_compensation_s"):
        SupervisorConfig(delay_compensation_s=math.nan)


def test_the_tune_space_of_adaptive_searches_the_filter_and_the_delay():
    space = default_space("adaptive", "nmpc", PRESETS["adaptive"])
    names = {d.name for d in space.dimensions}
    assert {
        "estimator_k_random_walk_sigma",
        "estimator_pose_process_sigma",
        "delay_compensation_s",
        "q_heading_rtk_fixed",
        "q_contour_rtk_fixed",
        "q_along",
        "lag_weight_far",
        "lag_far_m",
        "lag_weight_saturated",
    } <= names
    assert "estimator_window_samples" not in names
    params = space.params(space.defaults())
    cfg = nmpc_config("adaptive", params)
    assert cfg.estimator == PRESETS["adaptive"].estimator
    assert cfg.delay_compensation_s == PRESETS["adaptive"].delay_compensation_s
    assert cfg.ocp.q_weights_rtk_fixed == PRESETS["adaptive"].ocp.q_weights_rtk_fixed


def test_the_tune_space_searches_the_rtk_fixed_contour_weight_only_where_it_is_its_own():
    """A schedule whose contour (world: x and y) weight differs from the float one searches it
    over a decade either side; one that shares it holds it, so the two move apart only where a
    configuration already has them apart."""
    base = PRESETS["adaptive"]
    dims = {d.name: d for d in default_space("adaptive", "nmpc", base).dimensions}
    contour = dims["q_contour_rtk_fixed"]
    assert (contour.low, contour.high) == pytest.approx((30.0, 3000.0))
    q = base.ocp.q_weights
    shared = replace(base, ocp=replace(base.ocp, q_weights_rtk_fixed=(q[0], q[1], 4.0)))
    space = default_space("adaptive", "nmpc", shared)
    assert "q_contour_rtk_fixed" not in {d.name for d in space.dimensions}
    back = nmpc_config("adaptive", space.params(space.defaults()))
    assert back.ocp.q_weights_rtk_fixed == (q[0], q[1], 4.0)
    world = replace(
        base,
        ocp=replace(
            base.ocp,
            error_frame=ErrorFrame.WORLD,
            lag_weight_far=None,
            lag_weight_saturated=None,
            q_weights=(50.0, 50.0, 56.0),
            q_weights_rtk_fixed=(300.0, 300.0, 60.0),
        ),
    )
    space = default_space("adaptive", "nmpc", world)
    params = space.params({**space.defaults(), "q_contour_rtk_fixed": 120.0})
    assert nmpc_config("adaptive", params).ocp.q_weights_rtk_fixed == (120.0, 120.0, 60.0)


def test_the_tune_space_searches_the_far_lag_weight_and_its_ramp_when_set():
    base = PRESETS["adaptive"]
    cfg = replace(
        base,
        ocp=replace(base.ocp, lag_weight_far=40.0, lag_far_m=0.08, lag_weight_saturated=None),
    )
    space = default_space("adaptive", "nmpc", cfg)
    dims = {d.name: d for d in space.dimensions}
    assert (dims["lag_weight_far"].low, dims["lag_weight_far"].high) == pytest.approx((4.0, 400.0))
    assert (dims["lag_far_m"].low, dims["lag_far_m"].high) == (0.02, 0.5)
    back = nmpc_config("adaptive", space.params(space.defaults()))
    assert (back.ocp.lag_weight_far, back.ocp.lag_far_m) == (40.0, 0.08)
    assert "lag_weight_saturated" not in dims  # None: the one far weight
    twin = replace(base, ocp=replace(base.ocp, lag_weight_far=40.0, lag_weight_saturated=90.0))
    dims = {d.name: d for d in default_space("adaptive", "nmpc", twin).dimensions}
    assert (dims["lag_weight_saturated"].low, dims["lag_weight_saturated"].high) == (
        pytest.approx((9.0, 900.0))
    )
    plain = replace(base, ocp=replace(base.ocp, lag_weight_far=None, lag_weight_saturated=None))
    assert "lag_far_m" not in {d.name for d in default_space("adaptive", "nmpc", plain).dimensions}


def test_the_shipped_preset_is_the_tune_studys_best_trial():
    """docs/tuning/adaptive/preset.yaml is what `trackmpc tune adaptive` wrote; the preset in
    the code must be exactly that trial (README: the study reproduces the preset) with the
    choices made after it (docs/tuning.md): each fix's measured age instead of the assumed
    delay, which stays as the age used until a fix with an epoch time arrives ("Measured
    delay"), the lag weights ("Lag and contour", "Far behind", "Saturated drives") and the
    RTK-fixed position and heading weights the study did not search ("RTK-fixed weights")."""
    from pathlib import Path

    from trackmpc.analysis.tune import load_preset

    path = Path(__file__).resolve().parents[2] / "docs" / "tuning" / "adaptive" / "preset.yaml"
    choice = load_preset(path)
    assert choice.name == "adaptive"
    trial = nmpc_config("adaptive", choice.params)
    assert trial.delay_source is DelaySource.ASSUMED and trial.delay_compensation_s > 0.0
    q, q_fixed = trial.ocp.q_weights, trial.ocp.q_weights_rtk_fixed
    assert trial.ocp.error_frame is ErrorFrame.WORLD and q[0] == q[1] and q_fixed is not None
    assert q_fixed[:2] == q[:2]  # the study searched the RTK-fixed heading weight alone
    measured = replace(
        trial,
        delay_source=DelaySource.MEASURED,
        delay_compensation_s=0.0,
        assumed_fix_age_s=trial.delay_compensation_s,
        ocp=replace(
            trial.ocp,
            error_frame=ErrorFrame.PATH,
            q_weights=(2.0, q[1], q[2]),
            q_weights_rtk_fixed=(2.0, 300.0, 60.0),
            lag_weight_far=20.0,
            lag_far_m=0.05,
            lag_weight_saturated=300.0,
        ),
    )
    assert measured == PRESETS["adaptive"]


# ------------------------------------------------------------------ offset-free tracking


def test_the_offset_integral_follows_its_difference_equation():
    from trackmpc.control.nmpc.offset import LateralOffsetIntegrator

    integ = LateralOffsetIntegrator(0.5, 0.15, 0.3)
    s = 0.0
    for _ in range(5):  # a steady 4 cm right of the path: s_{k+1} = s_k - k Ts e
        s -= 0.5 * 0.1 * (-0.04)
        assert integ.update(-0.04, True, 0.1) == pytest.approx(s)
    held = integ.offset_m
    assert integ.update(-0.04, False, 0.1) == held  # a float fix is not integrated
    assert integ.update(-0.5, True, 0.1) == held  # nor a transient beyond 0.3 m
    assert integ.update(math.nan, True, 0.1) == held
    for _ in range(1000):
        integ.update(-0.1, True, 0.1)
    assert integ.offset_m == pytest.approx(0.15)  # clipped to the limit
    integ.reset()
    assert integ.offset_m == 0.0


def test_shift_moves_points_along_the_left_normal():
    from trackmpc.control.nmpc.offset import shift_laterally

    x, y = shift_laterally(
        np.array([0.0, 1.0]), np.array([0.0, 0.0]), np.array([0.0, 0.5 * math.pi]), 0.1
    )
    np.testing.assert_allclose(x, [0.0, 0.9], atol=1e-15)
    np.testing.assert_allclose(y, [0.1, 0.0], atol=1e-15)


def _drifting_row(gain, steps=500):
    """A straight row on the ideal-geometry plant with a steady drift of 1 cm/s to the right
    (a cross-slope the model does not know); returns the signed cross-track error per step."""
    from trackmpc.model.kinematics import ICR, Integrator, discrete_step

    ref = Reference.from_shape("straight", 0.4, length_m=80.0)
    cfg = adaptive_config(
        offset_integral_gain_per_s=gain,
        delay_source=DelaySource.ASSUMED,
        delay_compensation_s=0.0,
        slip_estimation=False,
    )
    ctrl = TrackingController(VEH, cfg, ref, clock=FakeClock())
    icr = ICR.ideal(VEH.track_gauge_m)
    pose, u, out = np.zeros(3), np.zeros(2), []
    for k in range(steps):
        cmd = ctrl.step(
            Measurement(
                t_s=0.1 * k,
                x_m=pose[0],
                y_m=pose[1],
                theta_rad=pose[2],
                v_sl_mps=u[0],
                v_sr_mps=u[1],
            )
        )
        u = cmd.u
        for _ in range(10):
            pose = discrete_step(pose, u, icr, 0.01, integrator=Integrator.RK4)
            pose[1] -= 0.01 * 0.01  # the drift: 1 cm/s in -y
        out.append(pose[1])
    return np.array(out)


def test_offset_free_tracking_removes_the_steady_offset_of_a_drift():
    without = _drifting_row(0.0)
    with_integral = _drifting_row(0.5)
    # without the integral a steady offset to the right remains (the NMPC's proportional
    # answer to the drift); with it the offset decays towards zero
    assert np.mean(without[-100:]) < -0.003
    assert abs(np.mean(with_integral[-100:])) < 0.25 * abs(np.mean(without[-100:]))


def test_the_ekf_restart_keeps_what_it_learnt_of_k():
    est = EkfSlipEstimator()
    from trackmpc.estimation.lm import SlipSample

    for i in range(30):
        est.add_sample(
            SlipSample(0.1 * i, np.array([0.04 * i, 0.0, 0.0]), np.array([0.4, 0.4]), 0.0, 0.0)
        )
    cov, k = est.covariance, est.k
    est.restart()
    np.testing.assert_array_equal(est.covariance, cov)
    np.testing.assert_array_equal(est.k, k)
    assert est.add_sample(
        SlipSample(100.0, np.array([5.0, 0.0, 0.0]), np.array([0.4, 0.4]), 0.0, 0.0)
    )
    np.testing.assert_array_equal(est.pose, [5.0, 0.0, 0.0])  # a new time base, a new pose


def test_a_fix_quality_given_as_text_counts_like_the_enum():
    from trackmpc.control.supervisor.pose_input import rtk_fixed as _rtk_fixed

    base = Measurement(t_s=0.0, x_m=0.0, y_m=0.0, theta_rad=0.0)
    assert _rtk_fixed(base) and _rtk_fixed(replace(base, fix_quality="rtk_fixed"))
    assert not _rtk_fixed(replace(base, fix_quality="rtk_float"))
    assert not _rtk_fixed(replace(base, fix_quality="no-such-quality"))


def test_reference_advance_hands_the_law_a_later_reference_time():
    law_now, law_later = RecordingLaw(0.4), RecordingLaw(0.4)
    times: dict[str, list[float]] = {"now": [], "later": []}
    for key, law, cfg in (
        ("now", law_now, SupervisorConfig()),
        ("later", law_later, SupervisorConfig(reference_advance_s=0.037)),
    ):
        original = law.compute

        def compute(situation, original=original, key=key):
            times[key].append(situation.tau_s)
            return original(situation)

        law.compute = compute
        ctrl = supervised(cfg, law)
        ctrl.reset(np.array([0.4, 0.4]))
        for m in straight_measurements(8):
            ctrl.step(m)
    assert len(times["now"]) == len(times["later"]) > 0
    np.testing.assert_allclose(np.array(times["later"]) - times["now"], 0.037, atol=1e-12)


# ------------------------------------------------------------------ weights on fix quality


def _law_parameters(cfg, ref, pose, tau_s, rtk_fixed, steps=1, encoder_mps=None):
    """The OCP parameters of the last of ``steps`` law steps of ``cfg`` from ``pose`` at
    reference time ``tau_s`` (the command 0.4 m/s per track, the encoders reading
    ``encoder_mps``, unknown by default)."""
    from trackmpc.control.law import Situation

    seen = []
    ctrl = TrackingController(
        VEH, cfg, ref, clock=FakeClock(), solve_observer=lambda p, g, s: seen.append(p)
    )
    situation = Situation(
        pose=np.asarray(pose, dtype=float),
        attitude=np.zeros(2),
        tau_s=tau_s,
        last_u=np.array([0.4, 0.4]),
        slip_k=np.zeros(6),
        dead_reckoning=False,
        deadline_at_s=math.inf,
        rtk_fixed=rtk_fixed,
        encoder_mps=np.full(2, math.nan) if encoder_mps is None else np.asarray(encoder_mps),
    )
    for _ in range(steps):
        ctrl.law.compute(situation)
    return ctrl, seen[-1]


@pytest.mark.parametrize("rtk_fixed", [True, False])
def test_the_law_solves_with_the_rtk_fixed_weights_only_on_a_fixed_step(rtk_fixed):
    """q_weights_rtk_fixed reaches the OCP exactly on the steps whose fix is RTK fixed; the
    other steps keep q_weights (the OCP's cost with a step's own Q: test_ocp.py)."""

    from trackmpc.control.nmpc.config import OcpConfig

    cfg = ControllerConfig(ocp=OcpConfig(q_weights_rtk_fixed=(50.0, 50.0, 30.0)))
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    r = ref.sample(1.0)
    pose = [float(r.x_m), float(r.y_m) + 0.05, float(r.theta_rad)]
    ctrl, params = _law_parameters(cfg, ref, pose, 1.0, rtk_fixed)
    assert params.q_weights == ((50.0, 50.0, 30.0) if rtk_fixed else None)
    # the flat vector ends with diag(Q), R, S, the two slack weights and the two limits
    assert ctrl.law.ocp.pack(params)[-11:-8].tolist() == (
        [50.0, 50.0, 30.0] if rtk_fixed else list(cfg.ocp.q_weights)
    )


# ------------------------------------------------------------------ lag weight when far behind


@pytest.mark.parametrize(
    ("lag_m", "expected_lag_weight"),
    # lag_far_m = 0.1: the scheduled weight (2) up to 0.1 m, linear to 50 at 0.2 m, 50 beyond;
    # ahead of the reference point counts like behind
    [(0.0, None), (-0.09, None), (-0.15, 26.0), (0.15, 26.0), (-0.2, 50.0), (-0.6, 50.0)],
)
def test_the_lag_weight_ramps_to_the_far_weight_with_the_distance_along_the_path(
    lag_m, expected_lag_weight
):
    """lag_weight_far replaces the lag weight (q_weights[0] in the path frame) once the pose is
    more than lag_far_m along the reference heading from the tracked point; the contour and
    heading weights stay the step's (here the RTK-fixed ones)."""
    from trackmpc.control.nmpc.config import OcpConfig

    ocp = OcpConfig(
        error_frame=ErrorFrame.PATH,
        q_weights=(2.0, 50.0, 60.0),
        q_weights_rtk_fixed=(2.0, 50.0, 4.0),
        lag_weight_far=50.0,
        lag_far_m=0.1,
    )
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    r = ref.sample(2.0)
    th = float(r.theta_rad)
    # displaced along the reference heading by lag_m and 3 cm across it (the across part must
    # not count)
    x = float(r.x_m) + lag_m * math.cos(th) - 0.03 * math.sin(th)
    y = float(r.y_m) + lag_m * math.sin(th) + 0.03 * math.cos(th)
    _, params = _law_parameters(ControllerConfig(ocp=ocp), ref, [x, y, th], 2.0, True)
    q = params.q_weights
    if expected_lag_weight is None:
        assert q == (2.0, 50.0, 4.0)
    else:
        assert q[1:] == (50.0, 4.0)
        assert q[0] == pytest.approx(expected_lag_weight, abs=1e-9)


@pytest.mark.parametrize(("gap_mps", "saturated"), [(0.4, True), (0.2, False), (-0.4, False)])
def test_the_far_lag_weight_has_a_saturated_twin(gap_mps, saturated):
    """lag_weight_saturated is the far weight once the encoders have trailed the command by more
    than saturation_gap_mps (0.3 m/s) over the window (0.5 s = 5 steps); a smaller gap, a drive
    faster than its command, or a window not yet full keeps lag_weight_far.  20 cm behind is
    past the ramp's end, so the lag weight is the far weight itself."""
    from trackmpc.control.nmpc.config import OcpConfig

    ocp = OcpConfig(
        error_frame=ErrorFrame.PATH,
        q_weights=(2.0, 50.0, 56.0),
        q_weights_rtk_fixed=(2.0, 300.0, 60.0),
        lag_weight_far=20.0,
        lag_weight_saturated=300.0,
        lag_far_m=0.05,
    )
    cfg = ControllerConfig(ocp=ocp)
    ref = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)
    r = ref.sample(2.0)
    th = float(r.theta_rad)
    pose = [float(r.x_m) - 0.2 * math.cos(th), float(r.y_m) - 0.2 * math.sin(th), th]
    encoders = [0.4 - gap_mps, 0.4]
    _, params = _law_parameters(cfg, ref, pose, 2.0, True, steps=4, encoder_mps=encoders)
    assert params.q_weights == pytest.approx((20.0, 300.0, 60.0))
    ctrl, params = _law_parameters(cfg, ref, pose, 2.0, True, steps=5, encoder_mps=encoders)
    assert params.q_weights == pytest.approx((300.0 if saturated else 20.0, 300.0, 60.0))
    ctrl.law.reset()
    assert not ctrl.law.drives.saturated
    with pytest.raises(InvalidParameterError, match="lag_weight_saturated"):
        OcpConfig(error_frame=ErrorFrame.PATH, lag_weight_saturated=50.0)


def test_a_far_lag_weight_needs_the_path_frame():
    from trackmpc.control.nmpc.config import OcpConfig

    with pytest.raises(InvalidParameterError, match="lag_weight_far"):
        OcpConfig(lag_weight_far=50.0)
