"""Encoders that read a few percent fast or slow (sensors.encoder_scale): the recommended
controller's estimator keeps accepting RTK-fixed samples and its tracking stays close to the
exact-encoder run."""

from __future__ import annotations

import numpy as np
import pytest

from fakeclock import FakeClock
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.control.registry import nmpc_config
from trackmpc.control.supervisor.estimate import build_estimator
from trackmpc.estimation.ekf import EkfConfig
from trackmpc.model.slip_map import SlipMap
from trackmpc.scenario.run import run
from trackmpc.sim.sensors import SensorConfig


class Recording:
    """An estimator that records, per sample, whether the inner one used it (public API)."""

    def __init__(self, inner):
        self.inner, self.used, self._t = inner, [], float("nan")

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def add_sample(self, sample):
        self._t = sample.t_s
        return self.inner.add_sample(sample)

    def update(self):
        estimate = self.inner.update()
        if estimate.updated:
            self.used.append((self._t, bool(estimate.converged)))
        return estimate


def _adaptive(recorders):
    def factory(context):
        config = nmpc_config("adaptive", {}, context.limits, context.period_s)
        slip_map = SlipMap(
            track_gauge_m=context.vehicle.track_gauge_m,
            contact_length_m=context.vehicle.contact_length_m,
        )
        recorder = Recording(build_estimator(slip_map, config.estimator))
        recorders.append(recorder)
        return TrackingController(
            context.vehicle, config, context.reference, estimator=recorder, clock=context.clock
        )

    return factory


def test_the_scale_reaches_the_encoder_readings():
    assert SensorConfig().encoder_scale == 1.0
    exact = run("paper-sim", controller="conventional", duration_s=5.0, clock=FakeClock()).log
    fast = run(
        "paper-sim",
        controller="conventional",
        duration_s=5.0,
        clock=FakeClock(),
        overrides={"sensors": {"encoder_scale": 1.04}},
    ).log
    moving = exact["true_v_sl_mps"] > 0.1
    ratio = fast["meas_v_sl_mps"][moving] / fast["true_v_sl_mps"][moving]
    assert np.median(ratio) == pytest.approx(1.04, abs=0.01)  # 1024 PPR: quantised readings


@pytest.mark.slow
@pytest.mark.parametrize("scale", [1.04, 0.96])
def test_adaptive_with_scaled_encoders_accepts_fixed_samples_and_tracks(scale):
    runs, recorders = {}, []
    for s in (1.0, scale):
        runs[s] = run(
            "field-50kg-clean",
            controller=_adaptive(recorders),
            clock=FakeClock(),
            overrides={"sensors": {"encoder_scale": s}},
        )
    used = np.array(recorders[-1].used)
    late = used[:, 0] >= 20.0
    assert late.sum() > 100 and used[late, 1].mean() > 0.95
    lateral = {s: r.metrics.lateral_cm.mean for s, r in runs.items()}
    assert lateral[scale] <= 1.10 * lateral[1.0]


def test_with_estimate_speed_scale_the_ekf_learns_the_encoders_scale_error():
    """The scale the EKF learns is ground distance over measured track distance: encoders that
    read 4 % fast divide it by 1.04 (the plant's own longitudinal slip is in both runs)."""
    learned = {}
    for s in (1.0, 1.04):
        controllers = []

        def factory(context, controllers=controllers):
            # the filter's documented noise levels (as tests/control/test_speed_scale.py):
            # the preset's tuned pose noise learns the scale more slowly than 60 s allow
            params = {
                "estimator_estimate_speed_scale": True,
                "estimator_k_random_walk_sigma": EkfConfig().k_random_walk_sigma,
                "estimator_pose_process_sigma": EkfConfig().pose_process_sigma,
            }
            config = nmpc_config("adaptive", params, context.limits, context.period_s)
            ctrl = TrackingController(
                context.vehicle, config, context.reference, clock=context.clock
            )
            controllers.append(ctrl)
            return ctrl

        run(
            "field-50kg-clean",
            controller=factory,
            clock=FakeClock(),
            duration_s=60.0,
            overrides={"sensors": {"encoder_scale": s}},
        )
        learned[s] = controllers[-1].speed_scale
    assert learned[1.0] <= 1.0  # the tracks slip: the ground moves less than they do
    assert learned[1.04] / learned[1.0] == pytest.approx(1.0 / 1.04, abs=0.006)
