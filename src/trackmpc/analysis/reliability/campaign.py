"""The fault campaign: every fault case of the study on every scenario, payload and seed.

The runs come from a campaign spec (:mod:`trackmpc.analysis.campaign`, by default the built-in
``faults``): each (scenario, grid point, seed, variant) is multiplied by the cases of
:data:`~trackmpc.analysis.reliability.cases.FAULT_CASES` and a fault-free case ``none``, all with
the same seed, so every faulted run has a paired fault-free one with the same sensor noise.  Each
fault starts ``fault_start_s`` into the run (by default 2 s before the scenario's first turn, at
least 8 s) and the run lasts ``after_s`` (25 s) beyond it.

Per run (:func:`run_fault_task`) a row holds the limit violations and non-finite commands (both
must be 0), the time to a stop (s), whether and how soon the run recovered (s), the mean and
maximum cross-track deviation (cm), the time with tracking lost (s) and the delay against the
paired fault-free run (s).  :func:`summarise` aggregates per case and decides pass or fail;
:func:`write_fault_campaign` writes the Markdown table, two CSV files and the figure.  Runs
execute in this process, in local worker processes or on Dask, like campaign runs.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackmpc.analysis.campaign import CampaignSpec, RunTask, expand, load_campaign
from trackmpc.analysis.reliability.cases import FAULT_CASES, FaultCase
from trackmpc.analysis.reliability.evaluate import recovery, stop_time
from trackmpc.analysis.reliability.study import fault_setup, run_case
from trackmpc.errors import CampaignError
from trackmpc.formatting import format_number
from trackmpc.io.files import OutputFolder
from trackmpc.model.limits import command_violations
from trackmpc.scenario.spec import load_scenario
from trackmpc.sim.metrics import compute_metrics, log_limits

__all__ = [
    "FAULT_CAMPAIGN_FILES",
    "CampaignFigure",
    "FaultTask",
    "fault_table_markdown_campaign",
    "fault_tasks",
    "run_fault_campaign",
    "run_fault_task",
    "run_keys",
    "summarise",
    "write_fault_campaign",
]

_LOG = logging.getLogger(__name__)

#: The fault-free run of each (scenario, grid point, seed).
NONE = "none"
#: Run length after the fault start (s).
AFTER_S = 25.0
#: Earliest fault start (s): after the start-up gate and the start transient.
EARLIEST_FAULT_S = 8.0


@dataclass(frozen=True)
class FaultTask:
    """One run of the fault campaign (picklable: it runs in worker processes)."""

    run: RunTask  # scenario, grid point, seed and variant (the campaign's expansion)
    case: str  # a FAULT_CASES name, or "none"
    fault_start_s: float | None = None  # None: 2 s before the scenario's first turn
    after_s: float = AFTER_S

    def inputs(self) -> dict[str, Any]:
        row = {
            k: v
            for k, v in self.run.inputs().items()
            if k not in ("run_index", "run_id", "duration_s")
        }
        return {**row, "case": self.case}


def fault_tasks(
    spec: CampaignSpec | str,
    cases: Sequence[str] | None = None,
    fault_start_s: float | None = None,
    after_s: float = AFTER_S,
    seeds: int | None = None,
) -> list[FaultTask]:
    """The runs of a fault campaign: the spec's runs (``seeds`` overrides its seed count) x the
    cases (default all of :data:`FAULT_CASES`) and the fault-free ``none``."""
    spec = spec if isinstance(spec, CampaignSpec) else load_campaign(spec)
    if seeds is not None:
        spec = spec.model_copy(update={"seeds": spec.seeds.model_copy(update={"count": seeds})})
    names = list(FAULT_CASES) if cases is None else list(cases)
    unknown = [n for n in names if n not in FAULT_CASES]
    if unknown:
        raise CampaignError(
            f"fault cases {unknown} are not known: choose from {', '.join(FAULT_CASES)}"
        )
    return [
        FaultTask(run, case, fault_start_s, after_s)
        for run in expand(spec)
        for case in (NONE, *names)
    ]


def _fault_start(reference: Any) -> float:
    """2 s before the first turn (|kappa| > 0.1 /m), at least EARLIEST_FAULT_S (s)."""
    turning = np.flatnonzero(np.abs(reference.curvature_per_m) > 0.1)
    t_turn = float(reference.t_s[turning[0]] - reference.start_time_s) if turning.size else 0.0
    return max(EARLIEST_FAULT_S, t_turn - 2.0)


def run_fault_task(task: FaultTask) -> dict[str, Any]:
    """Run one task and return its row (module docstring); a failing run is a row with
    ``error`` set, never an exception."""
    row = task.inputs()
    try:
        row.update(_evaluate_task(task))
        row["error"] = None
    except Exception as exc:  # one failing run must not end the campaign
        _LOG.warning("fault run %s / %s failed: %s", task.run.scenario, task.case, exc)
        row["error"] = f"{type(exc).__name__}: {exc}"
    return row


def _evaluate_task(task: FaultTask) -> dict[str, Any]:
    scenario = load_scenario(task.run.scenario_source, task.run.overrides)
    start = task.fault_start_s
    if start is None:
        start = _fault_start(fault_setup(scenario, None, None, None).reference)
    case = FAULT_CASES.get(task.case, FaultCase("fault-free")).shifted(start)
    setup = fault_setup(scenario, None, start + task.after_s, case)
    log = run_case(setup, case)
    t, status = np.asarray(log["t_s"]), np.asarray(log["status"])
    u = np.stack([log["cmd_v_sl_mps"], log["cmd_v_sr_mps"]], axis=1)
    t_start, t_end = case.window() if task.case != NONE else (start, start)
    stop = stop_time(t, status, t_start) if task.case != NONE else None
    recovered, recovery_s = recovery(t, status, t_end)
    metrics = compute_metrics(log, setup.reference)
    tracked = "ctrl_ref_t_s" if "ctrl_ref_t_s" in log.columns else "ref_t_s"
    return {
        "fault_start_s": start,
        "fault_end_s": t_end,
        "violations": int(np.sum(command_violations(u, log_limits(log)))),
        "nonfinite": int(np.sum(~np.all(np.isfinite(u), axis=1))),
        "stop_s": math.nan if stop is None else stop,
        "recovered": recovered,
        "recovery_s": recovery_s,
        "mean_cm": metrics.tracking_cm.mean,
        "max_cm": metrics.tracking_cm.max,
        "tracked_s": float(log[tracked][-1]),
        "lost_s": _tracking_lost_s(log, setup.period_s),
    }


def _tracking_lost_s(log: Any, period_s: float) -> float:
    """Time the controller reported ``tracking_lost`` (s)."""
    return period_s * sum("tracking_lost" in str(row).split(";") for row in log["faults"])


def _execute(
    tasks: Sequence[FaultTask],
    workers: int,
    backend: str,
    scheduler: Any,
    progress: Callable[[int, int], None] | None,
) -> list[dict[str, Any]]:
    """Rows of all tasks, in task order (this process, local worker processes or Dask)."""
    rows: list[dict[str, Any] | None] = [None] * len(tasks)
    done = 0

    def finished(i: int, row: dict[str, Any]) -> None:
        nonlocal done
        rows[i], done = row, done + 1
        if progress is not None:
            progress(done, len(tasks))

    if backend == "dask":
        from distributed import as_completed

        from trackmpc.analysis.campaign.executors import dask_client

        with dask_client(workers, scheduler) as client:
            futures = client.map(run_fault_task, list(tasks), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for future in as_completed(futures):
                finished(index[future.key], future.result())
    elif workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures import as_completed as completed

        with ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn")
        ) as pool:
            submitted = {pool.submit(run_fault_task, task): i for i, task in enumerate(tasks)}
            for done_future in completed(submitted):
                finished(submitted[done_future], done_future.result())
    else:
        for i, task in enumerate(tasks):
            finished(i, run_fault_task(task))
    return [r for r in rows if r is not None]


def run_fault_campaign(
    spec: CampaignSpec | str = "faults",
    *,
    cases: Sequence[str] | None = None,
    seeds: int | None = None,
    fault_start_s: float | None = None,
    after_s: float = AFTER_S,
    workers: int = 1,
    backend: str = "local",
    scheduler: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Run a fault campaign and return its table, one row per run (module docstring).

    ``backend`` is ``"local"`` (``workers`` processes; 1 = this process) or ``"dask"`` (a
    LocalCluster of ``workers`` processes, or ``scheduler``: an address or a Client).
    """
    if backend not in ("local", "dask"):
        raise CampaignError(f"backend {backend!r} is not known: choose 'local' or 'dask'")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignError(f"workers = {workers!r} is not allowed: give an integer >= 1")
    tasks = fault_tasks(spec, cases, fault_start_s, after_s, seeds)
    df = pd.DataFrame(_execute(tasks, workers, backend, scheduler, progress))
    return _with_delay(df)


def run_keys(df: pd.DataFrame) -> list[str]:
    """The columns that identify a run apart from its case (scenario, grid point, variant,
    seed): a faulted run and its fault-free pair agree on them."""
    return [c for c in df.columns if c not in _RESULT_COLUMNS and c != "case"]


def _with_delay(df: pd.DataFrame) -> pd.DataFrame:
    """``delay_s``: the tracked reference time lost against the paired fault-free run."""
    keys = run_keys(df)
    base = df[df["case"] == NONE].set_index(keys)["tracked_s"]
    paired = df.join(base.rename("base_tracked_s"), on=keys)
    df = df.copy()
    df["delay_s"] = (paired["base_tracked_s"] - paired["tracked_s"]).to_numpy()
    return df


_RESULT_COLUMNS = (
    "fault_start_s",
    "fault_end_s",
    "violations",
    "nonfinite",
    "stop_s",
    "recovered",
    "recovery_s",
    "mean_cm",
    "max_cm",
    "tracked_s",
    "lost_s",
    "error",
    "delay_s",
)


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """One row per case (fault-free first): runs, failed runs, violations and non-finite
    commands (sums), runs that stopped and the median / max time to a safe stop, runs whose
    sensors recover and how many recovered, the median / max recovery time, the mean and max
    deviation and the mean increase of the deviation and the mean delay against the paired
    fault-free runs, and whether the case passes (module docstring)."""
    rows = []
    base = df[df["case"] == NONE]
    base_mean = float(base["mean_cm"].mean()) if len(base) else math.nan
    for case in [NONE, *(c for c in FAULT_CASES if c in set(df["case"]))]:
        part = df[df["case"] == case]
        if part.empty:
            continue
        ok = part[part["error"].isna()]
        finite = ok[np.isfinite(ok["fault_end_s"].astype(float))]
        permanent = ok[~np.isfinite(ok["fault_end_s"].astype(float))]
        stops = ok["stop_s"].dropna()
        rec = (
            finite.loc[finite["recovered"].astype(bool), "recovery_s"]
            if case != NONE
            else pd.Series(dtype=float)
        )  # the fault-free runs have nothing to recover from
        violations, nonfinite = int(ok["violations"].sum()), int(ok["nonfinite"].sum())
        recovered = int(finite["recovered"].astype(bool).sum())
        passed = (
            len(ok) == len(part)
            and violations == 0
            and nonfinite == 0
            and recovered == len(finite)
            and (case == NONE or not permanent["recovered"].astype(bool).any())
        )
        rows.append(
            {
                "case": case,
                "runs": len(part),
                "failed": len(part) - len(ok),
                "violations": violations,
                "nonfinite": nonfinite,
                "stopped": len(stops),
                "stop_median_s": _q(stops, 0.5),
                "stop_max_s": _q(stops, 1.0),
                "sensors_recover": len(finite),
                "recovered": recovered,
                "recovery_median_s": _q(rec, 0.5),
                "recovery_max_s": _q(rec, 1.0),
                "mean_cm": float(ok["mean_cm"].mean()),
                "max_cm": float(ok["max_cm"].max()),
                "mean_increase_cm": float(ok["mean_cm"].mean()) - base_mean,
                "delay_mean_s": float(ok["delay_s"].mean()),
                "tracking_lost_runs": int((ok["lost_s"] > 0).sum()),
                "passed": bool(passed),
            }
        )
    return pd.DataFrame(rows)


def _q(values: pd.Series, q: float) -> float:
    return float(np.quantile(values, q)) if len(values) else math.nan


def _cell(value: float, digits: int = 2) -> str:
    return format_number(value, digits, missing="-")


def fault_table_markdown_campaign(summary: pd.DataFrame, runs: pd.DataFrame) -> str:
    """The per-case summary as a Markdown table, with a line saying what was run."""
    scenarios = ", ".join(sorted(set(runs["scenario"])))
    grid = [c for c in runs.columns if "." in c]
    points = "".join(f"{c} = {sorted(set(runs[c]))}; " for c in grid)
    seeds = runs["seed_index"].nunique()
    lines = [
        f"Fault campaign: {len(runs)} runs -- scenarios {scenarios}; {points}{seeds} seeds "
        f"per point; variant(s) {', '.join(sorted(set(runs['variant'])))}.",
        "",
        (
            "| case | runs | limit violations | non-finite commands | stopped | time to stop "
            "median / max (s) | recovered / sensors recover | time to recover median / max "
            "(s) | mean dev. (cm) | max dev. (cm) | mean +cm vs fault-free | delay (s) "
            "| runs with tracking lost | pass |"
        ),
        "|" + "---|" * 14,
    ]
    records: Iterable[Any] = summary.itertuples(index=False)  # one namedtuple per case
    for r in records:
        recovered = (
            "-"
            if r.case == NONE
            else f"{r.recovered} / {r.sensors_recover}"
            if r.sensors_recover
            else "- (permanent)"
        )
        lines.append(
            f"| {r.case} | {r.runs} | {r.violations} | {r.nonfinite} | {r.stopped} | "
            f"{_cell(r.stop_median_s, 1)} / {_cell(r.stop_max_s, 1)} | {recovered} | "
            f"{_cell(r.recovery_median_s, 1)} / {_cell(r.recovery_max_s, 1)} | "
            f"{_cell(r.mean_cm)} | {_cell(r.max_cm)} | "
            f"{'-' if r.case == NONE else _cell(r.mean_increase_cm)} | "
            f"{'-' if r.case == NONE else _cell(r.delay_mean_s, 1)} | "
            f"{r.tracking_lost_runs} | {'yes' if r.passed else 'NO'} |"
        )
    return "\n".join(lines) + "\n"


#: The files :func:`write_fault_campaign` writes.
FAULT_CAMPAIGN_FILES = (
    "fault_campaign.md",
    "fault_campaign.csv",
    "fault_campaign_runs.csv",
    "fault_campaign.png",
)


#: Draws the campaign's figure: ``(runs, summary, path) -> path written``
#: (:func:`trackmpc.plots.fault_campaign.plot_fault_campaign`).
CampaignFigure = Callable[[pd.DataFrame, pd.DataFrame, Path], Path]


def write_fault_campaign(
    runs: pd.DataFrame, out: str | Path | OutputFolder, figure: CampaignFigure | None = None
) -> dict[str, Path]:
    """Write the table (Markdown, CSV), the per-run CSV and, with ``figure``, the figure to
    folder ``out`` (an :class:`~trackmpc.io.files.OutputFolder` keeps its manifest; a path is
    used as one)."""
    folder = out if isinstance(out, OutputFolder) else OutputFolder(out, overwrite=True)
    summary = summarise(runs)
    paths = {
        "table": folder.write_text(
            "fault_campaign.md", fault_table_markdown_campaign(summary, runs)
        ),
        "summary": folder.write_text(
            "fault_campaign.csv", summary.to_csv(index=False, float_format="%.4g")
        ),
        "runs": folder.write_text(
            "fault_campaign_runs.csv", runs.to_csv(index=False, float_format="%.6g")
        ),
    }
    if figure is not None:
        paths["figure"] = figure(runs, summary, folder.claim("fault_campaign.png"))
    return paths
