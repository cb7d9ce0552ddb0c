"""Running a campaign: expand the spec, prepare the output folder, execute the runs not done yet
and consolidate the results table.

A failing run (a scenario error, an exception in the simulation or the metrics) becomes a row
with ``status = "failed"`` and its ``error``; the campaign goes on.  Ctrl-C (KeyboardInterrupt)
keeps every finished run, consolidates ``results.parquet`` and re-raises; ``resume=True`` then
skips the run_ids already present.  A non-empty output folder is never written into without
``resume`` or ``overwrite``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import pandas as pd

from trackmpc.analysis.campaign.executors import check_scheduler, execute
from trackmpc.analysis.campaign.expansion import expand
from trackmpc.analysis.campaign.spec import CampaignSpec, load_campaign
from trackmpc.analysis.campaign.store import (
    _RESULTS,
    _consolidate,
    _finished_ids,
    _grid_types,
    _normalise,
    _read_meta,
    _record_session,
    _restore_parts,
    _write_meta,
    _write_part,
    open_campaign_folder,
)
from trackmpc.errors import CampaignError

__all__ = ["run_campaign"]

_LOG = logging.getLogger(__name__)


def run_campaign(
    spec: CampaignSpec | str | Path,
    out_dir: str | Path,
    backend: Literal["local", "dask"] = "local",
    workers: int = 1,
    scheduler: Any = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Run every run of a campaign and return the results table (one row per run).

    Parameters
    ----------
    spec : CampaignSpec, or a built-in name or YAML path for :func:`load_campaign`
    out_dir : folder of the results (see the module docstring); must be empty or absent unless
        ``resume`` or ``overwrite``.
    backend : ``"local"`` (worker processes; ``workers=1`` runs in this process) or ``"dask"``.
    workers : number of worker processes (local, or of the Dask LocalCluster started when no
        ``scheduler`` is given).
    scheduler : Dask only: a scheduler address (``"tcp://host:8786"``) or a
        ``distributed.Client`` to use as is (e.g. on an in-process ``LocalCluster``).
    resume : skip the runs whose results are already in ``out_dir``.
    overwrite : delete the files the campaign and its report wrote in ``out_dir`` first (those
        its manifest lists; a file trackmpc did not write is never deleted or replaced).
    progress : called in this process as ``progress(done, total)`` once at the start (``done``
        counts the runs skipped by ``resume``) and after every finished run.

    Returns the table of :func:`load_results`: rows in expansion order, sorted by ``run_index``.
    KeyboardInterrupt (or any other exception) keeps the finished runs, consolidates
    ``results.parquet`` and re-raises.
    """
    if not isinstance(spec, CampaignSpec):
        spec = load_campaign(spec)
    if backend not in ("local", "dask"):
        raise CampaignError(f"backend {backend!r} is not known: choose 'local' or 'dask'")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignError(f"workers = {workers!r} is not allowed: give an integer >= 1")
    if scheduler is not None and backend != "dask":
        raise CampaignError("scheduler is only used by backend='dask'")
    if backend == "dask" and isinstance(scheduler, str):
        check_scheduler(scheduler)  # before anything is written
    tasks = expand(spec)
    started = time.perf_counter()
    out = open_campaign_folder(
        out_dir, spec, resume=resume, overwrite=overwrite, run_ids=[t.run_id for t in tasks]
    )
    sessions = _read_meta(out.root).get("sessions", []) if resume else ()
    _write_meta(out, spec, tasks, sessions)
    if resume:
        _restore_parts(out)
    done_ids = _finished_ids(out) if resume else set()
    todo = [t for t in tasks if t.run_id not in done_ids]
    total = len(tasks)
    done = total - len(todo)
    _LOG.info(
        "campaign %s: %d runs, %d already done, %d to run (%s, %d workers)",
        spec.name,
        total,
        done,
        len(todo),
        backend,
        workers,
    )
    if progress is not None:
        progress(done, total)
    grid, grid_types = _grid_types(tasks)

    def finished(row: dict[str, Any]) -> None:
        nonlocal done
        _write_part(out, row["run_id"], _normalise(pd.DataFrame([row]), grid, grid_types))
        done += 1
        if progress is not None:
            progress(done, total)

    try:
        if todo:
            execute(todo, finished, backend=backend, workers=workers, scheduler=scheduler)
    except BaseException as exc:
        _record_session(
            out, time.perf_counter() - started, done - (total - len(todo)), backend, workers
        )
        _LOG.warning(
            "campaign %s interrupted (%s) after %d of %d runs; keeping the finished runs",
            spec.name,
            type(exc).__name__,
            done,
            total,
        )
        try:
            _consolidate(out, tasks)
        except Exception:  # do not mask the interruption
            _LOG.exception("could not consolidate %s", out.root / _RESULTS)
        raise
    df = _consolidate(out, tasks)
    _record_session(out, time.perf_counter() - started, len(todo), backend, workers)
    failed = int((df["status"] == "failed").sum())
    _LOG.info("campaign %s finished: %d runs, %d failed", spec.name, len(df), failed)
    return df
