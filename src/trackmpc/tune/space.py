"""Search spaces: which controller parameters a study searches, over what ranges.

A space is a list of :class:`Dimension` s (what Optuna samples: a float, an int or a choice) and
the controller parameters each one sets (its ``targets``: a parameter, or one component of a
vector parameter, ``q_weights.2``), plus parameters fixed for every trial.  One dimension may set
several targets (``r_weights.0`` and ``r_weights.1``: a left/right-symmetric weight).  A space
file::

    controller: improved              # optional: the controller it is for (checked)
    dimensions:
      q_heading: {low: 1.0, high: 100.0, log: true, targets: [q_weights.2], default: 10.0}
      r: {low: 0.2, high: 20.0, log: true, targets: [r_weights.0, r_weights.1]}
      horizon_steps: {low: 6, high: 25, type: int}
      input_reference: {choices: [curvature, curvature_slip_aware]}
    fixed:                            # optional: set in every trial, not searched
      q_weights.0: 50.0
      q_weights.1: 50.0

``type`` is ``float`` (default), ``int`` or, when ``choices`` is given, a choice; ``targets``
defaults to the dimension's name.  Every component of a vector parameter must be set (by a
dimension or ``fixed``).  With a ``default`` on every dimension, the study's first trial is the
controller as it ships.

Defaults (:func:`default_space`), when no file is given:

* NMPC presets: the heading weight of Q, the input weight R and the increment weight S
  (Eq. 11; log-uniform over a decade either side of Table 2's values; the left/right components
  tied, the position components of Q fixed at Table 2's value: the cost is invariant to a common
  scale of Q, R and S apart from the slack terms, so one weight is held), the prediction horizon
  Np (6..25 steps) and, for presets with the LM estimator, its window (10..60 samples) and, when
  the preset has one, the weight of its random-walk prior (log-uniform 1e-3..10); for presets
  with the EKF (``adaptive``), its random walk of k and its pose process noise (a decade either
  side), for presets with delay compensation, the compensated delay (0..0.25 s), and for
  presets with offset-free tracking its integral gain (log-uniform 0.01..1 per second).
* Any other controller with a configuration dataclass (the baselines): every real-valued field
  beyond the supervisor's common settings with a positive default (log-uniform over a decade
  either side, inside the field's declared bounds) and every integer field with a positive
  default (half to twice the default); and, as the ``adaptive`` NMPC has them, the supervisor's
  GNSS lever-arm compensation (fixed on) and delay compensation (0..0.25 s), so that a tuned
  baseline is compared with the same sensor handling and the comparison is of tracking laws.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass
from enum import Enum
from pathlib import Path
from typing import Any, cast

from pydantic import Field, model_validator

from trackmpc._validate import Integer, Real, constraint_of
from trackmpc.errors import TuneError
from trackmpc.slip_ekf import EkfConfig
from trackmpc.specfile import StrictModel, load_model

__all__ = ["Dimension", "DimensionKind", "SearchSpace", "default_space", "load_space"]

#: Scalar types a choice may take (what Optuna stores).
_CHOICE_TYPES = (str, int, float, bool, type(None))


class DimensionKind(str, Enum):
    """What Optuna samples for a dimension."""

    FLOAT = "float"
    INT = "int"
    CHOICE = "choice"


@dataclass(frozen=True, kw_only=True)
class Dimension:
    """One searched quantity (see the module docstring).

    Attributes
    ----------
    name : str
        The Optuna parameter name.
    kind : DimensionKind
    low, high : float or None
        Range of a float or int dimension (inclusive).
    log : bool
        Sample uniformly in log(value) (low must be > 0).
    choices : tuple or None
        Values of a choice dimension (str, int, float, bool or None).
    targets : tuple of str
        Controller parameters set to the sampled value (``name`` or ``name.index``).
    default : optional
        The controller's own value (the first trial's, when every dimension has one).
    """

    name: str
    kind: DimensionKind
    targets: tuple[str, ...]
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple[Any, ...] | None = None
    default: Any = None

    def __post_init__(self) -> None:
        where = f"search space dimension {self.name!r}"
        if self.kind is DimensionKind.CHOICE:
            if not self.choices or any(not isinstance(c, _CHOICE_TYPES) for c in self.choices):
                raise TuneError(
                    f"{where}: choices = {self.choices!r} is not allowed: give a "
                    "non-empty list of strings, numbers, booleans or null"
                )
        else:
            if (
                self.low is None
                or self.high is None
                or not (
                    math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high
                )
            ):
                raise TuneError(
                    f"{where}: low = {self.low!r}, high = {self.high!r} is not "
                    "allowed: give finite numbers with low <= high"
                )
            if self.log and self.low <= 0:
                raise TuneError(
                    f"{where}: low = {self.low!r} is not allowed with log: true: it must be > 0"
                )
            if self.kind is DimensionKind.INT and not (
                float(self.low).is_integer() and float(self.high).is_integer()
            ):
                raise TuneError(f"{where}: an int dimension needs integer low and high")
        if not self.targets:
            raise TuneError(f"{where}: give at least one target parameter")

    def suggest(self, trial: Any) -> Any:
        """The value an Optuna trial samples for this dimension."""
        if self.kind is DimensionKind.CHOICE:
            return trial.suggest_categorical(self.name, list(self.choices or ()))
        low, high = cast(float, self.low), cast(float, self.high)  # validated for int, float
        if self.kind is DimensionKind.INT:
            return trial.suggest_int(self.name, int(low), int(high), log=self.log)
        return trial.suggest_float(self.name, float(low), float(high), log=self.log)

    def contains(self, value: Any) -> bool:
        """True when ``value`` is in this dimension's range or choices."""
        if self.kind is DimensionKind.CHOICE:
            return value in (self.choices or ())
        return (
            isinstance(value, (int, float))
            and not isinstance(value, bool)
            and self.low <= value <= self.high  # type: ignore[operator]
        )

    def describe(self) -> str:
        """One line: the range or choices."""
        if self.kind is DimensionKind.CHOICE:
            return "one of " + ", ".join(map(str, self.choices or ()))
        scale = "log-uniform" if self.log else "uniform"
        return f"{self.kind.value} {scale} [{self.low:g}, {self.high:g}]"

    def to_dict(self) -> dict[str, Any]:
        """The dimension as plain data (the file format)."""
        out: dict[str, Any] = {"targets": list(self.targets)}
        if self.kind is DimensionKind.CHOICE:
            out["choices"] = list(self.choices or ())
        else:
            out.update(low=self.low, high=self.high, log=self.log, type=self.kind.value)
        if self.default is not None:
            out["default"] = self.default
        return out


def _split(target: str) -> tuple[str, int | None]:
    name, _, index = target.partition(".")
    if not name or (index and not index.isdigit()):
        raise TuneError(
            f"search space target {target!r} is not allowed: give a parameter "
            "name or name.index (a component of a vector parameter)"
        )
    return name, int(index) if index else None


@dataclass(frozen=True)
class SearchSpace:
    """Dimensions and fixed parameters of a study (see the module docstring)."""

    dimensions: tuple[Dimension, ...]
    fixed: Mapping[str, Any]

    def __post_init__(self) -> None:
        names = [d.name for d in self.dimensions]
        if not names:
            raise TuneError("a search space needs at least one dimension")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise TuneError(f"search space dimensions {dup} are given more than once")
        self.params({d.name: _example(d) for d in self.dimensions})  # checks the targets

    def suggest(self, trial: Any) -> dict[str, Any]:
        """Sample every dimension; returns the dimension values by name."""
        return {d.name: d.suggest(trial) for d in self.dimensions}

    def params(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Controller parameters for dimension ``values`` (plus the fixed ones).

        Raises
        ------
        TuneError
            A target set twice, a vector with a component missing.
        """
        scalars: dict[str, Any] = {}
        vectors: dict[str, dict[int, Any]] = {}
        sources = [(t, values[d.name]) for d in self.dimensions for t in d.targets]
        sources += list(self.fixed.items())
        for target, value in sources:
            name, index = _split(target)
            if name in scalars or (index is None and name in vectors):
                raise TuneError(f"search space sets parameter {name!r} more than once")
            if index is None:
                scalars[name] = value
                continue
            comps = vectors.setdefault(name, {})
            if index in comps:
                raise TuneError(f"search space sets {target!r} more than once")
            comps[index] = value
        for name, comps in vectors.items():
            if sorted(comps) != list(range(len(comps))):
                missing = sorted(set(range(max(comps) + 1)) - set(comps))
                raise TuneError(
                    f"search space sets components {sorted(comps)} of {name!r} but "
                    f"not {missing}: give every component (a dimension or fixed)"
                )
            scalars[name] = [comps[i] for i in range(len(comps))]
        return scalars

    def defaults(self) -> dict[str, Any] | None:
        """Dimension values of the controller as it ships, or None if not every dimension has
        a default inside its range."""
        if all(d.default is not None and d.contains(d.default) for d in self.dimensions):
            return {d.name: d.default for d in self.dimensions}
        return None

    def to_dict(self) -> dict[str, Any]:
        """The space as plain data (the file format, without ``controller``)."""
        return {
            "dimensions": {d.name: d.to_dict() for d in self.dimensions},
            "fixed": dict(self.fixed),
        }


def _example(d: Dimension) -> Any:
    return d.choices[0] if d.kind is DimensionKind.CHOICE and d.choices else d.low


# -- files ----------------------------------------------------------------------------------------
class _DimensionSpec(StrictModel):
    type: DimensionKind | None = None
    low: float | None = Field(None, allow_inf_nan=False)
    high: float | None = Field(None, allow_inf_nan=False)
    log: bool = False
    choices: list[Any] | None = None
    targets: list[str] | None = None
    default: Any = None

    @model_validator(mode="after")
    def _consistent(self) -> _DimensionSpec:
        if self.choices is not None and (self.low is not None or self.high is not None):
            raise ValueError("give either choices or low/high, not both")
        if self.choices is None and (self.low is None or self.high is None):
            raise ValueError("give low and high (or choices)")
        return self


class _SpaceSpec(StrictModel):
    controller: str | None = None
    dimensions: dict[str, _DimensionSpec] = Field(min_length=1)
    fixed: dict[str, Any] = Field(default_factory=dict)


def _space(spec: _SpaceSpec) -> SearchSpace:
    dims = []
    for name, d in spec.dimensions.items():
        kind = DimensionKind.CHOICE if d.choices is not None else (d.type or DimensionKind.FLOAT)
        dims.append(
            Dimension(
                name=name,
                kind=kind,
                low=d.low,
                high=d.high,
                log=d.log,
                choices=tuple(d.choices) if d.choices is not None else None,
                targets=tuple(d.targets or (name,)),
                default=d.default,
            )
        )
    return SearchSpace(tuple(dims), dict(spec.fixed))


def load_space(
    source: str | Path | Mapping[str, Any], controller: str | None = None
) -> SearchSpace:
    """Load a search space (a YAML path or a mapping of the file format, module docstring);
    ``controller`` is checked against the file's ``controller`` key when both are given."""
    spec, _ = load_model(source, _SpaceSpec, kind="search space", folder="spaces", error=TuneError)
    if controller is not None and spec.controller is not None and spec.controller != controller:
        raise TuneError(
            f"search space {str(source)!r} is for controller {spec.controller!r}, "
            f"not {controller!r}"
        )
    return _space(spec)


# -- defaults -------------------------------------------------------------------------------------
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
    if q[2] > 0:
        dims.append(_log_decade("q_heading", ["q_weights.2"], q[2]))
    else:
        fixed["q_weights.2"] = q[2]
    for prefix, key, values in (
        ("r", "r_weights", ocp.r_weights),
        ("s", "s_weights", ocp.s_weights),
    ):
        d, f = _weight_dims(prefix, key, values, ("left", "right"))
        dims += d
        fixed.update(f)
    dims.append(
        Dimension(
            name="horizon_steps",
            kind=DimensionKind.INT,
            low=max(6, ocp.control_steps),
            high=25,
            targets=("horizon_steps",),
            default=int(ocp.horizon_steps),
        )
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
            Dimension(
                name="estimator_window_samples",
                kind=DimensionKind.INT,
                low=10,
                high=60,
                targets=("estimator_window_samples",),
                default=int(est.window_samples),
            )
        )
        if est.prior_weight > 0:
            dims.append(
                Dimension(
                    name="estimator_prior_weight",
                    kind=DimensionKind.FLOAT,
                    low=1e-3,
                    high=10.0,
                    log=True,
                    targets=("estimator_prior_weight",),
                    default=float(est.prior_weight),
                )
            )
    if config.delay_compensation_s > 0:
        dims.append(
            Dimension(
                name="delay_compensation_s",
                kind=DimensionKind.FLOAT,
                low=0.0,
                high=0.25,
                targets=("delay_compensation_s",),
                default=float(config.delay_compensation_s),
            )
        )
    if config.offset_integral_gain_per_s > 0:
        dims.append(
            Dimension(
                name="offset_integral_gain_per_s",
                kind=DimensionKind.FLOAT,
                low=0.01,
                high=1.0,
                log=True,
                targets=("offset_integral_gain_per_s",),
                default=float(config.offset_integral_gain_per_s),
            )
        )
    return SearchSpace(tuple(dims), fixed)


def _bounds(constraint: Any) -> tuple[float | None, float | None]:
    low = getattr(constraint, "low", None)
    high = getattr(constraint, "high", None)
    return (None if low is None else float(low), None if high is None else float(high))


def _generic_space(name: str, config: Any) -> SearchSpace:
    from trackmpc.control.supervisor import SupervisorConfig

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
            dims.append(
                Dimension(
                    name=f.name,
                    kind=DimensionKind.INT,
                    low=lo,
                    high=hi,
                    targets=(f.name,),
                    default=value,
                )
            )
    if not dims:
        raise TuneError(
            f"controller {name!r} has no numeric parameter to search by default: "
            "give a search space file (--space)"
        )
    if not isinstance(config, SupervisorConfig):  # a plug-in with its own configuration
        return SearchSpace(tuple(dims), {})
    # the supervisor's measurement compensations, as the recommended NMPC preset has them:
    # a tuned baseline competes with the same sensor handling (module docstring)
    dims.append(
        Dimension(
            name="delay_compensation_s",
            kind=DimensionKind.FLOAT,
            low=0.0,
            high=0.25,
            targets=("delay_compensation_s",),
            default=float(config.delay_compensation_s),
        )
    )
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
