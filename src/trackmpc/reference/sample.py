"""The values of a reference at query times: :class:`ReferenceSample` and its column layout."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["COLUMNS", "N_COLS", "SPEED", "ReferenceSample", "S", "T", "new_sample"]

#: The sample table's columns, in the order of :class:`ReferenceSample`'s fields.
COLUMNS = (
    "t_s",
    "s_m",
    "x_m",
    "y_m",
    "z_m",
    "theta_rad",
    "curvature_per_m",
    "speed_mps",
    "pitch_rad",
    "roll_rad",
)
#: Indices of the time, arc-length and speed columns; the number of columns.
T, S, SPEED = 0, 1, 7
N_COLS = len(COLUMNS)


@dataclass(frozen=True, kw_only=True)
class ReferenceSample:
    """Reference values at a set of query times, each an ndarray of the query's shape.

    Attributes
    ----------
    t_s : query time (s); s_m : arc length (m); x_m, y_m, z_m : world position (m);
    theta_rad : heading, unwrapped (rad); curvature_per_m : path curvature, left positive (1/m);
    speed_mps : reference speed (m/s), 0 outside the reference's time span;
    pitch_rad, roll_rad : terrain attitude preview (rad).
    """

    t_s: np.ndarray
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    theta_rad: np.ndarray
    curvature_per_m: np.ndarray
    speed_mps: np.ndarray
    pitch_rad: np.ndarray
    roll_rad: np.ndarray

    @property
    def pose(self) -> np.ndarray:
        """``[x, y, theta]`` per sample, shape (..., 3)."""
        return np.stack((self.x_m, self.y_m, self.theta_rad), axis=-1)

    def __len__(self) -> int:
        return int(np.size(self.t_s))


def new_sample(columns: Any) -> ReferenceSample:
    """A :class:`ReferenceSample` of the ``COLUMNS`` values in order, built without the keyword
    ``__init__`` of the frozen dataclass (a third of a horizon look-up's time).  Equivalent to
    ``ReferenceSample(**dict(zip(COLUMNS, columns)))``: the class has no ``__post_init__`` and no
    slots (keep it so, or drop this shortcut)."""
    sample = object.__new__(ReferenceSample)
    sample.__dict__.update(zip(COLUMNS, columns))
    return sample
