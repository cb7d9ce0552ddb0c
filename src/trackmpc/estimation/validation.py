"""An identification judged on data it was not fitted to: the log split in time, and the
open-loop position error of the fitted model against the ideal geometry and one fitted effective
track-width multiplier (the ROS ``wheel_separation_multiplier`` model), after a horizon.

Every prediction runs the one kinematic model (Eqs. 4-5,
:func:`trackmpc.estimation.lm.predict_window`)
from a measured pose with the measured track speeds (scaled by the identified speed scale) and
attitude; the error is the distance to the measured position ``horizon_s`` later (cm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from scipy import optimize

from trackmpc.errors import InvalidParameterError
from trackmpc.estimation.identify import Identification, log_samples, scaled_window
from trackmpc.estimation.lm import N_PARAMS, SlipSample, WindowData, predict_window
from trackmpc.io.runlog import RunLog
from trackmpc.model.slip_map import SlipMap

__all__ = [
    "fit_width_multiplier",
    "held_out_prediction",
    "prediction_errors_cm",
    "split_log",
    "width_multiplier_k",
]


def split_log(log: RunLog, test_fraction: float) -> tuple[RunLog, RunLog]:
    """The first ``1 - test_fraction`` of a log's rows (for the fit) and the rest (held out)."""
    if not 0.0 < test_fraction < 1.0:
        raise InvalidParameterError(
            f"identify.test_fraction = {test_fraction} is not allowed: it must be in (0, 1)"
        )
    cut = int(round(len(log) * (1.0 - test_fraction)))
    head = RunLog({k: v[:cut] for k, v in log.columns.items()}, dict(log.metadata))
    tail = RunLog({k: v[cut:] for k, v in log.columns.items()}, dict(log.metadata))
    return head, tail


def width_multiplier_k(multiplier: float, slip_map: SlipMap) -> np.ndarray:
    """The k of an effective track width ``multiplier * B`` (``y_l = -y_r = multiplier B/2``,
    ``x_c = 0``): the ROS ``wheel_separation_multiplier`` model, in Eq. 5's terms."""
    offset = 0.5 * (multiplier - 1.0) * slip_map.track_gauge_m
    return np.array([0.0, offset, 0.0, -offset, 0.0, 0.0])


def prediction_errors_cm(
    log: RunLog,
    slip_map: SlipMap,
    k: np.ndarray,
    horizon_s: float,
    stride: int = 2,
    speed_scale: float = 1.0,
) -> np.ndarray:
    """Open-loop position error (cm) after ``horizon_s``: from every ``stride``-th sample, the
    pose predicted from the measured track speeds and attitude (the shared kinematic model)
    against the measured pose ``horizon_s`` later; windows with a gap or a missing value are
    left out."""
    samples = log_samples(log)
    t = log["meas_t_s"]
    period = float(np.nanmedian(np.diff(t))) if len(t) > 1 else math.nan
    if not math.isfinite(period) or period <= 0.0:
        return np.zeros(0)
    n = int(round(horizon_s / period))
    out = []
    for i in range(0, len(samples) - n, stride):
        seg = samples[i : i + n + 1]
        if any(s is None for s in seg):
            continue
        window = WindowData.from_samples(cast(list[SlipSample], seg))
        if np.any(window.dt_s > 1.5 * period):
            continue
        window = scaled_window(window, speed_scale)
        end = predict_window(slip_map, k, window)[-1]
        out.append(100.0 * math.hypot(end[0] - window.poses[-1, 0], end[1] - window.poses[-1, 1]))
    return np.asarray(out)


def fit_width_multiplier(log: RunLog, slip_map: SlipMap, horizon_s: float = 1.2) -> float:
    """The effective-width multiplier that best predicts the log ``horizon_s`` ahead (least
    squares of the position errors, bounded to [0.5, 3])."""

    def cost(m: float) -> float:
        err = prediction_errors_cm(log, slip_map, width_multiplier_k(m, slip_map), horizon_s, 5)
        return float(np.sum(err**2)) if err.size else 0.0

    return float(optimize.minimize_scalar(cost, bounds=(0.5, 3.0), method="bounded").x)


def held_out_prediction(
    train: RunLog,
    test: RunLog,
    result: Identification,
    horizons_s: Sequence[float] = (1.2, 5.0),
) -> list[dict[str, Any]]:
    """Held-out open-loop prediction errors of the ideal model, one fitted width multiplier and
    the identified k: rows ``{model, horizon_s, p50_cm, p90_cm, windows}`` (``multiplier`` on
    the width-multiplier rows)."""
    slip_map = result.slip_map
    multiplier = fit_width_multiplier(train, slip_map)
    models = {
        "ideal": (np.zeros(N_PARAMS), 1.0),
        "width_multiplier": (width_multiplier_k(multiplier, slip_map), 1.0),
        "fitted": (result.overall.k, result.speed_scale),
    }
    rows: list[dict[str, Any]] = []
    for horizon in horizons_s:
        for name, (k, scale) in models.items():
            err = prediction_errors_cm(test, slip_map, k, horizon, speed_scale=scale)
            row: dict[str, Any] = {
                "model": name,
                "horizon_s": float(horizon),
                "p50_cm": float(np.median(err)) if err.size else math.nan,
                "p90_cm": float(np.quantile(err, 0.9)) if err.size else math.nan,
                "windows": int(err.size),
            }
            if name == "width_multiplier":
                row["multiplier"] = multiplier
            rows.append(row)
    return rows
