"""The runs of a study (:mod:`trackmpc.analysis.tune.study`) and of a validation: where they
execute (one Dask client held for the whole study), one controller's rows per set entry, the
reference's per-entry normalisers, the objective of one Optuna trial (its batch, the intermediate
value reported after every entry, pruning, the trial's user attributes) and the :class:`TrialReport`
the ``on_trial`` callback gets after every trial.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from trackmpc.analysis.tune.batch import Batch, run_batch, set_batch
from trackmpc.analysis.tune.dimensions import SearchSpace
from trackmpc.analysis.tune.objective import Objective
from trackmpc.analysis.tune.sets import ScenarioSet, SetEntry
from trackmpc.analysis.tune.settings import StudySettings
from trackmpc.analysis.tune.storage import _optuna
from trackmpc.scenario.preset import plain

__all__ = ["TrialReport"]


@dataclass(frozen=True)
class TrialReport:
    """What :func:`~trackmpc.analysis.tune.study.tune` tells its ``on_trial`` callback after every
    trial."""

    number: int
    state: str  # COMPLETE | PRUNED | FAIL
    value: float | None  # the objective (PRUNED: the last reported one)
    best_number: int | None
    best_value: float | None
    entries_done: int
    entries: int
    wall_s: float


@contextmanager
def _backend(settings: StudySettings) -> Iterator[Any]:
    """The scheduler argument of every batch: one Dask client held for the whole study."""
    if settings.backend != "dask":
        yield settings.scheduler
        return
    from trackmpc.analysis.campaign import dask_client

    with dask_client(settings.workers, settings.scheduler) as client:
        yield client


def _batch(
    scenario_set: ScenarioSet,
    controller: str,
    params: Mapping[str, Any] | None,
    settings: StudySettings,
) -> Batch:
    """The runs of ``controller`` with ``params`` on the set, as the study's settings ask."""
    return set_batch(
        scenario_set,
        controller,
        params,
        seeds=settings.seeds,
        duration_s=settings.duration_s,
        deadline_s=settings.deadline_s,
    )


def _rows_by_entry(
    scenario_set: ScenarioSet,
    controller: str,
    params: Mapping[str, Any] | None,
    settings: StudySettings,
    scheduler: Any,
    on_run: Callable[[int, int], None] | None = None,
) -> dict[str, list[dict[str, Any]]]:
    batch = _batch(scenario_set, controller, params, settings)
    rows = run_batch(
        batch,
        backend=settings.backend,
        workers=settings.workers,
        scheduler=scheduler,
        run_done=on_run,
    )
    return {e.name: r for e, r in zip(scenario_set.entries, rows)}


def _scales(
    objective: Objective,
    scenario_set: ScenarioSet,
    settings: StudySettings,
    scheduler: Any,
    on_run: Callable[[int, int], None] | None = None,
) -> tuple[dict[str, dict[str, float]], dict[str, list[dict[str, Any]]]]:
    """Per-entry normalisers from the reference's runs (and those rows)."""
    if objective.reference is None:
        return {e.name: objective.scales([], e.name) for e in scenario_set.entries}, {}
    rows = _rows_by_entry(scenario_set, objective.reference, None, settings, scheduler, on_run)
    return {name: objective.scales(r, name) for name, r in rows.items()}, rows


def _trial_function(
    controller: str,
    sset: ScenarioSet,
    obj: Objective,
    sp: SearchSpace,
    scales: Mapping[str, Mapping[str, float]],
    settings: StudySettings,
    scheduler: Any,
    on_run: Callable[[int, int], None] | None,
) -> Callable[[Any], float]:
    optuna = _optuna()
    weights = [e.weight for e in sset.entries]

    def evaluate(trial: Any) -> float:
        start = time.perf_counter()
        params = sp.params(sp.suggest(trial))
        trial.set_user_attr("params", plain(params))
        scores: list[float] = []
        means: dict[str, dict[str, float]] = {}
        failed = violations = 0

        def entry_done(index: int, entry: SetEntry, rows: list[dict[str, Any]]) -> None:
            nonlocal failed, violations
            scores.append(obj.entry_score(rows, scales[entry.name]))
            means[entry.name] = obj.means(rows)
            failed += sum(
                r.get("status") != "ok" or r.get("end_reason") != "completed" for r in rows
            )
            violations += sum(int(r.get("constraint_violations") or 0) > 0 for r in rows)
            _trial_attrs(trial, sset, scores, means, failed, violations, start)
            trial.report(obj.combine(scores, weights[: len(scores)]), index)
            if index + 1 < len(sset.entries) and trial.should_prune():
                raise optuna.TrialPruned(
                    f"pruned after entry {index + 1} of {len(sset.entries)} ({entry.name})"
                )

        batch = _batch(sset, controller, params, settings)
        run_batch(
            batch,
            backend=settings.backend,
            workers=settings.workers,
            scheduler=scheduler,
            entry_done=entry_done,
            run_done=on_run,
        )
        return obj.combine(scores, weights)

    return evaluate


def _trial_attrs(
    trial: Any,
    sset: ScenarioSet,
    scores: list[float],
    means: Mapping[str, Mapping[str, float]],
    failed: int,
    violations: int,
    start: float,
) -> None:
    trial.set_user_attr("entry_scores", {e.name: s for e, s in zip(sset.entries, scores)})
    trial.set_user_attr("entry_means", plain(dict(means)))
    trial.set_user_attr("failed_runs", int(failed))
    trial.set_user_attr("violating_runs", int(violations))
    trial.set_user_attr("wall_s", time.perf_counter() - start)


def _reporter(
    sset: ScenarioSet, on_trial: Callable[[TrialReport], None]
) -> Callable[[Any, Any], None]:
    def callback(study: Any, trial: Any) -> None:
        try:
            best = study.best_trial
        except ValueError:  # no complete trial yet
            best = None
        value = trial.value
        if value is None and trial.intermediate_values:
            value = trial.intermediate_values[max(trial.intermediate_values)]
        on_trial(
            TrialReport(
                number=trial.number,
                state=trial.state.name,
                value=value,
                best_number=None if best is None else best.number,
                best_value=None if best is None else best.value,
                entries_done=len(trial.user_attrs.get("entry_scores", {})),
                entries=len(sset.entries),
                wall_s=float(trial.user_attrs.get("wall_s", math.nan)),
            )
        )

    return callback
