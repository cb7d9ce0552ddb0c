"""The default search space of a controller (:func:`default_space`), used when no space file
is given (:mod:`trackmpc.analysis.tune.space`); derived from the configuration the controller runs
with.

* NMPC presets: the heading weight of Q, the input weight R and the increment weight S
  (Eq. 11; log-uniform over a decade either side of Table 2's values; the left/right components
  tied, the position components of Q fixed at Table 2's value: the cost is invariant to a common
  scale of Q, R and S apart from the slack terms, so one weight is held; with the position error
  in the path frame the along-track weight is searched too, the across-track one held, and with
  a far-lag weight that weight (a decade either side) and where its ramp starts, 0.02..0.5 m), the
  prediction horizon Np (6..25 steps) and, for presets with the LM estimator, its window
  (10..60 samples) and, when the preset has one, the weight of its random-walk prior
  (log-uniform 1e-3..10); for presets
  with the EKF (``adaptive``), its random walk of k and its pose process noise (a decade either
  side), for presets with delay compensation, the compensated delay (0..0.25 s) and whether
  the fix's age is assumed or measured, and for presets with offset-free tracking its integral
  gain (log-uniform 0.01..1 per second).
* Any other controller with a configuration dataclass (the baselines): every real-valued field
  beyond the supervisor's common settings with a positive default (log-uniform over a decade
  either side, inside the field's declared bounds) and every integer field with a positive
  default (half to twice the default); and, as the ``adaptive`` NMPC has them, the supervisor's
  GNSS lever-arm compensation (fixed on) and delay compensation (0..0.25 s, assumed or
  measured age), so that a tuned baseline is compared with the same sensor handling and the
  comparison is of tracking laws.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields, is_dataclass
from typing import Any

from trackmpc._validate import Integer, Real, constraint_of
from trackmpc.analysis.tune.dimensions import Dimension, DimensionKind, SearchSpace
from trackmpc.control.nmpc.config import ErrorFrame
from trackmpc.control.supervisor.delay import DelaySource
from trackmpc.errors import TuneError
from trackmpc.estimation.ekf import EkfConfig

__all__ = ["default_space"]


def _log_decade(
    name: str,
    targets: Sequence[str],
    value: float,
    low: float | None = None,
    high: float | None = None,
) -> Dimension:
    lo, hi = value / 10.0, value * 10.0
    if low is not None:
        lo = max(lo, low)
    if high is not None:
        hi = min(hi, high)
    return Dimension(
        name=name,
        kind=DimensionKind.FLOAT,
        low=lo,
        high=hi,
        log=True,
        targets=tuple(targets),
        default=float(value),
    )


def _span(
    name: str, kind: DimensionKind, low: float, high: float, default: float, log: bool = False
) -> Dimension:
    """A dimension over ``[low, high]`` setting the parameter of its own name."""
    return Dimension(
        name=name, kind=kind, low=low, high=high, log=log, targets=(name,), default=default
    )


def _delay_compensation(config: Any) -> list[Dimension]:
    """The supervisor's compensated delay (0..0.25 s) and where the fix's age comes from
    (assumed or measured: with ``measured`` the delay is the drives' part alone), searched the
    same way for the NMPC presets that have them and for the baselines (module docstring)."""
    return [
        _span("delay_compensation_s", DimensionKind.FLOAT, 0.0, 0.25, config.delay_compensation_s),
        Dimension(
            name="delay_source",
            kind=DimensionKind.CHOICE,
            choices=tuple(d.value for d in DelaySource),
            targets=("delay_source",),
            default=DelaySource(config.delay_source).value,
        ),
    ]


def _weight_dims(
    prefix: str, key: str, values: Sequence[float], names: Sequence[str]
) -> tuple[list[Dimension], dict[str, Any]]:
    """Dimensions for a weight vector: equal components share one dimension; zero components
    (switched-off terms) are fixed."""
    dims: list[Dimension] = []
    fixed: dict[str, Any] = {}
    groups: dict[float, list[int]] = {}
    for i, v in enumerate(values):
        groups.setdefault(float(v), []).append(i)
    for value, idx in groups.items():
        targets = [f"{key}.{i}" for i in idx]
        if value <= 0.0:
            fixed.update({t: value for t in targets})
            continue
        label = prefix if len(groups) == 1 else f"{prefix}_{'_'.join(names[i] for i in idx)}"
        dims.append(_log_decade(label, targets, value))
    return dims, fixed


def _nmpc_space(config: Any) -> SearchSpace:
    ocp = config.ocp
    q = tuple(float(v) for v in ocp.q_weights)
    fixed: dict[str, Any] = {"q_weights.0": q[0], "q_weights.1": q[1]}
    dims: list[Dimension] = []
    # in the path frame the lag weight is searched (with its RTK-fixed twin), the contour held
    search_lag = ocp.error_frame is ErrorFrame.PATH and q[0] > 0
    if search_lag:
        targets = ["q_weights.0"]
        if ocp.q_weights_rtk_fixed is not None:
            targets.append("q_weights_rtk_fixed.0")
        dims.append(_log_decade("q_along", targets, q[0]))
        del fixed["q_weights.0"]
    if ocp.lag_weight_far is not None:  # the lag weight far behind and where its ramp starts
        if ocp.lag_weight_far > 0:
            dims.append(_log_decade("lag_weight_far", ["lag_weight_far"], ocp.lag_weight_far))
        far_sat = ocp.lag_weight_saturated
        if far_sat is not None and far_sat > 0 and far_sat != ocp.lag_weight_far:
            # its twin while the drives saturate, searched only where it is its own
            dims.append(_log_decade("lag_weight_saturated", ["lag_weight_saturated"], far_sat))
        dims.append(_span("lag_far_m", DimensionKind.FLOAT, 0.02, 0.5, ocp.lag_far_m, log=True))
    if q[2] > 0:
        dims.append(_log_decade("q_heading", ["q_weights.2"], q[2]))
    else:
        fixed["q_weights.2"] = q[2]
    if ocp.q_weights_rtk_fixed is not None:  # the fix-quality schedule: its heading weight
        q_fixed = tuple(float(v) for v in ocp.q_weights_rtk_fixed)
        # and its contour weight (the y weight in the world frame, with x when they are equal)
        # once it differs from the float one; else both held at the configuration's
        position = ["q_weights_rtk_fixed.1"]
        if not search_lag:
            if ocp.error_frame is ErrorFrame.WORLD and q_fixed[0] == q_fixed[1]:
                position.insert(0, "q_weights_rtk_fixed.0")
            else:
                fixed["q_weights_rtk_fixed.0"] = q_fixed[0]
        if q_fixed[1] > 0 and q_fixed[1] != q[1]:
            dims.append(_log_decade("q_contour_rtk_fixed", position, q_fixed[1]))
        else:
            fixed.update({t: q_fixed[int(t[-1])] for t in position})
        if q_fixed[2] > 0:
            dims.append(_log_decade("q_heading_rtk_fixed", ["q_weights_rtk_fixed.2"], q_fixed[2]))
        else:
            fixed["q_weights_rtk_fixed.2"] = q_fixed[2]
    for prefix, key, values in (
        ("r", "r_weights", ocp.r_weights),
        ("s", "s_weights", ocp.s_weights),
    ):
        d, f = _weight_dims(prefix, key, values, ("left", "right"))
        dims += d
        fixed.update(f)
    dims.append(
        _span("horizon_steps", DimensionKind.INT, max(6, ocp.control_steps), 25, ocp.horizon_steps)
    )
    if config.slip_estimation and isinstance(config.estimator, EkfConfig):
        est = config.estimator
        dims.append(
            _log_decade(
                "estimator_k_random_walk_sigma",
                ["estimator_k_random_walk_sigma"],
                est.k_random_walk_sigma,
            )
        )
        dims.append(
            _log_decade(
                "estimator_pose_process_sigma",
                ["estimator_pose_process_sigma"],
                est.pose_process_sigma,
            )
        )
    elif config.slip_estimation:
        est = config.estimator
        dims.append(
            _span("estimator_window_samples", DimensionKind.INT, 10, 60, est.window_samples)
        )
        if est.prior_weight > 0:
            dims.append(
                _span(
                    "estimator_prior_weight",
                    DimensionKind.FLOAT,
                    1e-3,
                    10.0,
                    est.prior_weight,
                    log=True,
                )
            )
    if config.delay_compensation_s > 0 or config.delay_source is DelaySource.MEASURED:
        dims += _delay_compensation(config)
    if config.offset_integral_gain_per_s > 0:
        dims.append(
            _span(
                "offset_integral_gain_per_s",
                DimensionKind.FLOAT,
                0.01,
                1.0,
                config.offset_integral_gain_per_s,
                log=True,
            )
        )
    return SearchSpace(tuple(dims), fixed)


def _bounds(constraint: Any) -> tuple[float | None, float | None]:
    low = getattr(constraint, "low", None)
    high = getattr(constraint, "high", None)
    return (None if low is None else float(low), None if high is None else float(high))


def _generic_space(name: str, config: Any) -> SearchSpace:
    from trackmpc.control.supervisor.config import SupervisorConfig

    common = {f.name for f in fields(SupervisorConfig)}
    dims: list[Dimension] = []
    for f in fields(config):
        if f.name in common:
            continue
        value = getattr(config, f.name)
        constraint = constraint_of(f)
        low, high = _bounds(constraint)
        if (
            isinstance(constraint, Real)
            and isinstance(value, float)
            and math.isfinite(value)
            and value > 0
        ):
            dims.append(_log_decade(f.name, [f.name], value, low, high))
        elif (
            isinstance(constraint, Integer)
            and isinstance(value, int)
            and not isinstance(value, bool)
            and value > 0
        ):
            lo = max(int(low) if low is not None else 1, value // 2 or 1)
            hi = min(int(high), 2 * value) if high is not None else 2 * value
            dims.append(_span(f.name, DimensionKind.INT, lo, hi, value))
    if not dims:
        raise TuneError(
            f"controller {name!r} has no numeric parameter to search by default: "
            "give a search space file (--space)"
        )
    if not isinstance(config, SupervisorConfig):  # a plug-in with its own configuration
        return SearchSpace(tuple(dims), {})
    # the supervisor's measurement compensations, as the recommended NMPC preset has them:
    # a tuned baseline competes with the same sensor handling (module docstring)
    dims += _delay_compensation(config)
    return SearchSpace(tuple(dims), {"lever_arm_compensation": True})


def default_space(name: str, kind: str, config: Any) -> SearchSpace:
    """The default search space of controller ``name`` (module docstring).

    Parameters
    ----------
    name : str
        The registered name.
    kind : str
        Its registry kind (``"nmpc"``, ``"baseline"``, ``"plugin"``).
    config : dataclass instance or None
        The configuration it runs with (``ControllerEntry.config``).
    """
    if kind == "nmpc":
        return _nmpc_space(config)
    if config is None or not is_dataclass(config):
        raise TuneError(
            f"controller {name!r} has no configuration dataclass to derive a search "
            "space from: give a search space file (--space)"
        )
    return _generic_space(name, config)
