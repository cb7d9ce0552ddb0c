"""The indicators of a campaign's results table in words: ``tracking_cm_mean`` -> "Mean tracking
deviation (cm)", for report captions and figure axes."""

from __future__ import annotations

__all__ = ["indicator_label"]

_QUANTITIES = {
    "tracking_cm": "tracking deviation (cm)",
    "lateral_cm": "lateral deviation (cm)",
    "longitudinal_cm": "longitudinal deviation (cm)",
    "heading_rad": "heading deviation (rad)",
    "solve_ms": "OCP solve time (ms)",
    "step_ms": "controller step time (ms)",
}
_STATISTICS = {
    "mean": "Mean",
    "std": "Standard deviation of the",
    "max": "Maximum",
    "rms": "RMS",
    "p99": "99th-percentile",
    "median": "Median",
}
_COUNTS = {
    "deadline_misses": "Deadline misses (steps)",
    "slack_activations": "Slack activations (steps)",
    "constraint_violations": "Constraint violations (steps)",
    "smoothness_mps": "Mean command change per step (m/s)",
    "steps": "Control steps",
    "wall_s": "Wall time of the run (s)",
    "cpu_s": "CPU time of the run (s)",
}


def indicator_label(column: str) -> str:
    """An indicator column of the results table in words (the column itself if unknown)."""
    if column in _COUNTS:
        return _COUNTS[column]
    quantity, _, statistic = column.rpartition("_")
    if quantity in _QUANTITIES and statistic in _STATISTICS:
        return f"{_STATISTICS[statistic]} {_QUANTITIES[quantity]}"
    return column
