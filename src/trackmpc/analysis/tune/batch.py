"""One controller on a whole scenario set: the campaign runs of a trial, and their rows by entry.

Each entry of the set becomes a one-scenario campaign
(:class:`~trackmpc.analysis.campaign.CampaignSpec`:
the entry's scenario and overrides, the controller as the only variant, its parameters as
``controller.params``, the entry's first K seeds), expanded by
:func:`trackmpc.analysis.campaign.expand`
and executed by :func:`trackmpc.analysis.campaign.execute` on the local process pool or Dask, so a
trial runs exactly what a campaign over the same scenarios and seeds would run.  Rows are handed
back by entry, in the set's order, as soon as every run of an entry and of the entries before it has
finished (for pruning); within an entry they are sorted by seed index.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from trackmpc.analysis.campaign import RunTask, execute, expand, load_campaign
from trackmpc.analysis.tune.sets import ScenarioSet, SetEntry
from trackmpc.scenario.spec import merge_specs

__all__ = ["Batch", "run_batch", "set_batch"]

#: Called with (entry index, entry, its rows) when entries 0..index have all finished.
EntryDone = Callable[[int, SetEntry, list[dict[str, Any]]], None]


@dataclass(frozen=True)
class Batch:
    """The runs of one controller on a scenario set.

    Attributes
    ----------
    scenario_set : ScenarioSet
    controller : str
    params : mapping
        The controller's parameters (``controller.params`` of every run).
    tasks : tuple of tuple of RunTask
        The runs of each entry, in the set's order.
    """

    scenario_set: ScenarioSet
    controller: str
    params: Mapping[str, Any]
    tasks: tuple[tuple[RunTask, ...], ...]

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return sum(len(t) for t in self.tasks)


def set_batch(
    scenario_set: ScenarioSet,
    controller: str,
    params: Mapping[str, Any] | None = None,
    *,
    seeds: int | None = None,
    duration_s: float | None = None,
    deadline_s: float | None = None,
) -> Batch:
    """The runs of ``controller`` with ``params`` on every entry of ``scenario_set``.

    Parameters
    ----------
    seeds : int, optional
        Seeds per entry (the first K of each entry's; None: all it declares).
    duration_s : float, optional
        Shorter runs than the set's ``duration_s`` / the scenarios' (s).
    deadline_s : float, optional
        The controllers' step deadline instead of the scenarios' (``controller.deadline_s``, a
        setting of every controller), e.g. generous for results that do not depend on the
        machine's load.
    """
    duration = duration_s if duration_s is not None else scenario_set.duration_s
    per_entry = []
    for entry in scenario_set.entries:
        overrides: dict[str, Any] = dict(entry.overrides)
        if params:
            overrides = merge_specs(overrides, {"controller": {"params": dict(params)}})
        if deadline_s is not None:
            overrides = merge_specs(overrides, {"controller": {"deadline_s": float(deadline_s)}})
        spec = load_campaign(
            {
                "name": f"{scenario_set.name}/{entry.name}",
                "scenarios": [entry.scenario],
                "variants": [controller],
                "overrides": overrides,
                "duration_s": duration,
                "seeds": {
                    "count": scenario_set.seed_count(entry, seeds),
                    "base": scenario_set.seeds_of(entry).base,
                },
            }
        )
        # relative scenario paths are the set file's, as load_campaign does for a campaign file
        spec._base_dir = None if entry.base_dir is None else str(entry.base_dir)
        per_entry.append(tuple(expand(spec)))
    return Batch(
        scenario_set=scenario_set,
        controller=controller,
        params=dict(params or {}),
        tasks=tuple(per_entry),
    )


def run_batch(
    batch: Batch,
    *,
    backend: str = "local",
    workers: int = 1,
    scheduler: Any = None,
    entry_done: EntryDone | None = None,
    run_done: Callable[[int, int], None] | None = None,
) -> list[list[dict[str, Any]]]:
    """Execute a batch; returns the rows of each entry (set order; seed order within).

    ``entry_done(index, entry, rows)`` is called in set order as soon as entries 0..index have
    finished; an exception it raises (``optuna.TrialPruned``) stops the batch, cancelling the
    runs not finished (:func:`trackmpc.analysis.campaign.execute`).  ``run_done(done, total)`` is
    called after every run.
    """
    entries = batch.scenario_set.entries
    where: dict[str, int] = {t.run_id: i for i, tasks in enumerate(batch.tasks) for t in tasks}
    rows: list[list[dict[str, Any]]] = [[] for _ in entries]
    reported = 0
    done = 0

    def finished(row: dict[str, Any]) -> None:
        nonlocal reported, done
        rows[where[row["run_id"]]].append(row)
        done += 1
        if run_done is not None:
            run_done(done, batch.n_runs)
        while reported < len(entries) and len(rows[reported]) == len(batch.tasks[reported]):
            rows[reported].sort(key=lambda r: r["seed_index"])
            index = reported
            reported += 1
            if entry_done is not None:
                entry_done(index, entries[index], rows[index])

    flat: Sequence[RunTask] = [t for tasks in batch.tasks for t in tasks]
    execute(flat, finished, backend=backend, workers=workers, scheduler=scheduler)
    return rows
