"""Several controllers on one scenario set, with paired statistics: the README's headline table.

:func:`compare_on_set` runs every controller (a registered name or a preset file's choice) on
every entry x seed of a set -- the same runs :func:`~trackmpc.analysis.tune.validate` makes, so the
same noise for every controller (common random numbers) -- and summarises each entry with
:func:`trackmpc.analysis.campaign.summarise`: per controller and indicator the mean with a 95 %
bootstrap interval, and the paired difference of every controller to the *first* one (the one under
test) with a two-sided Wilcoxon signed-rank p-value over the seeds.

The result and the paired rule that decides who wins are in
:mod:`~trackmpc.analysis.tune.comparison`
(:class:`~trackmpc.analysis.tune.comparison.SetComparison`), its Markdown report and files in
:mod:`~trackmpc.analysis.tune.compare_report`; every name of ``__all__`` is importable from here.

Typical use (the README's test-set table)::

    trackmpc tune --compare adaptive,conventional,improved,docs/tuning/kanayama/preset.yaml \\
        --set test --seeds 20 --workers 2 --deadline-s 1 --out docs/test-set
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from trackmpc.analysis.campaign.stats import summarise
from trackmpc.analysis.tune.batch import run_batch, set_batch
from trackmpc.analysis.tune.comparison import INDICATORS, SetComparison
from trackmpc.analysis.tune.comparison import (
    VERDICT_INDICATORS as VERDICT_INDICATORS,  # importable here
)
from trackmpc.analysis.tune.sets import ScenarioSet, load_set
from trackmpc.control.registry import ControllerChoice, resolve
from trackmpc.errors import TuneError

__all__ = [
    "compare_on_set",
    "comparison_from_runs",
]


def compare_on_set(
    choices: Sequence[ControllerChoice | str],
    scenario_set: ScenarioSet | str | Path,
    *,
    labels: Sequence[str] | None = None,
    seeds: int | None = None,
    duration_s: float | None = None,
    deadline_s: float | None = None,
    backend: str = "local",
    workers: int = 1,
    scheduler: Any = None,
    alpha: float = 0.01,
    indicators: Sequence[str] = INDICATORS,
    reuse: pd.DataFrame | None = None,
    on_run: Callable[[int, int], None] | None = None,
    on_controller: Callable[[str, pd.DataFrame], None] | None = None,
) -> SetComparison:
    """Run every controller on every entry x seed of a set and summarise (module docstring).

    Parameters
    ----------
    choices : sequence of ControllerChoice or str
        The controllers; the first is the one under test (the baseline of the paired
        differences).
    labels : sequence of str, optional
        Their names in the tables (default: the choices' names); must be unique.
    seeds, duration_s, deadline_s
        As for :func:`~trackmpc.analysis.tune.set_batch`.
    alpha : float
        Significance level of a win, in (0, 1).
    reuse : DataFrame, optional
        The ``runs`` of an earlier comparison (``runs.csv``): a controller whose label, name,
        parameters and runs (entries x seeds, duration, deadline) are all there is not run
        again (an interrupted or extended comparison continues).
    on_run : callable, optional
        ``on_run(done, total)``: once before the first run (``done = 0``) and after every
        finished run; ``total`` counts the runs to make (those in ``reuse`` are not made).
    on_controller : callable, optional
        ``on_controller(label, runs)`` after each controller's runs are complete, with every run
        so far (the reused ones too), so that a caller can save them: an interrupted
        comparison then resumes from there (``reuse``).
    """
    sset = scenario_set if isinstance(scenario_set, ScenarioSet) else load_set(scenario_set)
    picked = tuple(ControllerChoice(name=c) if isinstance(c, str) else c for c in choices)
    if len(picked) < 2:
        raise TuneError(
            f"{len(picked)} controller(s) are not enough for a comparison: give at least two"
        )
    names = tuple(labels) if labels is not None else tuple(c.name for c in picked)
    if len(names) != len(picked) or len(set(names)) != len(names):
        raise TuneError(f"labels {list(names)} are not allowed: one unique label per controller")
    if not (0.0 < alpha < 1.0):
        raise TuneError(f"alpha = {alpha!r} is not allowed: it must be in (0, 1)")
    for c in picked:
        resolve(c.name)
    plans = []  # (label, choice, params, batch, rows kept from ``reuse`` or None)
    for label, choice in zip(names, picked):
        batch = set_batch(
            sset,
            choice.name,
            choice.params,
            seeds=seeds,
            duration_s=duration_s,
            deadline_s=deadline_s,
        )
        params = _params_key(choice, sset)
        plans.append(
            (
                label,
                choice,
                params,
                batch,
                _reusable(reuse, label, choice.name, params, batch, sset),
            )
        )
    total = sum(batch.n_runs for *_, batch, kept in plans if kept is None)
    done = 0
    if on_run is not None:
        on_run(0, total)
    frames = []
    for label, choice, params, batch, kept in plans:
        if kept is not None:
            frames.append(kept)
            continue
        offset = done

        def progress(finished: int, _n: int, offset: int = offset) -> None:
            if on_run is not None:
                on_run(offset + finished, total)

        rows = run_batch(
            batch, backend=backend, workers=workers, scheduler=scheduler, run_done=progress
        )
        done += batch.n_runs
        for entry, entry_rows in zip(sset.entries, rows):
            frames.append(
                pd.DataFrame(
                    [
                        dict(
                            r,
                            entry=entry.name,
                            variant=label,
                            controller=choice.name,
                            params=params,
                        )
                        for r in entry_rows
                    ]
                )
            )
        if on_controller is not None:
            on_controller(label, pd.concat(frames, ignore_index=True))
    runs = pd.concat(frames, ignore_index=True)
    summary = summarise(runs, baseline=names[0], indicators=tuple(indicators), by=["entry"])
    return SetComparison(
        scenario_set=sset, labels=names, choices=picked, runs=runs, summary=summary, alpha=alpha
    )


def comparison_from_runs(
    runs: pd.DataFrame,
    choices: Sequence[ControllerChoice],
    labels: Sequence[str],
    scenario_set: ScenarioSet | str | Path,
    *,
    alpha: float = 0.01,
    indicators: Sequence[str] = INDICATORS,
) -> SetComparison:
    """The comparison of runs made earlier (a ``runs.csv``, or several concatenated), for the
    given controllers in this order; the statistics are computed again from the runs."""
    sset = scenario_set if isinstance(scenario_set, ScenarioSet) else load_set(scenario_set)
    names = tuple(labels)
    missing = [n for n in names if n not in set(runs["variant"])]
    if missing:
        raise TuneError(
            f"the runs have no controller(s) {missing}: they have {sorted(set(runs['variant']))}"
        )
    runs = runs[runs["variant"].isin(names)].reset_index(drop=True)
    summary = summarise(runs, baseline=names[0], indicators=tuple(indicators), by=["entry"])
    return SetComparison(
        scenario_set=sset,
        labels=names,
        choices=tuple(choices),
        runs=runs,
        summary=summary,
        alpha=alpha,
    )


def _params_key(choice: ControllerChoice, sset: ScenarioSet) -> str:
    """What a reused run is matched on, as canonical JSON: the choice's parameters, the
    trackmpc version and a digest of the configuration the controller resolves to on the
    set's first entry (so a changed preset is not mistaken for the old one)."""
    import hashlib

    from trackmpc._version import __version__
    from trackmpc.control.describe import describe
    from trackmpc.scenario.preset import plain
    from trackmpc.scenario.run import context_for, make_controller, prepare

    first = sset.entries[0]
    _, setup = prepare(first.source, overrides=first.overrides)
    try:
        config = describe(make_controller(setup, choice, clock=context_for(setup).clock))
    except Exception:
        config = {"params": None}
    digest = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode())
    return json.dumps(
        {
            "params": plain(dict(choice.params)),
            "trackmpc": __version__,
            "config": digest.hexdigest()[:16],
        },
        sort_keys=True,
    )


def _reusable(
    reuse: pd.DataFrame | None, label: str, name: str, params: str, batch: Any, sset: ScenarioSet
) -> pd.DataFrame | None:
    """The earlier rows of this controller if they are exactly the runs of ``batch`` (their
    entries named after this set's)."""
    if (
        reuse is None
        or reuse.empty
        or not {"variant", "controller", "params", "run_id"} <= set(reuse.columns)
    ):
        return None
    rows = reuse[
        (reuse["variant"] == label)
        & (reuse["controller"] == name)
        & (reuse["params"].astype(str) == params)
    ]
    entry_of = {t.run_id: e.name for e, tasks in zip(sset.entries, batch.tasks) for t in tasks}
    if set(rows["run_id"].astype(str)) != set(entry_of) or len(rows) != len(entry_of):
        return None
    rows = rows.copy()
    rows["entry"] = [entry_of[str(i)] for i in rows["run_id"]]
    return rows
