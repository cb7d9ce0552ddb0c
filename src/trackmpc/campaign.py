"""Monte-Carlo campaigns: many independent closed-loop runs, a tidy results table, statistics.

A *campaign spec* (YAML, validated) names scenarios, a grid over scenario fields, controller
variants and a number of noise seeds; it expands to the Cartesian product

    scenario x grid point x seed x variant

(variant innermost, so the runs of one seed for all variants finish close together and an
interrupted campaign leaves complete pairs).  Every run is an independent :class:`RunTask` with a
stable ``run_id`` (a hash of its inputs), executed in-process, in local worker processes
(``concurrent.futures``) or on a Dask cluster; the same spec gives the same table, row for row,
whatever the backend, the number of workers and the completion order (the timing columns in
:data:`TIMING_COLUMNS` are wall-clock measurements and are the only exception).

Spec schema::

    name: paper-question                  # required
    description: free text
    scenarios: [field-50kg, my/scenario.yaml]   # built-in names or paths (relative paths are
                                          # resolved against the campaign file's folder)
    grid:                                 # optional; dotted paths into the scenario's mappings
      payload.mass_kg: [0, 50, 100]
      plant.soil: [compacted_orchard, heavy_clay]
    variants: [conventional, improved]    # presets of trackmpc.control.controller.PRESETS
    seeds: 20                             # or {count: 20, base: 12345} (base defaults to 0)
    duration_s: 15                        # optional: shorter runs than the scenarios'
    overrides: {sensors: {position_sigma_m: 0.02}}   # optional, merged into every run
    baseline: conventional                # optional: the reference variant of the statistics
                                          # (default: conventional if listed, else the first)

Grid keys are dotted paths into *mappings* only (``payload.mass_kg``, ``reference.params.n_rows``,
``controller.horizon_steps``).  Lists inside scenarios are replaced wholesale when merging, so a
path cannot index into one (``terrain.parts.1.amplitude_m`` is refused): give the whole list as the
value of its key instead (``terrain.parts: [[...], [...]]``).  ``seed``, ``name``, ``extends`` and
``controller.variant`` are set by the campaign and cannot be grid keys or overrides.

Each run's scenario is ``load_scenario(scenario, overrides)`` with the overrides merged in this
order (later wins): campaign ``overrides``, ``duration_s``, the grid point, the variant, the seed.

Seeding.  The seed of run (scenario, grid point, seed index i) is drawn from
``numpy.random.SeedSequence(base, spawn_key=(w0, w1, i))`` where ``(w0, w1)`` are two 32-bit words
of a SHA-256 of the scenario (as written in the spec) and the grid point; this is exactly the i-th
child of ``SeedSequence(base, spawn_key=(w0, w1)).spawn(count)``.  The variant is *not* part of
the key, so all variants of one (scenario, grid point, seed index) see the same sensor noise and
their results can be compared pairwise; and the seed depends on nothing but the run's inputs, so
a run's result does not depend on where or in which order it ran.  See :func:`derive_seed`.

Output folder::

    out/campaign.json       the spec and the expansion's grid columns (written first)
    out/runs/<run_id>.parquet   one row per finished run, written atomically as it finishes
    out/results.parquet     all rows in expansion order (atomic; at the end and on interruption)
    out/report.md, out/summary.csv, out/figures/*.png   from :func:`campaign_report`

Table columns: ``run_index`` (expansion order), ``run_id``, ``scenario``, one column per grid key
(named by its dotted path), ``variant``, ``seed_index``, ``seed``, ``duration_s``, ``status``
(``"ok"``/``"failed"``), ``error``, ``wall_s`` and ``cpu_s`` (the run's wall-clock and CPU time in
its worker), then the metrics of :func:`trackmpc.metrics.compute_metrics` flattened with ``_``
(``tracking_cm_mean``, ``lateral_cm_max``, ``solve_ms_p99``, ..., see :data:`METRIC_COLUMNS`) and
``end_reason``.

A failing run (a scenario error, an exception in the simulation or the metrics) becomes a row
with ``status = "failed"`` and its ``error``; the campaign goes on.  Ctrl-C (KeyboardInterrupt)
keeps every finished run, consolidates ``results.parquet`` and re-raises; ``resume=True`` then
skips the run_ids already present.  A non-empty output folder is never written into without
``resume`` or ``overwrite``.
"""

from __future__ import annotations

import copy
import hashlib
import io
import itertools
import json
import logging
import math
import re
import signal
import threading
import time
import types
import uuid
import warnings
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

import numpy as np
import pandas as pd
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from trackmpc.control.controller import PRESETS
from trackmpc.fileio import atomic_write_bytes, atomic_write_text
from trackmpc.scenario import Scenario, merge_specs, parse_yaml

__all__ = [
    "COUNT_COLUMNS",
    "DEFAULT_INDICATORS",
    "METRIC_COLUMNS",
    "TIMING_COLUMNS",
    "CampaignError",
    "CampaignSpec",
    "RunTask",
    "SeedsSpec",
    "builtin_campaigns",
    "campaign_report",
    "derive_seed",
    "expand",
    "grid_columns",
    "load_campaign",
    "load_results",
    "run_campaign",
    "run_task",
    "summarise",
]

_LOG = logging.getLogger(__name__)

#: Metric columns of the results table (flattened ``RunMetrics.to_dict()``), in table order.
METRIC_COLUMNS: tuple[str, ...] = tuple(
    [f"{g}_{s}" for g in ("tracking_cm", "lateral_cm", "longitudinal_cm", "heading_rad")
     for s in ("mean", "std", "max", "rms")]
    + [f"{g}_{s}" for g in ("solve_ms", "step_ms") for s in ("mean", "std", "p99", "max", "median")]
    + ["deadline_misses", "slack_activations", "constraint_violations", "smoothness_mps", "steps"])
#: Integer metric columns (nullable ``Int64``: a failed run has none).
COUNT_COLUMNS: tuple[str, ...] = ("deadline_misses", "slack_activations", "constraint_violations",
                                  "steps")
#: Measured-time columns (solve/step times, the run's wall and CPU time): they differ between
#: repetitions of the same run, so leave them out when checking reproducibility.
TIMING_COLUMNS: tuple[str, ...] = (
    *(c for c in METRIC_COLUMNS if c.startswith(("solve_ms_", "step_ms_"))), "wall_s", "cpu_s")
#: Indicators :func:`summarise` reports by default.
DEFAULT_INDICATORS: tuple[str, ...] = ("tracking_cm_mean", "lateral_cm_mean", "lateral_cm_max",
                                       "longitudinal_cm_mean", "heading_rad_mean", "solve_ms_p99")

_RESULTS = "results.parquet"
_META = "campaign.json"
_RUNS = "runs"
_FIGURES = "figures"
_REPORT = "report.md"
_SUMMARY = "summary.csv"
#: Keys the campaign itself sets for every run.
_RESERVED = {
    "name": "the campaign keeps each scenario's name",
    "extends": "list the scenario (or a file extending it) under 'scenarios' instead",
    "seed": "the campaign sets each run's seed from 'seeds'",
    "controller.variant": "list the controller presets under 'variants'",
}
_MAX_ERROR_CHARS = 2000


class CampaignError(ValueError):
    """A campaign could not be loaded or run; the message says what was wrong and what is
    allowed."""


# -- the spec ------------------------------------------------------------------------------
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SeedsSpec(_Strict):
    """Number of noise seeds per (scenario, grid point) and the base entropy of their derivation."""

    count: int = Field(ge=1, le=1_000_000)
    base: int = Field(0, ge=0)


def _canonical(value: Any) -> Any:
    """A JSON-ready normal form: integral floats become ints (so 50 and 50.0 hash alike)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return int(f) if f.is_integer() and abs(f) < 2**53 else f
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return str(value)


def _canonical_json(value: Any) -> str:
    return json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"))


def _field_kind(annotation: Any) -> tuple[str, Any]:
    """("model", cls) | ("mapping", None) | ("list", None) | ("value", None) of an annotation."""
    origin = get_origin(annotation)
    if origin in (Union, types.UnionType):
        kinds = [_field_kind(a) for a in get_args(annotation) if a is not type(None)]
        for kind in kinds:
            if kind[0] != "value":
                return kind
        return ("value", None)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return ("model", annotation)
    if origin is dict or annotation is dict or origin is Mapping:
        return ("mapping", None)
    if origin in (list, tuple) or annotation in (list, tuple):
        return ("list", None)
    return ("value", None)


def _check_path(key: str, where: str) -> tuple[str, Any]:
    """Check a dotted scenario path; return the kind of field it ends at (see _field_kind)."""
    if not isinstance(key, str) or not key:
        raise ValueError(f"{where} key {key!r} is not allowed: keys are dotted scenario paths "
                         "such as 'payload.mass_kg'")
    parts = key.split(".")
    for i, part in enumerate(parts):
        prefix = ".".join(parts[:i])
        if part == "":
            raise ValueError(f"{where} key {key!r} is not allowed: empty path component")
        if part.lstrip("-").isdigit():
            raise ValueError(
                f"{where} key {key!r} is not allowed: {part!r} indexes into the list "
                f"{prefix!r}; dotted paths go into mappings only, because lists inside scenarios "
                f"are replaced wholesale when merging: give the whole list as the value of "
                f"{prefix!r}")
    kind: tuple[str, Any] = ("model", Scenario)
    for i, part in enumerate(parts):
        prefix = ".".join(parts[:i])
        if kind[0] == "mapping":
            return ("mapping", None)  # free-form mapping (reference.params, plant.slip, ...)
        if kind[0] == "list":
            raise ValueError(f"{where} key {key!r} is not allowed: {prefix!r} is a list, replaced "
                             f"wholesale when merging; give the whole list as the value of "
                             f"{prefix!r}")
        if kind[0] == "value":
            raise ValueError(f"{where} key {key!r} is not allowed: {prefix!r} is a single value "
                             f"with no field {part!r}")
        model: type[BaseModel] = kind[1]
        if part not in model.model_fields:
            if model.model_config.get("extra") == "allow":
                return ("mapping", None)  # e.g. terrain parameters, checked when built
            where_in = f"'{prefix}'" if prefix else "a scenario"
            raise ValueError(f"{where} key {key!r} is not allowed: {part!r} is not a field of "
                             f"{where_in}; allowed: {', '.join(model.model_fields)}")
        kind = _field_kind(model.model_fields[part].annotation)
    reason = _RESERVED.get(key)
    if reason is not None:
        raise ValueError(f"{where} key {key!r} is not allowed: {reason}")
    return kind


def _check_overrides(mapping: Mapping[str, Any], prefix: str = "") -> None:
    for key, value in mapping.items():
        if not isinstance(key, str):
            # a ValueError, not a TypeError: pydantic reports ValueErrors as validation errors
            message = f"overrides key {key!r} is not allowed: keys are field names"
            raise ValueError(message)  # noqa: TRY004
        path = f"{prefix}.{key}" if prefix else key
        if path == "duration_s":
            raise ValueError("overrides key 'duration_s' is not allowed: give the campaign's "
                             "top-level 'duration_s' instead")
        kind = _check_path(path, "overrides")
        if isinstance(value, Mapping) and kind[0] == "model":
            _check_overrides(value, path)
        if path == "controller" and isinstance(value, Mapping) and "variant" in value:
            raise ValueError(f"overrides key 'controller.variant' is not allowed: "
                             f"{_RESERVED['controller.variant']}")


class CampaignSpec(_Strict):
    """A validated campaign (see the module docstring for the schema)."""

    name: str = Field(min_length=1)
    description: str = ""
    scenarios: list[str] = Field(min_length=1)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    variants: list[str] = Field(min_length=1)
    seeds: SeedsSpec
    duration_s: float | None = Field(None, gt=0, le=86400)
    overrides: dict[str, Any] = Field(default_factory=dict)
    baseline: str | None = None
    _base_dir: str | None = PrivateAttr(default=None)

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_count(cls, value: Any) -> Any:
        if isinstance(value, int) and not isinstance(value, bool):
            return {"count": value}
        return value

    @field_validator("scenarios")
    @classmethod
    def _unique_scenarios(cls, value: list[str]) -> list[str]:
        if any(not s.strip() for s in value):
            raise ValueError("scenario entries must be built-in names or paths, not empty")
        dup = sorted({s for s in value if value.count(s) > 1})
        if dup:
            raise ValueError(f"scenarios {dup} are listed more than once")
        return value

    @field_validator("variants")
    @classmethod
    def _known_variants(cls, value: list[str]) -> list[str]:
        unknown = [v for v in value if v not in PRESETS]
        if unknown:
            raise ValueError(f"variant(s) {', '.join(map(repr, unknown))} not known: choose from "
                             f"{', '.join(sorted(PRESETS))}")
        dup = sorted({v for v in value if value.count(v) > 1})
        if dup:
            raise ValueError(f"variants {dup} are listed more than once")
        return value

    @field_validator("grid")
    @classmethod
    def _valid_grid(cls, value: dict[str, list[Any]]) -> dict[str, list[Any]]:
        keys = list(value)
        for key, values in value.items():
            kind = _check_path(key, "grid")
            if not values:
                raise ValueError(f"grid key {key!r} has no values: give at least one")
            seen = [_canonical_json(v) for v in values]
            dup = sorted({s for s in seen if seen.count(s) > 1})
            if dup:
                raise ValueError(f"grid key {key!r} lists the value(s) {', '.join(dup)} more "
                                 "than once (each grid point must be distinct)")
            if key == "controller" and any(isinstance(v, Mapping) and "variant" in v
                                           for v in values):
                raise ValueError(f"grid key 'controller' is not allowed to set 'variant': "
                                 f"{_RESERVED['controller.variant']}")
            if kind[0] == "model" and any(not isinstance(v, Mapping) for v in values):
                raise ValueError(f"grid key {key!r} is a section of the scenario: its values "
                                 "must be mappings (or use a dotted path to one of its fields)")
        for a, b in itertools.permutations(keys, 2):
            if b.startswith(a + "."):
                raise ValueError(f"grid keys {a!r} and {b!r} overlap: one contains the other")
        return value

    @field_validator("overrides")
    @classmethod
    def _valid_overrides(cls, value: dict[str, Any]) -> dict[str, Any]:
        _check_overrides(value)
        return value

    @model_validator(mode="after")
    def _consistent(self) -> CampaignSpec:
        if self.duration_s is not None and "duration_s" in self.grid:
            raise ValueError("'duration_s' is given both at the top level and as a grid key: "
                             "give one")
        if self.baseline is not None and self.baseline not in self.variants:
            raise ValueError(f"baseline {self.baseline!r} is not one of the variants "
                             f"({', '.join(self.variants)})")
        return self

    @property
    def baseline_variant(self) -> str:
        """The reference variant: ``baseline``, else ``conventional`` if listed, else the first."""
        if self.baseline is not None:
            return self.baseline
        return "conventional" if "conventional" in self.variants else self.variants[0]

    @property
    def n_runs(self) -> int:
        """Number of runs of the expansion."""
        points = math.prod(len(v) for v in self.grid.values())
        return len(self.scenarios) * points * self.seeds.count * len(self.variants)

    @property
    def base_dir(self) -> Path | None:
        """Folder relative scenario paths are resolved against (the campaign file's), if any."""
        return Path(self._base_dir) if self._base_dir is not None else None


def _builtin_dir() -> Any:
    return resources.files("trackmpc") / "campaigns"


def builtin_campaigns() -> dict[str, str]:
    """Built-in campaign names and the first line of their descriptions."""
    out: dict[str, str] = {}
    folder = _builtin_dir()
    if not folder.is_dir():
        return out
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".yaml"):
            data = yaml.safe_load(entry.read_text()) or {}
            text = str(data.get("description", "") or "").strip()
            out[entry.name[:-5]] = text.splitlines()[0] if text else ""
    return out


def _format_error(exc: ValidationError, name: str) -> str:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        shown = repr(err.get("input"))
        if len(shown) > 80:
            shown = shown[:77] + "..."
        msg = err["msg"]
        msg = msg.removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = ("unknown field; allowed: " + ", ".join(
                CampaignSpec.model_fields if len(err["loc"]) == 1 else SeedsSpec.model_fields))
        lines.append(f"field {loc} = {shown}: {msg}")
    return f"campaign {name!r}: " + "; ".join(lines)


def load_campaign(source: str | Path | Mapping[str, Any]) -> CampaignSpec:
    """Load and validate a campaign: a built-in name, a YAML path or an already-parsed mapping.

    Raises :class:`CampaignError` naming the field, the value and what is allowed.
    """
    base_dir: Path | None = None
    if isinstance(source, Mapping):
        data: Any = dict(source)
        label = str(data.get("name", "<mapping>"))
    else:
        label = str(source)
        candidate = Path(label)
        if candidate.suffix in (".yaml", ".yml") or candidate.exists():
            if not candidate.is_file():
                raise CampaignError(f"campaign file {label!r} does not exist")
            text, base_dir = candidate.read_text(), candidate.resolve().parent
        else:
            entry = _builtin_dir() / f"{label}.yaml"
            if not entry.is_file():
                raise CampaignError(f"campaign {label!r} is not a built-in "
                                    f"({', '.join(builtin_campaigns()) or 'none'}) nor a YAML "
                                    "file")
            text = entry.read_text()
        data = parse_yaml(text, f"campaign {label!r}", CampaignError)
    if not isinstance(data, dict):
        raise CampaignError(f"campaign {label!r} must be a mapping of the keys "
                            f"{', '.join(CampaignSpec.model_fields)}")
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as exc:
        raise CampaignError(_format_error(exc, str(data.get("name", label)))) from None
    spec._base_dir = str(base_dir) if base_dir is not None else None
    return spec


# -- expansion -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RunTask:
    """One run of a campaign: everything needed to execute it anywhere (picklable)."""

    index: int  # position in the expansion order
    run_id: str  # hash of the inputs (stable across machines and spec locations)
    scenario: str  # as written in the spec
    scenario_source: str  # what load_scenario() gets (relative paths resolved)
    grid: tuple[tuple[str, Any], ...]  # (dotted key, value) of the grid point
    columns: tuple[tuple[str, Any], ...]  # (dotted key, value as stored in the table)
    variant: str
    seed_index: int
    seed: int
    duration_s: float | None
    overrides: dict[str, Any]  # the complete overrides merged into the scenario

    def inputs(self) -> dict[str, Any]:
        """The input columns of this run's table row."""
        row: dict[str, Any] = {"run_index": self.index, "run_id": self.run_id,
                               "scenario": self.scenario}
        row.update(dict(self.columns))
        row.update(variant=self.variant, seed_index=self.seed_index, seed=self.seed)
        if "duration_s" not in row:
            row["duration_s"] = self.duration_s
        return row


def _group_words(scenario: str, point: Mapping[str, Any]) -> tuple[int, int]:
    digest = hashlib.sha256(_canonical_json({"scenario": scenario, "grid": dict(point)})
                            .encode()).digest()
    return int.from_bytes(digest[:4], "little"), int.from_bytes(digest[4:8], "little")


def derive_seed(base: int, scenario: str, grid_point: Mapping[str, Any], seed_index: int) -> int:
    """The noise seed (0 <= seed < 2**63) of seed index ``seed_index`` of a (scenario, grid point).

    ``SeedSequence(base, spawn_key=(w0, w1, seed_index))`` -- the ``seed_index``-th child of
    ``SeedSequence(base, spawn_key=(w0, w1)).spawn(...)`` -- where ``(w0, w1)`` hash the scenario
    and the grid point; 64 bits of its state, top bit cleared.  Independent of the variant.
    """
    w0, w1 = _group_words(scenario, grid_point)
    ss = np.random.SeedSequence(int(base), spawn_key=(w0, w1, int(seed_index)))
    return int(ss.generate_state(1, np.uint64)[0]) & (2**63 - 1)


def _column_values(values: list[Any]) -> list[Any]:
    """Grid values as one typed table column: bool, int, float, str or (otherwise) JSON text."""
    if all(isinstance(v, bool) for v in values):
        return list(values)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        if all(isinstance(v, int) for v in values):
            return [int(v) for v in values]
        return [float(v) for v in values]
    if all(isinstance(v, str) for v in values):
        return list(values)
    return [v if isinstance(v, str) else _canonical_json(v) for v in values]


def _nested(key: str, value: Any) -> dict[str, Any]:
    out: Any = copy.deepcopy(value)
    for part in reversed(key.split(".")):
        out = {part: out}
    return out


def _resolve_source(scenario: str, base_dir: Path | None) -> str:
    candidate = Path(scenario)
    if base_dir is not None and not candidate.is_absolute():
        relative = base_dir / candidate
        if relative.exists():
            return str(relative)
    return scenario


def expand(spec: CampaignSpec) -> list[RunTask]:
    """All runs of a campaign in expansion order: scenario x grid point x seed x variant."""
    keys = list(spec.grid)
    columns = {k: _column_values(spec.grid[k]) for k in keys}
    points = list(itertools.product(*(range(len(spec.grid[k])) for k in keys)))
    common: dict[str, Any] = copy.deepcopy(spec.overrides)
    if spec.duration_s is not None:
        common = merge_specs(common, {"duration_s": float(spec.duration_s)})
    tasks: list[RunTask] = []
    for scenario in spec.scenarios:
        source = _resolve_source(scenario, spec.base_dir)
        for point in points:
            grid = tuple((k, spec.grid[k][i]) for k, i in zip(keys, point))
            cols = tuple((k, columns[k][i]) for k, i in zip(keys, point))
            base_overrides = common
            for key, value in grid:
                base_overrides = merge_specs(base_overrides, _nested(key, value))
            grid_map = dict(grid)
            duration = grid_map.get("duration_s", spec.duration_s)
            for seed_index in range(spec.seeds.count):
                seed = derive_seed(spec.seeds.base, scenario, grid_map, seed_index)
                for variant in spec.variants:
                    overrides = merge_specs(base_overrides, {"controller": {"variant": variant},
                                                             "seed": seed})
                    run_id = hashlib.sha256(_canonical_json({
                        "scenario": scenario, "grid": grid_map, "variant": variant,
                        "seed_index": seed_index, "seed": seed, "duration_s": spec.duration_s,
                        "overrides": spec.overrides}).encode()).hexdigest()[:16]
                    tasks.append(RunTask(
                        index=len(tasks), run_id=run_id, scenario=scenario,
                        scenario_source=source, grid=grid, columns=cols, variant=variant,
                        seed_index=seed_index, seed=seed,
                        duration_s=float(duration) if duration is not None else None,
                        overrides=overrides))
    return tasks


# -- one run ---------------------------------------------------------------------------------
def _flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}_{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(_flatten(value, name))
        else:
            out[name] = value
    return out


def _failed_row(task: RunTask, exc: BaseException, wall_s: float, cpu_s: float = math.nan
                ) -> dict[str, Any]:
    message = f"{type(exc).__name__}: {exc}"
    if len(message) > _MAX_ERROR_CHARS:
        message = message[:_MAX_ERROR_CHARS - 3] + "..."
    row = task.inputs()
    row.update(status="failed", error=message, wall_s=float(wall_s), cpu_s=float(cpu_s))
    return row


#: Runs in one process are serialised: CasADi evaluation in concurrent threads of a process is
#: not reproducible (found in CI: a Dask worker with two threads changed one run's metrics).
#: Parallelism comes from processes (the local pool, Dask workers with processes=True).
_RUN_LOCK = threading.Lock()


def run_task(task: RunTask) -> dict[str, Any]:
    """Execute one run and return its table row.

    Never raises for a failing run (any ``Exception`` from loading, building, simulating or
    scoring becomes ``status = "failed"`` with the error); KeyboardInterrupt propagates.
    Thread-safe: runs of one process are serialised (see ``_RUN_LOCK``).
    """
    with _RUN_LOCK:
        return _run_task(task)


def _run_task(task: RunTask) -> dict[str, Any]:
    from trackmpc.metrics import compute_metrics
    from trackmpc.scenario import build, load_scenario
    from trackmpc.sim.simulate import simulate_setup

    start, cpu = time.perf_counter(), time.process_time()
    try:
        scenario = load_scenario(task.scenario_source, task.overrides)
        setup = build(scenario)
        log = simulate_setup(setup)
        metrics = compute_metrics(log, setup.reference).to_dict()
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never the end of a campaign
        _LOG.warning("run %s (%s, %s, %s, seed index %d) failed: %s", task.run_id, task.scenario,
                     dict(task.grid), task.variant, task.seed_index, exc)
        return _failed_row(task, exc, time.perf_counter() - start, time.process_time() - cpu)
    row = task.inputs()
    row.update(status="ok", error=None, wall_s=time.perf_counter() - start,
               cpu_s=time.process_time() - cpu)
    row.update(_flatten(metrics))
    _LOG.debug("run %s finished in %.2f s", task.run_id, row["wall_s"])
    return row


# -- the table -------------------------------------------------------------------------------
_FIXED_INPUTS = ("run_index", "run_id", "scenario")
_AFTER_GRID = ("variant", "seed_index", "seed", "duration_s", "status", "error", "wall_s",
               "cpu_s")
_STRING_COLUMNS = ("run_id", "scenario", "variant", "status", "error", "end_reason")


def grid_columns(df: pd.DataFrame) -> list[str]:
    """The grid columns of a results table: those between ``scenario`` and ``variant``."""
    cols = list(df.columns)
    try:
        return cols[cols.index("scenario") + 1:cols.index("variant")]
    except ValueError:
        raise CampaignError("not a campaign results table: it needs 'scenario' and 'variant' "
                            "columns") from None


def _normalise(df: pd.DataFrame, grid: Sequence[str], grid_types: Mapping[str, str]
               ) -> pd.DataFrame:
    """Column order and dtypes of the results table (stable whatever rows it holds)."""
    df = df.copy()
    extras = sorted(c for c in df.columns
                    if c not in (*_FIXED_INPUTS, *grid, *_AFTER_GRID, *METRIC_COLUMNS,
                                 "end_reason"))
    order = [*_FIXED_INPUTS, *grid, *(c for c in _AFTER_GRID if c not in grid), *METRIC_COLUMNS,
             "end_reason", *extras]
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
            df[col] = df[col].astype(kind)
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
    except Exception as exc:  # noqa: BLE001 - an unreadable part is a run to redo, not a crash
        _LOG.warning("ignoring unreadable run file %s (%s); the run will be redone on resume",
                     path, exc)
        return None


def _finished_ids(out: Path) -> set[str]:
    runs = out / _RUNS
    return {p.stem for p in runs.glob("*.parquet")} if runs.is_dir() else set()


def _restore_parts(out: Path) -> None:
    """Rows of an existing results.parquet whose part files are gone become part files again."""
    path = out / _RESULTS
    if not path.is_file():
        return
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001
        _LOG.warning("ignoring unreadable %s (%s); its run files are used instead", path, exc)
        return
    have = _finished_ids(out)
    for _, row in df.iterrows():
        run_id = str(row["run_id"])
        if run_id not in have:
            part = df[df["run_id"] == run_id]
            atomic_write_bytes(out / _RUNS / f"{run_id}.parquet", _to_parquet_bytes(part))


def _consolidate(out: Path, tasks: Sequence[RunTask]) -> pd.DataFrame:
    """Collect the part files of ``tasks`` into results.parquet (atomic); return the table."""
    grid, grid_types = _grid_types(tasks)
    index_of = {t.run_id: t.index for t in tasks}
    frames = []
    for run_id in index_of:
        path = out / _RUNS / f"{run_id}.parquet"
        if path.is_file():
            part = _read_part(path)
            if part is not None and len(part):
                frames.append(part)
    stale = _finished_ids(out) - set(index_of)
    if stale:
        _LOG.warning("%d run files in %s are not runs of this campaign spec; they are left out "
                     "of %s", len(stale), out / _RUNS, _RESULTS)
    if frames:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # concat of all-None columns
            df = pd.concat(frames, ignore_index=True)
        df["run_index"] = df["run_id"].map(index_of)
        df = df.sort_values("run_index", kind="stable")
    else:
        df = pd.DataFrame({c: [] for c in (*_FIXED_INPUTS, *_AFTER_GRID)})
    df = _normalise(df, grid, grid_types)
    atomic_write_bytes(out / _RESULTS, _to_parquet_bytes(df))
    return pd.read_parquet(out / _RESULTS)


# -- running -------------------------------------------------------------------------------
_OWN_FILES = (_RESULTS, _META, _REPORT, _SUMMARY)


def _prepare_out_dir(out: Path, spec: CampaignSpec, resume: bool, overwrite: bool) -> None:
    if resume and overwrite:
        raise CampaignError("resume=True and overwrite=True contradict each other: choose one")
    if out.exists() and not out.is_dir():
        raise CampaignError(f"output folder {out} is a file")
    entries = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if entries and not (resume or overwrite):
        shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
        raise CampaignError(f"output folder {out} is not empty ({shown}): pass resume=True to "
                            "continue the campaign there, overwrite=True to replace its results, "
                            "or choose another folder")
    if resume and (out / _META).is_file():
        try:
            previous = json.loads((out / _META).read_text()).get("name")
        except (OSError, ValueError):
            previous = None
        if previous is not None and previous != spec.name:
            raise CampaignError(f"output folder {out} holds campaign {previous!r}, not "
                                f"{spec.name!r}: resume it with its own spec, or use "
                                "overwrite=True or another folder")
    if overwrite and entries:
        removed = 0
        for name in _OWN_FILES:
            if (out / name).is_file():
                (out / name).unlink()
                removed += 1
        for folder, pattern in ((_RUNS, "*.parquet"), (_FIGURES, "*.png")):
            if (out / folder).is_dir():
                for path in (out / folder).glob(pattern):
                    path.unlink()
                    removed += 1
                for path in (out / folder).glob(".*.tmp"):
                    path.unlink()
                if not any((out / folder).iterdir()):
                    (out / folder).rmdir()
        foreign = sorted(p.name for p in out.iterdir())
        _LOG.info("overwrite: removed %d campaign files from %s", removed, out)
        if foreign:
            _LOG.warning("overwrite: left %d files in %s that are not campaign results: %s",
                         len(foreign), out, ", ".join(foreign[:5]))
    (out / _RUNS).mkdir(parents=True, exist_ok=True)


def _write_meta(out: Path, spec: CampaignSpec, tasks: Sequence[RunTask]) -> None:
    from trackmpc import __version__

    grid, _ = _grid_types(tasks)
    meta = {"name": spec.name, "description": spec.description,
            "spec": spec.model_dump(), "base_dir": spec._base_dir, "grid_columns": grid,
            "baseline": spec.baseline_variant, "n_runs": len(tasks),
            "trackmpc_version": __version__}
    atomic_write_text(out / _META, json.dumps(meta, indent=2, default=str) + "\n")


def _spec_from_meta(meta: Mapping[str, Any]) -> CampaignSpec:
    spec = CampaignSpec.model_validate(meta["spec"])
    spec._base_dir = meta.get("base_dir")
    return spec


def _worker_init() -> None:
    """Worker processes leave Ctrl-C to the parent, which stops them and keeps the results."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_local(todo: Sequence[RunTask], workers: int,
               finished: Callable[[dict[str, Any]], None]) -> None:
    if workers == 1:
        for task in todo:
            finished(run_task(task))
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    # spawn: no fork of a parent that may hold threads (Dask, CasADi) or locks
    executor = ProcessPoolExecutor(max_workers=min(workers, len(todo)),
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_init)
    try:
        futures = {executor.submit(run_task, task): task for task in todo}
        for future in as_completed(futures):
            task = futures[future]
            try:
                row = future.result()
            except BrokenProcessPool:
                raise CampaignError(
                    "a worker process died (crashed, was killed, or could not start: a script "
                    "using workers > 1 must guard its entry point with "
                    "`if __name__ == '__main__':`); the finished runs are kept: run again with "
                    "resume=True") from None
            except Exception as exc:  # noqa: BLE001 - e.g. a result that could not be pickled
                row = _failed_row(task, exc, math.nan)
            finished(row)
    except BaseException:
        # Stop now: cancel what has not started and end the workers' runs in flight (their
        # results would be lost anyway); everything finished is already in a part file.
        procs = dict(getattr(executor, "_processes", None) or {})  # private, best effort
        executor.shutdown(wait=False, cancel_futures=True)
        for process in procs.values():
            if process.is_alive():
                process.terminate()
        raise
    executor.shutdown(wait=True)


def _run_dask(todo: Sequence[RunTask], workers: int, scheduler: Any,
              finished: Callable[[dict[str, Any]], None]) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise CampaignError("backend 'dask' needs dask.distributed: pip install "
                            "'trackmpc[dask]'") from None
    own: list[Any] = []
    if isinstance(scheduler, Client):
        client = scheduler
    elif scheduler is not None:
        client = Client(scheduler)
        own.append(client)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(cluster)
        own += [client, cluster]
        _LOG.info("Dask LocalCluster with %d workers; dashboard %s", workers,
                  client.dashboard_link)
    futures: list[Any] = []
    try:
        tag = uuid.uuid4().hex[:8]  # unique keys: the same run may be submitted again later
        futures = client.map(run_task, list(todo),
                             key=[f"trackmpc-run-{t.run_id}-{tag}" for t in todo], pure=False)
        task_of = {f.key: t for f, t in zip(futures, todo)}
        for future in as_completed(futures):
            task = task_of[future.key]
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: that run is a failed row
                row = _failed_row(task, exc, math.nan)
            finished(row)
            future.release()
    except BaseException:
        try:
            client.cancel(futures)
        except Exception:  # noqa: BLE001 - best effort while interrupted
            _LOG.debug("cancelling the Dask futures failed", exc_info=True)
        raise
    finally:
        for obj in own:
            try:
                obj.close()
            except Exception:  # noqa: BLE001
                _LOG.debug("closing %r failed", obj, exc_info=True)


def run_campaign(spec: CampaignSpec | str | Path, out_dir: str | Path,
                 backend: Literal["local", "dask"] = "local", workers: int = 1,
                 scheduler: Any = None, resume: bool = False, overwrite: bool = False,
                 progress: Callable[[int, int], None] | None = None) -> pd.DataFrame:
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
    overwrite : delete the campaign results in ``out_dir`` first (other files are left alone).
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
    out = Path(out_dir)
    tasks = expand(spec)
    _prepare_out_dir(out, spec, resume, overwrite)
    _write_meta(out, spec, tasks)
    if resume:
        _restore_parts(out)
    done_ids = _finished_ids(out) if resume else set()
    todo = [t for t in tasks if t.run_id not in done_ids]
    total = len(tasks)
    done = total - len(todo)
    _LOG.info("campaign %s: %d runs, %d already done, %d to run (%s, %d workers)", spec.name,
              total, done, len(todo), backend, workers)
    if progress is not None:
        progress(done, total)
    grid, grid_types = _grid_types(tasks)

    def finished(row: dict[str, Any]) -> None:
        nonlocal done
        part = _normalise(pd.DataFrame([row]), grid, grid_types)
        atomic_write_bytes(out / _RUNS / f"{row['run_id']}.parquet", _to_parquet_bytes(part))
        done += 1
        if progress is not None:
            progress(done, total)

    try:
        if todo:
            if backend == "local":
                _run_local(todo, workers, finished)
            else:
                _run_dask(todo, workers, scheduler, finished)
    except BaseException as exc:
        _LOG.warning("campaign %s interrupted (%s) after %d of %d runs; keeping the finished runs",
                     spec.name, type(exc).__name__, done, total)
        try:
            _consolidate(out, tasks)
        except Exception:  # noqa: BLE001 - do not mask the interruption
            _LOG.exception("could not consolidate %s", out / _RESULTS)
        raise
    df = _consolidate(out, tasks)
    failed = int((df["status"] == "failed").sum())
    _LOG.info("campaign %s finished: %d runs, %d failed", spec.name, len(df), failed)
    return df


# -- statistics -----------------------------------------------------------------------------
def _rng(seed: int, *label: Any) -> np.random.Generator:
    """A generator keyed by the group it serves, so results do not depend on iteration order."""
    return np.random.default_rng([int(seed), zlib.crc32(_canonical_json(list(label)).encode())])


def _bootstrap_ci(values: np.ndarray, n_boot: int, rng: np.random.Generator
                  ) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mean (NaN for fewer than 2 values)."""
    n = values.size
    if n < 2 or n_boot < 1:
        return math.nan, math.nan
    means = values[rng.integers(0, n, size=(n_boot, n))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def _wilcoxon(diffs: np.ndarray) -> tuple[float, str]:
    from scipy.stats import wilcoxon

    n = diffs.size
    if n < 6:
        return math.nan, (f"{n} pairs: too few for a Wilcoxon test (n < 6 cannot reach "
                          "p < 0.05 two-sided)")
    if np.all(diffs == 0):
        return math.nan, "all paired differences are zero"
    zeros = int(np.sum(diffs == 0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = float(wilcoxon(diffs).pvalue)
    return p, (f"{zeros} zero differences dropped" if zeros else "")


def summarise(df: pd.DataFrame, baseline: str = "conventional",
              indicators: Sequence[str] = DEFAULT_INDICATORS, n_boot: int = 2000,
              seed: int = 0, by: Sequence[str] | None = None) -> pd.DataFrame:
    """Per (scenario, grid point, variant) and indicator: mean with a 95 % bootstrap CI, and the
    paired difference to ``baseline`` over the same seeds with a Wilcoxon signed-rank p-value.

    Only ``status == "ok"`` runs with a finite indicator value count.  Pairs are matched on
    ``seed_index`` within a (scenario, grid point), so both members saw the same noise.  The CI is
    the 2.5/97.5 percentiles of ``n_boot`` bootstrap means (resampled with a generator seeded by
    ``seed`` and the group, so results do not depend on the group order); the test is
    ``scipy.stats.wilcoxon`` on the differences (two-sided, zero differences dropped).  With fewer
    than 6 pairs, or all differences zero, the p-value is NaN and ``note`` says why.

    Returns one row per (group, indicator) with the columns: the group columns, ``indicator,
    n, n_failed, mean, std, ci_low, ci_high, baseline, n_pairs, diff_mean, diff_ci_low,
    diff_ci_high, diff_pct, p_value, note`` (``diff = variant - baseline``; ``diff_pct`` relative
    to the baseline's mean over the same pairs).  ``by`` overrides the point columns (default:
    ``scenario`` and the grid columns).
    """
    point_cols = list(by) if by is not None else ["scenario", *grid_columns(df)]
    missing = [c for c in (*point_cols, "variant", "seed_index", "status") if c not in df.columns]
    if missing:
        raise CampaignError(f"results table has no column(s) {', '.join(missing)}")
    unknown = [i for i in indicators if i not in df.columns]
    if unknown:
        numeric = [c for c in df.columns if c in METRIC_COLUMNS]
        raise CampaignError(f"indicator(s) {', '.join(unknown)} not in the table; choose from "
                            f"{', '.join(numeric)}")
    variants = list(dict.fromkeys(df["variant"]))
    if baseline not in variants:
        raise CampaignError(f"baseline {baseline!r} is not a variant of the table "
                            f"({', '.join(variants) or 'none'})")
    if "run_index" in df.columns:
        df = df.sort_values("run_index", kind="stable")
    ok = df["status"] == "ok"
    rows: list[dict[str, Any]] = []
    for point, group in df.groupby(point_cols, sort=False, dropna=False):
        point = point if isinstance(point, tuple) else (point,)
        point_map = dict(zip(point_cols, point))
        base_rows = group[(group["variant"] == baseline) & ok.loc[group.index]]
        for variant, runs in group.groupby("variant", sort=False):
            good = runs[ok.loc[runs.index]]
            for ind in indicators:
                vals = pd.to_numeric(good[ind], errors="coerce").astype(float)
                vals = vals[np.isfinite(vals)]
                label = (list(map(str, point)), str(variant), ind)
                values = vals.to_numpy()
                lo, hi = _bootstrap_ci(values, n_boot, _rng(seed, "mean", *label))
                row: dict[str, Any] = dict(point_map)
                row.update(variant=variant, indicator=ind, n=int(values.size),
                           n_failed=int((runs["status"] != "ok").sum()),
                           mean=float(values.mean()) if values.size else math.nan,
                           std=float(values.std(ddof=1)) if values.size > 1 else math.nan,
                           ci_low=lo, ci_high=hi, baseline=baseline)
                if variant == baseline:
                    row.update(n_pairs=int(values.size), diff_mean=math.nan,
                               diff_ci_low=math.nan, diff_ci_high=math.nan, diff_pct=math.nan,
                               p_value=math.nan, note="baseline")
                else:
                    a = pd.Series(vals.to_numpy(), index=good.loc[vals.index, "seed_index"])
                    b = pd.to_numeric(base_rows[ind], errors="coerce").astype(float)
                    b = pd.Series(b.to_numpy(), index=base_rows["seed_index"].to_numpy())
                    b = b[np.isfinite(b)]
                    common = [s for s in a.index if s in b.index]
                    d = (a.loc[common].to_numpy() - b.loc[common].to_numpy())
                    dlo, dhi = _bootstrap_ci(d, n_boot, _rng(seed, "diff", *label))
                    p, note = _wilcoxon(d)
                    unpaired = int(values.size - len(common))
                    if unpaired:
                        left_out = f"{unpaired} runs without a baseline pair left out"
                        note = f"{note}; {left_out}" if note else left_out
                    bmean = float(b.loc[common].mean()) if common else math.nan
                    row.update(n_pairs=len(common),
                               diff_mean=float(d.mean()) if d.size else math.nan,
                               diff_ci_low=dlo, diff_ci_high=dhi,
                               diff_pct=(100.0 * float(d.mean()) / bmean
                                         if d.size and bmean != 0 else math.nan),
                               p_value=p, note=note)
                rows.append(row)
    columns = [*point_cols, "variant", "indicator", "n", "n_failed", "mean", "std", "ci_low",
               "ci_high", "baseline", "n_pairs", "diff_mean", "diff_ci_low", "diff_ci_high",
               "diff_pct", "p_value", "note"]
    return pd.DataFrame(rows, columns=columns)


# -- report --------------------------------------------------------------------------------
def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, (float, np.floating)):
        return f"{value:.0f}" if abs(value) >= 10**digits else f"{value:.{digits}g}"
    return str(value)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def cell(v: Any) -> str:
        return str(v).replace("|", "\\|").replace("\n", " ")
    lines = ["| " + " | ".join(map(cell, header)) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _slug(text: str) -> str:
    stem = Path(text).stem if text.endswith((".yaml", ".yml")) else text
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).strip("_") or "scenario"


def _distribution_png(df: pd.DataFrame, grid: Sequence[str], variants: Sequence[str],
                      indicator: str, title: str) -> bytes:
    """Box + strip plot of ``indicator`` per variant, one panel per grid point."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    uniq = {k: list(dict.fromkeys(df[k])) for k in grid}
    if len(grid) == 2:  # rows: the second key (e.g. soil), columns: the first (e.g. payload)
        ncols, nrows = len(uniq[grid[0]]), len(uniq[grid[1]])
        cells = [((c, r), {grid[0]: c, grid[1]: r}) for r in uniq[grid[1]] for c in uniq[grid[0]]]
    else:
        combos = list(itertools.product(*(uniq[k] for k in grid))) if grid else [()]
        ncols = min(len(combos), max(1, math.ceil(math.sqrt(len(combos)))))
        nrows = math.ceil(len(combos) / ncols)
        cells = [(combo, dict(zip(grid, combo))) for combo in combos]
    fig = Figure(figsize=(1.0 + max(3.0, 0.6 * len(variants)) * ncols,
                          0.8 + (2.8 + 0.2 * len(grid)) * nrows),
                 dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharey="row" if len(grid) <= 2 else False)
    jitter = np.random.default_rng(0)
    for i, (_, where) in enumerate(cells):
        ax = axes[i // ncols][i % ncols]
        sel = np.ones(len(df), dtype=bool)
        for k, v in where.items():
            sel &= (df[k] == v).to_numpy()
        data = []
        for variant in variants:
            v = pd.to_numeric(df.loc[sel & (df["variant"] == variant).to_numpy(), indicator],
                              errors="coerce").to_numpy(dtype=float)
            data.append(v[np.isfinite(v)])
        pos = np.arange(1, len(variants) + 1)
        nonempty = [j for j, d in enumerate(data) if d.size]
        if nonempty:
            ax.boxplot([data[j] for j in nonempty], positions=pos[nonempty], widths=0.6,
                       showfliers=False, medianprops={"color": "black"})
        for j, d in enumerate(data):
            ax.scatter(pos[j] + jitter.uniform(-0.18, 0.18, d.size), d, s=9, alpha=0.55,
                       color=f"C{j % 10}", zorder=3)
        ax.set_xticks(pos)
        ax.set_xticklabels(variants, rotation=35, ha="right", fontsize=8)
        ax.set_xlim(0.4, len(variants) + 0.6)
        ax.set_title("\n".join(f"{k.rsplit('.', 1)[-1]} = {v}" for k, v in where.items())
                     or "all runs", fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
        if i % ncols == 0:
            ax.set_ylabel(indicator, fontsize=9)
    for j in range(len(cells), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    fig.suptitle(title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def campaign_report(out_dir: str | Path, indicators: Sequence[str] = DEFAULT_INDICATORS,
                    figure_indicators: Sequence[str] = ("tracking_cm_mean", "lateral_cm_max",
                                                        "heading_rad_mean"),
                    n_boot: int = 2000, seed: int = 0) -> Path:
    """Write ``report.md`` (summary tables), ``summary.csv`` and ``figures/*.png``; return the
    report's path.

    The results come from ``results.parquet`` (consolidated from the run files first if it is
    missing).  The baseline is the spec's (``campaign.json``).
    """
    out = Path(out_dir)
    meta: dict[str, Any] = {}
    if (out / _META).is_file():
        meta = json.loads((out / _META).read_text())
    if not (out / _RESULTS).is_file():
        if not meta:
            raise CampaignError(f"{out} holds no campaign results ({_RESULTS} or {_META})")
        _consolidate(out, expand(_spec_from_meta(meta)))
    df = load_results(out)
    if df.empty:
        raise CampaignError(f"{out / _RESULTS} has no runs yet")
    grid = grid_columns(df)
    spec_variants = (meta.get("spec") or {}).get("variants") or []
    variants = [v for v in spec_variants if v in set(df["variant"])] + \
        [v for v in dict.fromkeys(df["variant"]) if v not in spec_variants]
    baseline = meta.get("baseline") or ("conventional" if "conventional" in variants
                                        else variants[0])
    if baseline not in variants:
        baseline = variants[0]
    indicators = [i for i in indicators if i in df.columns]
    summary = summarise(df, baseline=baseline, indicators=indicators, n_boot=n_boot, seed=seed)
    atomic_write_text(out / _SUMMARY, summary.to_csv(index=False))

    name = meta.get("name") or "campaign"
    n_ok = int((df["status"] == "ok").sum())
    n_failed = len(df) - n_ok
    lines = [f"# Campaign `{name}`", ""]
    if meta.get("description"):
        lines += [str(meta["description"]).strip(), ""]
    expected = meta.get("n_runs")
    n_missed = int((df["deadline_misses"].fillna(0) > 0).sum())
    run_minutes = np.nansum(df["wall_s"].to_numpy(dtype=float)) / 60
    grid_text = "; ".join(f"`{k}` = {', '.join(map(str, dict.fromkeys(df[k])))}"
                          for k in grid) or "none"
    lines += [(f"- runs: {len(df)}{f' of {expected}' if expected else ''} ({n_ok} ok, "
               f"{n_failed} failed); total run time {run_minutes:.1f} min"),
              f"- scenarios: {', '.join(f'`{s}`' for s in dict.fromkeys(df['scenario']))}",
              f"- grid: {grid_text}",
              f"- variants: {', '.join(f'`{v}`' for v in variants)} (baseline `{baseline}`)",
              f"- seeds per point: {int(df['seed_index'].nunique())}",
              (f"- runs with deadline misses: {n_missed} (a missed deadline makes a run's "
               "result depend on the machine's load; all others are reproducible exactly)"),
              ""]
    early = df[(df["status"] == "ok") & df["end_reason"].notna()
               & (df["end_reason"] != "completed")]
    if n_failed:
        fails = df[df["status"] != "ok"]
        lines += ["## Failed runs", "", _md_table(
            ["run_id", "scenario", *grid, "variant", "seed", "error"],
            [[r["run_id"], r["scenario"], *(r[k] for k in grid), r["variant"],
              r["seed_index"], str(r["error"])[:200]] for _, r in fails.iterrows()]), ""]
    if len(early):
        lines += ["## Runs that ended early", "", _md_table(
            ["run_id", "scenario", *grid, "variant", "seed", "end_reason"],
            [[r["run_id"], r["scenario"], *(r[k] for k in grid), r["variant"],
              r["seed_index"], str(r["end_reason"])[:200]] for _, r in early.iterrows()]), ""]
    method = (f"Mean over seeds with a 95 % percentile-bootstrap interval ({n_boot} resamples, "
              f"seed {seed}); Δ = variant − `{baseline}` paired on the seed (same noise), with "
              "its bootstrap interval, the change relative to the baseline's mean, and the "
              "two-sided Wilcoxon signed-rank p-value (none below 6 pairs).  Failed runs are "
              "left out.  Solve and step times are wall-clock measurements of this machine.")
    lines += ["## Summary", "", method, ""]
    point_cols = ["scenario", *grid]
    for ind in indicators:
        part = summary[summary["indicator"] == ind]
        lines += [f"### `{ind}`", "", _md_table(
            [*point_cols, "variant", "n", "mean [95 % CI]", "Δ [95 % CI]", "Δ %", "p", "note"],
            [[*(r[c] for c in point_cols), r["variant"], r["n"],
              f"{_fmt(r['mean'])} [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]",
              "–" if r["variant"] == baseline else
              f"{_fmt(r['diff_mean'])} [{_fmt(r['diff_ci_low'])}, {_fmt(r['diff_ci_high'])}]",
              f"{r['diff_pct']:+.1f}" if math.isfinite(r["diff_pct"]) else "–",
              _fmt(r["p_value"]) if math.isfinite(r["p_value"]) else "–",
              r["note"] if r["note"] != "baseline" else ""]
             for _, r in part.iterrows()]), ""]
    figs = [i for i in figure_indicators if i in df.columns]
    if figs:
        caption = ("Box plots (median, quartiles, whiskers at 1.5 IQR) with every run as a "
                   "dot, per variant; one panel per grid point.")
        lines += ["## Distributions", "", caption, ""]
        ok_df = df[df["status"] == "ok"]
        for s_i, scenario in enumerate(dict.fromkeys(df["scenario"])):
            sub = ok_df[ok_df["scenario"] == scenario]
            if sub.empty:
                continue
            for ind in figs:
                rel = f"{_FIGURES}/{s_i:02d}-{_slug(str(scenario))}-{ind}.png"
                png = _distribution_png(sub, grid, variants, ind, f"{scenario}: {ind}")
                atomic_write_bytes(out / rel, png)
                lines += [f"![{scenario}: {ind}]({rel})", ""]
    path = out / _REPORT
    atomic_write_text(path, "\n".join(lines).rstrip() + "\n")
    return path
