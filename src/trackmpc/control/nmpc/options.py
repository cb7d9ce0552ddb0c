"""The options that select an NMPC variant: prediction model, attitude source, input reference
and initial guess (fields of :class:`~trackmpc.control.nmpc.presets.ControllerConfig`)."""

from __future__ import annotations

from enum import Enum

__all__ = ["AttitudeSource", "InitialGuess", "InputReference", "PredictionModel"]


class PredictionModel(str, Enum):
    """Kinematic model inside the NMPC."""

    PLANAR = "planar"  # Eq. 3
    TERRAIN = "terrain"  # Eq. 4


class AttitudeSource(str, Enum):
    """Roll/pitch over the horizon for the terrain-aware model."""

    MEASURED = "measured"  # the IMU's current values, held over the horizon
    PREVIEW = "preview"  # the reference's terrain preview at each horizon step


class InputReference(str, Enum):
    """u_ref of the R-weighted term of Eq. 11."""

    ZERO = "zero"  # the paper's conventional NMPC ("input amplitude weight")
    STRAIGHT = "straight"  # v_d on both tracks
    CURVATURE = "curvature"  # the paper's feed-forward, Eqs. 7-10
    CURVATURE_SLIP_AWARE = "curvature_slip_aware"  # feed-forward through the estimated ICR


class InitialGuess(str, Enum):
    """Initial guess of the OCP solver."""

    SHIFTED = "shifted"  # the previous solution shifted by one step
    FEEDFORWARD = "feedforward"  # the curvature feed-forward (the paper's improved NMPC)
