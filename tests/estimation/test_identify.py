"""Offline slip identification, validated on logs whose true slip map is known.

The plant (conftest.eq5_log) is in the Eq. 5 family with a known k, so the fit must recover it:
exactly without noise, and within its stated error bars (3 bootstrap standard errors) with RTK-like
noise.  Oracle for the optimiser and the Jacobian: scipy.optimize.least_squares with a
finite-difference Jacobian on the same residual.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize

from eq5_plant import eq5_log
from trackmpc.estimation.identify import (
    ErrorBars,
    IdentifyConfig,
    batch_residual,
    identify_slip,
    log_windows,
)
from trackmpc.estimation.lm import LMConfig, LMSlipEstimator
from trackmpc.estimation.prior import load_prior, prior_to_yaml
from trackmpc.io.runlog import RunLog
from trackmpc.model.slip_map import SlipMap
from trackmpc.plots.identification import fit_figure

K_TRUE = np.array([0.05, 0.08, -0.04, -0.06, 0.02, 0.03])
K_OTHER = np.array([0.10, 0.12, -0.08, -0.10, 0.05, 0.06])  # a heavier payload, softer soil


@pytest.fixture(scope="module")
def noisy_logs():
    return [eq5_log(K_TRUE, duration_s=300.0, seed=seed) for seed in range(3)]


def test_noise_free_log_gives_the_true_k():
    log = eq5_log(
        K_TRUE, duration_s=120.0, position_sigma_m=0, heading_sigma_rad=0, imu_sigma_rad=0
    )
    fit = identify_slip(
        log, IdentifyConfig(bootstrap_samples=0, error_bars=ErrorBars.JACOBIAN)
    ).overall
    np.testing.assert_allclose(fit.k, K_TRUE, atol=1e-5)
    assert fit.converged and fit.rms_position_m < 1e-5
    assert fit.ideal_rms_position_m > 100 * fit.rms_position_m


def test_noisy_logs_recover_k_within_the_stated_error_bars(noisy_logs):
    for log in noisy_logs:
        fit = identify_slip(log).overall
        z = (fit.k - K_TRUE) / fit.std
        assert np.all(np.abs(z) <= 3.0), z
        assert np.all(fit.ci_low <= fit.k) and np.all(fit.k <= fit.ci_high)
        # the error bars are informative: a few millimetres, not the size of k itself
        assert np.all(fit.std < 0.02), fit.std
        # windows are correlated inside, so the bootstrap is wider than the iid Jacobian bars
        assert np.all(fit.bootstrap_std > fit.jacobian_std)
        assert fit.rms_position_m < fit.ideal_rms_position_m


def test_optimum_and_jacobian_match_scipy_with_finite_differences(noisy_logs):
    log = noisy_logs[0]
    # the k fit alone (the speed scale is a profile over this fit)
    config = IdentifyConfig(bootstrap_samples=0, error_bars=ErrorBars.JACOBIAN, speed_scale=False)
    fit = identify_slip(log, config).overall
    estimator = LMSlipEstimator(SlipMap(), LMConfig(window_samples=config.window_samples))
    windows = [w for w, _ in log_windows(log, config.window_samples, estimator)]
    assert len(windows) == fit.windows
    oracle = optimize.least_squares(
        lambda k: batch_residual(estimator, windows, k),
        np.full(6, 0.01),
        jac="3-point",
        method="lm",
    )
    np.testing.assert_allclose(fit.k, oracle.x, atol=1e-6)
    r = oracle.fun
    s2 = r @ r / (r.size - 6)
    cov = s2 * np.linalg.inv(oracle.jac.T @ oracle.jac)
    np.testing.assert_allclose(fit.jacobian_std, np.sqrt(np.diag(cov)), rtol=1e-3)


def test_exact_encoders_give_a_speed_scale_of_one(noisy_logs):
    """Within half a percent (the resolution asked of it: a few percent of longitudinal slip).
    The profile interval is narrower than that (0.3 %): like the Jacobian error bars it does not
    see the noise of each window's first pose, which the residual takes as exact."""
    config = IdentifyConfig(bootstrap_samples=0, error_bars="jacobian")
    for log in noisy_logs[:2]:
        result = identify_slip(log, config)
        assert abs(result.speed_scale - 1.0) < 0.005


def test_segments_are_fitted_separately():
    a = eq5_log(K_TRUE, duration_s=200.0, seed=5, segment="50kg")
    b = eq5_log(K_OTHER, duration_s=200.0, seed=6, segment="100kg")
    cols = {name: np.concatenate([a.columns[name], b.columns[name]]) for name in a.columns}
    log = RunLog(cols, {})
    result = identify_slip(log)
    assert set(result.segments) == {"50kg", "100kg"}
    for label, k in (("50kg", K_TRUE), ("100kg", K_OTHER)):
        fit = result.segments[label]
        assert np.all(np.abs(fit.k - k) <= 3 * fit.std), (label, fit.k, fit.std)
    # the windows straddling the change of label are not used
    assert (
        result.segments["50kg"].windows + result.segments["100kg"].windows == result.overall.windows
    )
    with pytest.raises(ValueError, match="labels"):
        identify_slip(log, labels="no_such_column")


def test_prior_yaml_round_trip_and_figure(noisy_logs, tmp_path):
    log = noisy_logs[1]
    result = identify_slip(log, IdentifyConfig(bootstrap_samples=200))
    path = tmp_path / "slip_prior.yaml"
    text = prior_to_yaml(result, path)
    prior = load_prior(path)
    np.testing.assert_array_equal(prior.k, result.overall.k)
    np.testing.assert_array_equal(prior.std, result.overall.std)
    assert load_prior(text).document["source"]["scenario"] == "eq5-plant"
    with pytest.raises(ValueError, match="format"):
        load_prior("format: something-else\nk: [0]\n")
    fig = fit_figure(result, log)
    assert len(fig.axes) == 3
    fig.savefig(tmp_path / "fit.png")
    assert (tmp_path / "fit.png").stat().st_size > 10_000


def test_too_few_windows_is_an_error():
    log = eq5_log(K_TRUE, duration_s=4.0)
    with pytest.raises(ValueError, match="usable windows"):
        identify_slip(log)
    with pytest.raises(ValueError, match="error_bars"):
        IdentifyConfig(bootstrap_samples=0)


def test_simulated_run_is_fitted_better_than_the_ideal_geometry():
    """The simulator's kinematic plant is outside the Eq. 5 family: no true k, but a better fit."""
    from trackmpc.scenario.run import run

    log = run("paper-sim", duration_s=60).log
    fit = identify_slip(log, IdentifyConfig(window_samples=20)).overall
    assert fit.rms_position_m < fit.ideal_rms_position_m
    assert fit.rms_heading_rad < fit.ideal_rms_heading_rad


@pytest.mark.parametrize("name", ["adaptive", "improved", "conventional", "kanayama"])
def test_a_prior_starts_every_slip_estimator_lm_and_ekf(name):
    """apply_prior goes through the estimator protocol: the EKF of the recommended preset takes
    k as the LM window does; a controller without an estimator says it cannot."""
    from fakeclock import FakeClock
    from trackmpc.control.registry import ControllerContext, build_controller
    from trackmpc.estimation.prior import SlipPrior, apply_prior
    from trackmpc.model.vehicle import VehicleParams
    from trackmpc.reference import Reference

    reference = Reference.from_shape("straight", 0.4, length_m=5.0)
    context = ControllerContext(vehicle=VehicleParams(), reference=reference, clock=FakeClock())
    controller = build_controller(name, context)
    k = np.array([0.03, 0.01, -0.02, 0.005, 0.01, -0.004])
    prior = SlipPrior(k=k, std=np.full(6, 0.01), segments={}, document={})
    took = apply_prior(controller, prior)
    assert took is (controller.estimator is not None)
    assert took is (name != "conventional" and name != "kanayama")
    if took:
        np.testing.assert_array_equal(controller.slip_k, k)
