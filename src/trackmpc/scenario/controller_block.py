"""The controller block of the scenario schema: ``controller``.

Which controller runs (``variant``: any controller of ``trackmpc controllers`` or
``module:Class``), its own ``params`` and the common settings every controller takes (the
limits, the supervisor's keys) or the NMPC presets take (horizons, weights, solver, prediction
model, slip estimator).  :func:`controller_choice` turns the block into the registry's
:class:`~trackmpc.control.registry.ControllerChoice`, :func:`build_limits` into the
:class:`~trackmpc.model.limits.InputLimits` the run enforces.  Part of
:mod:`trackmpc.scenario.spec`, which
re-exports them::

    controller:
      variant: improved               # any controller of `trackmpc controllers`, or module:Class
      params: {}                      # that controller's own parameters
      limits: table2 | derived        # Table 2 values or Eqs. 23-25 from the vehicle
      horizon_steps: 12               # ... and the other common settings (trackmpc schema)
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import ConfigDict, Field, field_validator

from trackmpc.control.nmpc.config import SolverKind
from trackmpc.control.nmpc.options import (
    AttitudeSource,
    InitialGuess,
    InputReference,
    PredictionModel,
)
from trackmpc.control.registry import ControllerChoice, resolve
from trackmpc.errors import InvalidParameterError, ScenarioError
from trackmpc.model.limits import InputLimits, derive_limits
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference
from trackmpc.scenario.specfile import StrictModel as _Strict

__all__ = ["ControllerSpec", "build_limits", "controller_choice"]


class ControllerSpec(_Strict):
    """The ``controller`` block: which controller and its settings.

    ``variant`` is any registered controller (``trackmpc controllers``) or ``module:Class``;
    ``params`` are that controller's own parameters; the flat keys below are common settings:
    the limits and the supervisor's keys apply to every controller, the NMPC keys to the NMPC
    presets (also when ``compare`` runs them on this scenario).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    variant: str = Field(
        "improved",
        description="the controller: an NMPC preset, a baseline, an entry point or module:Class",
    )
    params: dict[str, Any] = Field(
        default_factory=dict, description="that controller's own parameters (table below)"
    )
    limits: Literal["table2", "derived"] = Field(
        "table2",
        description="table2: Table 2's 0.6 m/s and 0.1 m/s per step; derived: Eqs. "
        "23-25 from the vehicle",
    )
    max_speed_mps: float | None = Field(
        None, gt=0, description="track speed limit (null: from limits)"
    )
    max_increment_mps: float | None = Field(
        None,
        gt=0,
        description="largest change of a track speed command per step (null: from limits)",
    )
    horizon_steps: int | None = Field(
        None, ge=1, le=100, description="prediction horizon Np (Eq. 11)"
    )
    control_steps: int | None = Field(None, ge=1, le=100, description="control horizon Nc")
    q_weights: tuple[float, float, float] | None = Field(
        None, description="diag(Q): weights of the x, y, heading errors (Table 2); each >= 0"
    )
    r_weights: tuple[float, float] | None = Field(
        None, description="diag(R): weights of the track speeds against their reference; each >= 0"
    )
    s_weights: tuple[float, float] | None = Field(
        None, description="diag(S): weights of the track speed increments; each >= 0"
    )
    solver: SolverKind | None = Field(None, description="how the OCP is solved")
    model: PredictionModel | None = Field(
        None, description="prediction model: planar (Eq. 3) or terrain-aware (Eq. 4)"
    )
    attitude: AttitudeSource | None = Field(
        None,
        description="roll and pitch in the prediction: measured now, or previewed along "
        "the reference",
    )
    slip_estimation: bool | None = Field(
        None, description="estimate k1..k6 online by Levenberg-Marquardt (Sec. 2.2)"
    )
    input_reference: InputReference | None = Field(
        None,
        description="what R pulls the inputs towards: zero (the paper's conventional "
        "NMPC), straight, the curvature feed-forward (Eqs. 7-10) or its "
        "slip-aware form",
    )
    initial_guess: InitialGuess | None = Field(
        None, description="OCP initial guess: the shifted previous plan or the feed-forward"
    )
    sideslip_compensation: bool | None = Field(
        None, description="subtract the estimated crab angle from the heading reference"
    )
    estimator_prior_weight: float | None = Field(
        None, ge=0, description="random-walk prior of the LM estimator (0: exactly the paper's)"
    )
    estimator_window_samples: int | None = Field(
        None, ge=3, le=500, description="LM window length (samples)"
    )
    deadline_s: float | None = Field(
        None, gt=0, description="step deadline (null: the control period)"
    )
    dead_reckoning_limit_s: float | None = Field(
        None,
        ge=0,
        description="how long to dead-reckon through a sensor outage before a controlled stop",
    )
    fallback_limit_s: float | None = Field(
        None, ge=0, description="how long solver fallbacks may act before a controlled stop"
    )
    resync_distance_m: float | None = Field(
        None,
        gt=0,
        description="re-sync the reference clock when the vehicle is this far behind or off it",
    )

    @field_validator("variant")
    @classmethod
    def _known_variant(cls, value: str) -> str:
        try:
            resolve(value)
        except InvalidParameterError as exc:
            raise ValueError(str(exc)) from None
        return value

    @field_validator("q_weights", "r_weights", "s_weights")
    @classmethod
    def _non_negative(cls, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if value is not None and any(v < 0 or not math.isfinite(v) for v in value):
            raise ValueError("weights must be finite numbers >= 0")
        return value

    def common(self) -> dict[str, Any]:
        """The flat settings given (not the limits, which the setup carries), as parameters."""
        skip = {"variant", "params", "limits", "max_speed_mps", "max_increment_mps"}
        return {k: v for k, v in self.model_dump(exclude_none=True).items() if k not in skip}


def build_limits(spec: ControllerSpec, vehicle: VehicleParams, reference: Reference) -> InputLimits:
    """The input limits of a ``controller`` block (``derived``: Eqs. 23-25 for ``vehicle`` on
    ``reference``)."""
    base = InputLimits()
    if spec.limits == "derived":
        kappa = float(abs(reference.curvature_per_m).max())
        radius = 1.0 / kappa if kappa > 1e-6 else math.inf
        base = derive_limits(vehicle, float(reference.speed_mps.max()), radius).limits
    try:
        return InputLimits(
            max_speed_mps=spec.max_speed_mps or base.max_speed_mps,
            max_increment_mps=spec.max_increment_mps or base.max_increment_mps,
        )
    except ValueError as exc:
        raise ScenarioError(f"field controller.limits: {exc}") from None


def controller_choice(spec: ControllerSpec) -> ControllerChoice:
    """The scenario's own controller: its ``variant`` with the common settings its kind takes
    and its ``params``."""
    from trackmpc.control.registry import common_params

    return ControllerChoice(
        name=spec.variant, params={**common_params(spec.variant, spec.common()), **spec.params}
    )
