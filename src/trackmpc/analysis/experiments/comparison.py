"""Comparing controller variants on one scenario: :func:`compare` and its :class:`Comparison`.

Every variant runs on the same built scenario (same plant, same noise seed), so two runs differ
only by their controller.  A :class:`Comparison` gives each variant's indicators (mean, std, max
and RMS of the absolute deviations of :mod:`trackmpc.sim.metrics`; mean, std, p99 and max of
the
solve and step times) and their change against the baseline variant::

    relative_change = 100 (value_variant - value_baseline) / value_baseline      (%)

and the ``compare --json`` object of the public contract (:meth:`Comparison.to_json`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from trackmpc.errors import InvalidParameterError
from trackmpc.io.runlog import RunLog
from trackmpc.scenario.run import prepare, run_setup
from trackmpc.scenario.spec import Scenario
from trackmpc.sim.metrics import RunMetrics
from trackmpc.sim.setup import SimulationSetup

__all__ = ["Comparison", "VariantResult", "compare", "run_variant"]


@dataclass(frozen=True)
class VariantResult:
    """One variant's run: its log, metrics and wall time."""

    variant: str
    log: RunLog
    metrics: RunMetrics
    wall_s: float


@dataclass(frozen=True)
class Comparison:
    """Result of :func:`compare`."""

    scenario: Scenario
    setup: SimulationSetup
    results: dict[str, VariantResult]
    baseline: str = "conventional"

    def indicator(self, variant: str, name: str) -> dict[str, float]:
        """``{"mean", "std", "max"}`` of an indicator (``solve_ms`` from the solve statistics)."""
        m = self.results[variant].metrics
        if name in ("solve_ms", "step_ms"):
            timing = getattr(m, name)
            return {k: timing[k] for k in ("mean", "std", "p99", "max")}
        stats = getattr(m, name.removeprefix("true_"))
        return {"mean": stats.mean, "std": stats.std, "max": stats.max, "rms": stats.rms}

    def relative_change(self, variant: str, name: str, stat: str = "mean") -> float:
        """(variant - baseline) / baseline in percent."""
        base = self.indicator(self.baseline, name)[stat]
        value = self.indicator(variant, name)[stat]
        return 100.0 * (value - base) / base if base else math.nan

    def to_json(self) -> dict[str, Any]:
        """The ``compare --json`` object (keys fixed by the public contract)."""
        out: dict[str, Any] = {
            "scenario": self.scenario.name,
            "baseline": self.baseline,
            "variants": {},
        }
        for name, res in self.results.items():
            m = res.metrics
            out["variants"][name] = {
                **{
                    k: _stats_dict(getattr(m, k))
                    for k in (
                        "tracking_cm",
                        "lateral_cm",
                        "longitudinal_cm",
                        "heading_rad",
                        "measured_tracking_cm",
                        "measured_lateral_cm",
                        "measured_longitudinal_cm",
                        "measured_heading_rad",
                        "global_x_cm",
                        "global_y_cm",
                        "measured_global_x_cm",
                        "measured_global_y_cm",
                    )
                },
                "rtk_fixed_fraction": m.rtk_fixed_fraction,
                "solve_ms": {k: m.solve_ms[k] for k in ("mean", "std", "p99", "max")},
                "step_ms": {k: m.step_ms[k] for k in ("mean", "std", "p99", "max")},
                "deadline_misses": m.deadline_misses,
                "constraint_violations": m.constraint_violations,
                "slack_activations": m.slack_activations,
                "smoothness_mps": m.smoothness_mps,
                "end_reason": m.end_reason,
                "warnings": list(res.log.metadata.get("warnings") or ()),
            }
        return out


def _stats_dict(stats: Any) -> dict[str, float]:
    return {"mean": stats.mean, "std": stats.std, "max": stats.max, "rms": stats.rms}


def run_variant(
    setup: SimulationSetup, variant: Any, progress: Callable[[float], None] | None = None
) -> VariantResult:
    """Simulate one variant (anything :func:`trackmpc.scenario.run` takes as ``controller``) on a
    built
    scenario and compute its metrics."""
    result = run_setup(setup, variant, progress=progress)
    return VariantResult(
        variant=result.controller_name, log=result.log, metrics=result.metrics, wall_s=result.wall_s
    )


def compare(
    scenario: Scenario | str,
    variants: tuple[Any, ...] = ("conventional", "improved"),
    seed: int | None = None,
    duration_s: float | None = None,
    progress: Callable[[str, float], None] | None = None,
    baseline: str | None = None,
) -> Comparison:
    """Run each variant on the same scenario, plant and noise seed.

    ``variants`` are controller names (or anything :func:`trackmpc.scenario.run` takes);
    ``baseline`` is the variant the changes are computed against (default: ``conventional`` if
    present, else the first).  ``progress(variant, fraction)`` is called while each run proceeds.
    """
    sc, setup = prepare(scenario, seed=seed, duration_s=duration_s)
    results: dict[str, VariantResult] = {}
    for variant in variants:
        label = variant if isinstance(variant, str) else getattr(variant, "name", str(variant))
        cb = (lambda f, n=label: progress(n, f)) if progress is not None else None
        res = run_variant(setup, variant, cb)
        if res.variant in results:
            raise InvalidParameterError(
                f"variants: two controllers are named {res.variant!r}; "
                "give each run a distinct name"
            )
        results[res.variant] = res
    if baseline is None:
        baseline = "conventional" if "conventional" in results else next(iter(results))
    elif baseline not in results:
        raise InvalidParameterError(
            f"baseline = {baseline!r} is not allowed: it must be one of "
            f"the variants run ({', '.join(results)})"
        )
    return Comparison(scenario=sc, setup=setup, results=results, baseline=baseline)
