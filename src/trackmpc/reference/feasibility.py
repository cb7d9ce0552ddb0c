"""Can the vehicle drive this reference?  Checks made before a run, against the track limits.

A skid-steered vehicle at speed v on a path of curvature κ turns at ω = v·κ with its tracks at
``v ∓ (B/2)·ω`` (the ideal ICR, Eqs. 7-10's feed-forward): the outer track needs
``v·(1 + |κ|·B/2)``.  A reference whose speed alone exceeds the tracks' limit cannot be driven at
all; one whose outer track exceeds it in a curve is driven late there (the controller saturates
and falls behind).  A spline through sparse waypoints can also swing far outside them (a lens
between two rows instead of a headland turn); that is a path the user did not mean.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from trackmpc.reference.table import Reference

__all__ = ["OVERSHOOT_LIMIT_M", "overshoot_m", "reference_findings", "speed_limit_finding"]

#: How far a path may leave the polyline of its waypoints before it is reported (m): a smooth
#: corner of a headland turn departs by a decimetre or two, a swinging spline by metres.
OVERSHOOT_LIMIT_M = 0.3


def speed_limit_finding(reference: Reference, max_speed_mps: float) -> str | None:
    """Why the reference's own speed cannot be driven (None when it can)."""
    fastest = float(np.max(reference.speed_mps))
    if fastest <= max_speed_mps * (1.0 + 1e-9):
        return None
    return (
        f"its speed reaches {fastest:.3g} m/s, beyond the tracks' limit of {max_speed_mps:.3g} "
        "m/s (controller.max_speed_mps / limits): the vehicle cannot drive it"
    )


def overshoot_m(reference: Reference, waypoints: Sequence[Sequence[float]]) -> tuple[float, int]:
    """The largest distance of the path from the polyline of ``waypoints`` (m) and the index of
    the reference sample where it is."""
    w = np.asarray(waypoints, dtype=float)[:, :2]
    a, b = w[:-1], w[1:]  # segments (K, 2)
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    chunks = []
    for start in range(0, len(reference.points), 1024):  # (chunk, K) arrays stay small
        p = reference.points[start : start + 1024, :2]
        # projection of each point on each segment, clipped to the segment
        t = np.clip(np.einsum("mkj,kj->mk", p[:, None, :] - a[None], ab) / length2, 0.0, 1.0)
        nearest = a[None] + t[..., None] * ab[None]
        chunks.append(np.min(np.linalg.norm(p[:, None, :] - nearest, axis=2), axis=1))
    distance = np.concatenate(chunks)
    worst = int(np.argmax(distance))
    return float(distance[worst]), worst


def reference_findings(
    reference: Reference,
    *,
    track_gauge_m: float,
    max_speed_mps: float,
    waypoints: Sequence[Sequence[float]] | None = None,
    overshoot_limit_m: float = OVERSHOOT_LIMIT_M,
) -> list[str]:
    """What the vehicle cannot drive as asked (module docstring), one sentence each.

    Parameters
    ----------
    reference : Reference
    track_gauge_m : float
        Track gauge B (m).
    max_speed_mps : float
        The tracks' speed limit (m/s).
    waypoints : array_like, shape (N, 2) or (N, 3), optional
        The waypoints the reference was fitted through (checked for a swinging spline).
    overshoot_limit_m : float
        Reported distance of the path from the waypoints' polyline (m).
    """
    found = []
    too_fast = speed_limit_finding(reference, max_speed_mps)
    if too_fast is not None:
        found.append(f"the reference is not drivable: {too_fast}")
    else:
        kappa = np.abs(reference.curvature_per_m)
        outer = reference.speed_mps * (1.0 + 0.5 * track_gauge_m * kappa)
        k = int(np.argmax(outer))
        if outer[k] > max_speed_mps * (1.0 + 1e-9):
            found.append(
                f"the reference's curves ask the outer track for up to {outer[k]:.3g} m/s (at "
                f"s = {reference.s_m[k]:.1f} m, radius {1.0 / kappa[k]:.2f} m), beyond the "
                f"tracks' limit of {max_speed_mps:.3g} m/s: the vehicle falls behind there "
                "(slow down in curves with reference.max_lateral_accel_mps2)"
            )
    if waypoints is not None and len(waypoints) >= 2:
        distance, k = overshoot_m(reference, waypoints)
        if distance > overshoot_limit_m:
            x, y = reference.points[k, 0], reference.points[k, 1]
            found.append(
                f"the path through the waypoints swings {distance:.2f} m away from their "
                f"polyline (at x = {x:.1f} m, y = {y:.1f} m; more than {overshoot_limit_m:g} m): "
                "add waypoints where it turns, or use a shape"
            )
    return found
