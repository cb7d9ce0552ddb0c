"""Search spaces: which controller parameters a study searches, over what ranges.

A space is a list of dimensions (:class:`Dimension`: what Optuna samples, a float, an int or a
choice), each setting one or more controller parameters (its ``targets``: a parameter, or one
component of a vector parameter, ``q_weights.2``), plus parameters ``fixed`` for every trial.
A space file (:func:`load_space`)::

    controller: improved              # optional: the controller it is for (checked)
    dimensions:
      q_heading: {low: 1.0, high: 100.0, log: true, targets: [q_weights.2], default: 10.0}
      r: {low: 0.2, high: 20.0, log: true, targets: [r_weights.0, r_weights.1]}
      horizon_steps: {low: 6, high: 25, type: int}
      input_reference: {choices: [curvature, curvature_slip_aware]}
    fixed:                            # optional: set in every trial, not searched
      q_weights.0: 50.0
      q_weights.1: 50.0

Every component of a vector parameter must be set (by a dimension or ``fixed``).  Without a file,
:func:`default_space` gives the controller's default space.  :class:`Dimension` and
:class:`SearchSpace` live in :mod:`trackmpc.analysis.tune.dimensions`; all are importable here.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import Field, model_validator

from trackmpc.analysis.tune.default_spaces import default_space
from trackmpc.analysis.tune.dimensions import Dimension, DimensionKind, SearchSpace
from trackmpc.errors import TuneError
from trackmpc.scenario.specfile import StrictModel, load_model

__all__ = ["Dimension", "DimensionKind", "SearchSpace", "default_space", "load_space"]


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
