"""The search-space model: :class:`Dimension` s (what Optuna samples) and the
:class:`SearchSpace` they make with the fixed parameters, mapped onto controller parameters.

A dimension sets one or several targets (a parameter, or one component of a vector parameter,
``q_weights.2``); :meth:`SearchSpace.params` assembles the controller parameters of one trial
and checks that every component of a vector parameter is set exactly once.  The file format is
in :mod:`trackmpc.analysis.tune.space`, the per-controller defaults in
:mod:`trackmpc.analysis.tune.default_spaces`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, cast

from trackmpc.errors import TuneError

__all__ = ["Dimension", "DimensionKind", "SearchSpace"]

#: Scalar types a choice may take (what Optuna stores).
_CHOICE_TYPES = (str, int, float, bool, type(None))


class DimensionKind(str, Enum):
    """What Optuna samples for a dimension."""

    FLOAT = "float"
    INT = "int"
    CHOICE = "choice"


@dataclass(frozen=True, kw_only=True)
class Dimension:
    """One searched quantity (see :mod:`trackmpc.analysis.tune.space`).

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
    """Dimensions and fixed parameters of a study (see :mod:`trackmpc.analysis.tune.space`)."""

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
