"""Feature ablation: where each gain of the improved NMPC comes from.

:func:`ablate` switches each feature of the improved controller on alone over the conventional
NMPC ("conventional+feature") and off alone from the improved one ("improved-feature"); the
features beyond the paper (slip-aware feed-forward, terrain preview, sideslip compensation) are
added to the improved one instead ("improved+feature").  All runs share one built scenario and
seed.  :func:`ablation_json` is the ``ablate --json`` object.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from trackmpc.analysis.experiments.comparison import run_variant
from trackmpc.control.nmpc.options import (
    AttitudeSource,
    InitialGuess,
    InputReference,
    PredictionModel,
)
from trackmpc.control.nmpc.presets import ControllerConfig
from trackmpc.scenario.run import controller_config, prepare
from trackmpc.scenario.spec import Scenario
from trackmpc.sim.metrics import RunMetrics

__all__ = ["AblationRow", "ablate", "ablation_json"]


def _feature_switches() -> dict[
    str,
    tuple[
        Callable[[ControllerConfig], ControllerConfig],
        Callable[[ControllerConfig], ControllerConfig],
        bool,
    ],
]:
    """feature -> (switch on, switch off, part of the paper's improved NMPC)."""
    return {
        "terrain_model": (
            lambda c: replace(c, model=PredictionModel.TERRAIN),
            lambda c: replace(c, model=PredictionModel.PLANAR, attitude=AttitudeSource.MEASURED),
            True,
        ),
        "slip_estimation": (
            lambda c: replace(c, slip_estimation=True),
            lambda c: replace(c, slip_estimation=False, sideslip_compensation=False),
            True,
        ),
        "feedforward": (
            lambda c: replace(
                c, input_reference=InputReference.CURVATURE, initial_guess=InitialGuess.FEEDFORWARD
            ),
            lambda c: replace(
                c, input_reference=InputReference.ZERO, initial_guess=InitialGuess.SHIFTED
            ),
            True,
        ),
        "slip_aware_feedforward": (
            lambda c: replace(
                c,
                input_reference=InputReference.CURVATURE_SLIP_AWARE,
                initial_guess=InitialGuess.FEEDFORWARD,
                slip_estimation=True,
            ),
            lambda c: replace(c, input_reference=InputReference.CURVATURE),
            False,
        ),
        "terrain_preview": (
            lambda c: replace(c, model=PredictionModel.TERRAIN, attitude=AttitudeSource.PREVIEW),
            lambda c: replace(c, attitude=AttitudeSource.MEASURED),
            False,
        ),
        "sideslip_compensation": (
            lambda c: replace(c, sideslip_compensation=True, slip_estimation=True),
            lambda c: replace(c, sideslip_compensation=False),
            False,
        ),
    }


@dataclass(frozen=True)
class AblationRow:
    """One feature: its effect added to conventional and removed from (or added to) improved."""

    feature: str
    in_paper: bool
    alone: RunMetrics  # conventional + feature
    against_improved: RunMetrics  # improved - feature (paper features) or + feature (others)


def ablate(
    scenario: Scenario | str,
    seed: int | None = None,
    duration_s: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> tuple[dict[str, RunMetrics], list[AblationRow]]:
    """Feature ablation (module docstring); returns the two base variants' metrics and rows."""
    sc, setup = prepare(scenario, seed=seed, duration_s=duration_s)
    conv = controller_config(setup, "conventional")
    imp = controller_config(setup, "improved")

    def run(config: ControllerConfig, label: str) -> RunMetrics:
        cb = (lambda f: progress(label, f)) if progress is not None else None
        return run_variant(setup, replace(config, name=label), cb).metrics

    bases = {"conventional": run(conv, "conventional"), "improved": run(imp, "improved")}
    rows = []
    for feature, (on, off, in_paper) in _feature_switches().items():
        alone = run(on(conv), f"conventional+{feature}")
        other = run(
            off(imp) if in_paper else on(imp),
            f"improved-{feature}" if in_paper else f"improved+{feature}",
        )
        rows.append(
            AblationRow(feature=feature, in_paper=in_paper, alone=alone, against_improved=other)
        )
    return bases, rows


def ablation_json(
    scenario: str, bases: dict[str, RunMetrics], rows: list[AblationRow]
) -> dict[str, Any]:
    """JSON form of an ablation."""

    def brief(m: RunMetrics) -> dict[str, float]:
        return {
            "tracking_cm_mean": m.tracking_cm.mean,
            "lateral_cm_mean": m.lateral_cm.mean,
            "longitudinal_cm_mean": m.longitudinal_cm.mean,
            "heading_rad_mean": m.heading_rad.mean,
            "solve_ms_mean": m.solve_ms["mean"],
        }

    return {
        "scenario": scenario,
        "base": {k: brief(v) for k, v in bases.items()},
        "features": {
            r.feature: {
                "in_paper": r.in_paper,
                "alone_over_conventional": brief(r.alone),
                "against_improved": brief(r.against_improved),
            }
            for r in rows
        },
    }
