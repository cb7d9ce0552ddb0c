"""The tracks' effective speed scale online: on a plant whose ground moves 5 % less than its
tracks (encoders exact), the EKF with ``estimate_speed_scale`` learns the scale, the supervisor
reports it, and the NMPC, predicting with it, lags less along the path than without it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import run_closed_loop
from fakeclock import FakeClock
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.control.nmpc.presets import adaptive_config
from trackmpc.control.supervisor.delay import DelaySource
from trackmpc.estimation.ekf import EkfConfig
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference

SCALE = 0.95
STEPS = 400


def _along_track_m(reference, out):
    """Mean |along-track error| of the last 150 steps against the time-indexed reference (m)."""
    errors = []
    for i in range(STEPS - 150, STEPS):
        s = reference.sample(reference.start_time_s + 0.1 * (i + 1))
        dx, dy = out["pose"][i][0] - s.x_m, out["pose"][i][1] - s.y_m
        errors.append(abs(np.cos(s.theta_rad) * dx + np.sin(s.theta_rad) * dy))
    return float(np.mean(errors))


@pytest.fixture(scope="module")
def runs():
    reference = Reference.from_shape("circle", 0.4, radius_m=4.0, laps=2.0)
    # the filter's documented noise levels: the preset's tuned ones (more pose noise, for
    # noisy GNSS) learn the same scale more slowly than this noise-free plant's 40 s allow
    plain = adaptive_config(
        delay_source=DelaySource.ASSUMED, delay_compensation_s=0.0, estimator=EkfConfig()
    )
    scaled = replace(plain, estimator=replace(plain.estimator, estimate_speed_scale=True))
    out = {}
    for name, config in (("plain", plain), ("scaled", scaled)):
        ctrl = TrackingController(VehicleParams(), config, reference, clock=FakeClock())
        out[name] = (ctrl, run_closed_loop(ctrl, steps=STEPS, speed_scale=SCALE))
    return reference, out


def test_the_ekf_learns_the_scale_and_the_supervisor_reports_it(runs):
    _, out = runs
    ctrl, result = out["scaled"]
    assert ctrl.speed_scale == pytest.approx(SCALE, abs=0.01)
    assert result["cmd"][-1].speed_scale == ctrl.speed_scale
    plain, plain_result = out["plain"]
    assert plain.speed_scale == 1.0
    assert all(cmd.speed_scale == 1.0 for cmd in plain_result["cmd"])


def test_predicting_with_the_scale_lags_less_along_the_path(runs):
    reference, out = runs
    plain = _along_track_m(reference, out["plain"][1])
    scaled = _along_track_m(reference, out["scaled"][1])
    assert scaled < 0.5 * plain, (scaled, plain)
