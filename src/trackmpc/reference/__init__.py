"""Reference trajectories: waypoints or built-in shapes -> a time-parameterised path with preview.

:meth:`Reference.from_waypoints` fits a spline through waypoints, resamples it evenly in arc
length, computes heading and curvature (Eq. 6), a speed profile limited in lateral and
longitudinal acceleration, the time along the path and, with a terrain, the height and attitude
preview (the steps and their equations: :mod:`trackmpc.reference.build`).
:func:`reference_from_shape` does the same along a built-in shape
(:mod:`trackmpc.reference.shapes`).  Look-ups by time or arc length and the projection of world
points onto the path are :class:`Reference` methods (:mod:`trackmpc.reference.table`,
:mod:`trackmpc.reference.projection`).

The path is always driven forwards: reversing is not supported.  A waypoint sequence that doubles
back gives either a tight loop in the spline or, for collinear waypoints, a cusp (a heading jump
of ~180 deg); :class:`~trackmpc.control.nmpc.controller.TrackingController` rejects a reference
with a cusp at construction, naming its arc length.
"""

from trackmpc.errors import InvalidReferenceError
from trackmpc.reference.build import (
    DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2,
    DUPLICATE_TOLERANCE_M,
    increment_limited_acceleration,
)
from trackmpc.reference.projection import DEFAULT_PROJECT_WINDOW_M
from trackmpc.reference.sample import ReferenceSample
from trackmpc.reference.shapes import (
    ReferenceShape,
    TurnDirection,
    keyhole_angle_rad,
    shape_parameters,
    shape_waypoints,
    slalom_arcs,
)
from trackmpc.reference.table import Reference, reference_from_shape

__all__ = [
    "DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2",
    "DEFAULT_PROJECT_WINDOW_M",
    "DUPLICATE_TOLERANCE_M",
    "InvalidReferenceError",
    "Reference",
    "ReferenceSample",
    "ReferenceShape",
    "TurnDirection",
    "increment_limited_acceleration",
    "keyhole_angle_rad",
    "reference_from_shape",
    "shape_parameters",
    "shape_waypoints",
    "slalom_arcs",
]
