"""A campaign's results on disk: the output folder, one file per finished run, the table.

Output folder::

    out/campaign.json       the spec and the expansion's grid columns (written first)
    out/runs/<run_id>.parquet   one row per finished run, written atomically as it finishes
    out/results.parquet     all rows in expansion order (atomic; at the end and on interruption)
    out/report.md, out/summary.csv, out/figures/*.png   from :func:`campaign_report`

Table columns: ``run_index`` (expansion order), ``run_id``, ``scenario``, one column per grid key
(named by its dotted path), ``variant``, ``seed_index``, ``seed``, ``duration_s``, ``status``
(``"ok"``/``"failed"``), ``error``, ``wall_s`` and ``cpu_s`` (the run's wall-clock and CPU time in
its worker), then the metrics of :func:`trackmpc.sim.metrics.compute_metrics` flattened with
``_`` (``tracking_cm_mean``, ``lateral_cm_max``, ``solve_ms_p99``, ..., see :data:`METRIC_COLUMNS`),
``end_reason`` and ``warnings`` (the plausibility findings of :mod:`trackmpc.sim.plausibility`, ``";
"``-joined; None when there are none).

The folder follows the one rule of every trackmpc output folder (:class:`trackmpc.io.files.
OutputFolder`): its manifest lists the files the campaign and its report wrote; ``overwrite``
removes exactly those, ``resume`` keeps them, and a file trackmpc did not write (a user's own
``report.md`` or ``figures/my-plot.png``) is never deleted or replaced.

Every finished run is written as its own part file at once (atomically), so an interruption loses
only the runs in flight; :func:`_consolidate` collects the part files into ``results.parquet``
in expansion order, with stable column order and dtypes (:func:`_normalise`).
"""

from __future__ import annotations

import io
import json
import logging
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import pandas as pd

from trackmpc.analysis.campaign.spec import CampaignSpec
from trackmpc.errors import CampaignError
from trackmpc.io.files import OutputFolder, to_json_text

if TYPE_CHECKING:
    from trackmpc.analysis.campaign.expansion import RunTask

__all__ = ["COUNT_COLUMNS", "METRIC_COLUMNS", "TIMING_COLUMNS", "grid_columns", "load_results"]

_LOG = logging.getLogger(__name__)

#: Metric columns of the results table (flattened ``RunMetrics.to_dict()``), in table order.
METRIC_COLUMNS: tuple[str, ...] = tuple(
    [
        f"{g}_{s}"
        for g in ("tracking_cm", "lateral_cm", "longitudinal_cm", "heading_rad")
        for s in ("mean", "std", "max", "rms")
    ]
    + [f"{g}_{s}" for g in ("solve_ms", "step_ms") for s in ("mean", "std", "p99", "max", "median")]
    + ["deadline_misses", "slack_activations", "constraint_violations", "smoothness_mps", "steps"]
)
#: Integer metric columns (nullable ``Int64``: a failed run has none).
COUNT_COLUMNS: tuple[str, ...] = (
    "deadline_misses",
    "slack_activations",
    "constraint_violations",
    "steps",
)
#: Measured-time columns (solve/step times, the run's wall and CPU time): they differ between
#: repetitions of the same run, so leave them out when checking reproducibility.
TIMING_COLUMNS: tuple[str, ...] = (
    *(c for c in METRIC_COLUMNS if c.startswith(("solve_ms_", "step_ms_"))),
    "wall_s",
    "cpu_s",
)
#: Indicators :func:`summarise` reports by default.

_RESULTS = "results.parquet"
_META = "campaign.json"
_RUNS = "runs"
_FIGURES = "figures"
_REPORT = "report.md"
_SUMMARY = "summary.csv"

_FIXED_INPUTS = ("run_index", "run_id", "scenario")
_AFTER_GRID = ("variant", "seed_index", "seed", "duration_s", "status", "error", "wall_s", "cpu_s")
_STRING_COLUMNS = ("run_id", "scenario", "variant", "status", "error", "end_reason", "warnings")


def grid_columns(df: pd.DataFrame) -> list[str]:
    """The grid columns of a results table: those between ``scenario`` and ``variant``."""
    cols = list(df.columns)
    try:
        return cols[cols.index("scenario") + 1 : cols.index("variant")]
    except ValueError:
        raise CampaignError(
            "not a campaign results table: it needs 'scenario' and 'variant' columns"
        ) from None


def _normalise(
    df: pd.DataFrame, grid: Sequence[str], grid_types: Mapping[str, str]
) -> pd.DataFrame:
    """Column order and dtypes of the results table (stable whatever rows it holds)."""
    df = df.copy()
    extras = sorted(
        c
        for c in df.columns
        if c not in (*_FIXED_INPUTS, *grid, *_AFTER_GRID, *METRIC_COLUMNS, "end_reason", "warnings")
    )
    order = [
        *_FIXED_INPUTS,
        *grid,
        *(c for c in _AFTER_GRID if c not in grid),
        *METRIC_COLUMNS,
        "end_reason",
        "warnings",
        *extras,
    ]
    for col in order:
        if col not in df.columns:
            df[col] = None
    df = df[order]
    for col in ("run_index", "seed_index", "seed"):
        df[col] = df[col].astype("int64")
    for col in ("wall_s", "cpu_s", *(c for c in METRIC_COLUMNS if c not in COUNT_COLUMNS)):
        df[col] = pd.to_numeric(df[col], errors="coerce").astype("float64")
    if "duration_s" not in grid:
        df["duration_s"] = pd.to_numeric(df["duration_s"], errors="coerce").astype("float64")
    for col in COUNT_COLUMNS:
        df[col] = pd.to_numeric(df[col], errors="coerce").astype("Int64")
    for col, kind in grid_types.items():
        if kind in ("int64", "float64", "bool"):
            df[col] = df[col].astype(cast(Literal["int64", "float64", "bool"], kind))
    for col in _STRING_COLUMNS:
        df[col] = df[col].astype(object).where(df[col].notna(), None)
    return df.reset_index(drop=True)


def _grid_types(tasks: Sequence[RunTask]) -> tuple[list[str], dict[str, str]]:
    if not tasks:
        return [], {}
    keys = [k for k, _ in tasks[0].columns]
    types_: dict[str, str] = {}
    for i, key in enumerate(keys):
        values = [t.columns[i][1] for t in tasks]
        if all(isinstance(v, bool) for v in values):
            types_[key] = "bool"
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            types_[key] = "int64"
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            types_[key] = "float64"
        else:
            types_[key] = "str"
    return keys, types_


def _to_parquet_bytes(df: pd.DataFrame) -> bytes:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False, engine="pyarrow")
    return buf.getvalue()


def load_results(out_dir: str | Path) -> pd.DataFrame:
    """The consolidated results table of a campaign folder (``results.parquet``)."""
    path = Path(out_dir) / _RESULTS
    if not path.is_file():
        raise CampaignError(f"{path} does not exist: run the campaign (or resume it) first")
    return pd.read_parquet(path)


def _read_part(path: Path) -> pd.DataFrame | None:
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # an unreadable part is a run to redo, not a crash
        _LOG.warning(
            "ignoring unreadable run file %s (%s); the run will be redone on resume", path, exc
        )
        return None


def _part(run_id: str) -> str:
    return f"{_RUNS}/{run_id}.parquet"


def _finished_ids(out: OutputFolder) -> set[str]:
    """The runs whose part files this campaign wrote and that still exist."""
    prefix = f"{_RUNS}/"
    return {
        Path(rel).stem
        for rel in out.files
        if rel.startswith(prefix) and rel.endswith(".parquet") and out.has(rel)
    }


def _restore_parts(out: OutputFolder) -> None:
    """Rows of an existing results.parquet whose part files are gone become part files again."""
    if not out.has(_RESULTS):
        return
    path = out.root / _RESULTS
    try:
        df = pd.read_parquet(path)
    except Exception as exc:
        _LOG.warning("ignoring unreadable %s (%s); its run files are used instead", path, exc)
        return
    have = _finished_ids(out)
    for _, row in df.iterrows():
        run_id = str(row["run_id"])
        if run_id not in have:
            _write_part(out, run_id, df[df["run_id"] == run_id])


def _write_part(out: OutputFolder, run_id: str, part: pd.DataFrame) -> None:
    """Write the part file of one run (atomically)."""
    out.write_bytes(_part(run_id), _to_parquet_bytes(part))


def _consolidate(out: OutputFolder, tasks: Sequence[RunTask]) -> pd.DataFrame:
    """Collect the part files of ``tasks`` into results.parquet (atomic); return the table."""
    grid, grid_types = _grid_types(tasks)
    index_of = {t.run_id: t.index for t in tasks}
    frames = []
    finished = _finished_ids(out)
    for run_id in index_of:
        if run_id in finished:
            part = _read_part(out.root / _part(run_id))
            if part is not None and len(part):
                frames.append(part)
    stale = finished - set(index_of)
    if stale:
        _LOG.warning(
            "%d run files in %s are not runs of this campaign spec; they are left out of %s",
            len(stale),
            out.root / _RUNS,
            _RESULTS,
        )
    if frames:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # concat of all-None columns
            df = pd.concat(frames, ignore_index=True)
        df["run_index"] = df["run_id"].map(index_of)
        df = df.sort_values("run_index", kind="stable")
    else:
        df = pd.DataFrame({c: [] for c in (*_FIXED_INPUTS, *_AFTER_GRID)})
    df = _normalise(df, grid, grid_types)
    path = out.write_bytes(_RESULTS, _to_parquet_bytes(df))
    return pd.read_parquet(path)


def open_campaign_folder(
    out_dir: str | Path,
    spec: CampaignSpec,
    *,
    resume: bool,
    overwrite: bool,
    run_ids: Sequence[str] = (),
) -> OutputFolder:
    """The campaign's output folder, checked before any run (module docstring); the part files
    of ``run_ids`` are claimed with it, in one write of the manifest.

    Raises
    ------
    CampaignError
        For ``resume`` and ``overwrite`` together, or ``resume`` in a folder of another campaign.
    OutputExistsError
        When the folder holds results and neither ``resume`` nor ``overwrite`` is given, or a
        file the campaign would write exists and trackmpc did not write it.
    """
    if resume and overwrite:
        raise CampaignError("resume=True and overwrite=True contradict each other: choose one")
    out = OutputFolder(
        out_dir, overwrite=overwrite, resume=resume, option_hint="--resume or --overwrite"
    )
    if resume and out.has(_META):
        previous = _read_meta(out.root).get("name")
        if previous is not None and previous != spec.name:
            raise CampaignError(
                f"output folder {out.root} holds campaign {previous!r}, not "
                f"{spec.name!r}: resume it with its own spec, or use "
                "overwrite=True or another folder"
            )
    # a user's campaign.json (or a file named like a run's) is refused here, before any run
    out.claim_all([_META, _RESULTS, *(_part(run_id) for run_id in run_ids)])
    return out


def _read_meta(out: Path) -> dict[str, Any]:
    try:
        meta = json.loads((out / _META).read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _write_meta(
    out: OutputFolder,
    spec: CampaignSpec,
    tasks: Sequence[RunTask],
    sessions: Sequence[Mapping[str, Any]] = (),
) -> None:
    """Write ``campaign.json``; ``sessions`` are the earlier sessions' records (resume)."""
    from trackmpc._version import __version__

    grid, _ = _grid_types(tasks)
    meta = {
        "name": spec.name,
        "description": spec.description,
        # the spec as its schema serialises it (infinity as text), so that it validates again
        "spec": json.loads(spec.model_dump_json()),
        "base_dir": spec._base_dir,
        "grid_columns": grid,
        "baseline": spec.baseline_variant,
        "n_runs": len(tasks),
        "trackmpc_version": __version__,
        "sessions": list(sessions),
    }
    out.write_text(_META, to_json_text(meta) + "\n")


def _record_session(
    out: OutputFolder, wall_s: float, runs: int, backend: str, workers: int
) -> None:
    """Add one session (the elapsed wall time of one call that ran ``runs`` runs) to
    ``campaign.json``; the report's wall time is the sum over sessions."""
    meta = _read_meta(out.root)
    if not meta:
        return
    sessions = list(meta.get("sessions") or [])
    sessions.append(
        {"wall_s": float(wall_s), "runs": int(runs), "backend": backend, "workers": int(workers)}
    )
    meta["sessions"] = sessions
    out.write_text(_META, to_json_text(meta) + "\n")


def _spec_from_meta(meta: Mapping[str, Any]) -> CampaignSpec:
    spec = CampaignSpec.model_validate(meta["spec"])
    spec._base_dir = meta.get("base_dir")
    return spec
