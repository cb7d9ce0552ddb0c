"""Expansion of a campaign spec into runs, and the seed of every run.

A spec expands to the Cartesian product

    scenario x grid point x seed x variant

(variant innermost, so the runs of one seed for all variants finish close together and an
interrupted campaign leaves complete pairs).  Every run is an independent :class:`RunTask` with a
stable ``run_id`` (a hash of its inputs) that can execute anywhere
(:mod:`trackmpc.analysis.campaign.executors`).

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
"""

from __future__ import annotations

import copy
import hashlib
import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.analysis.campaign.spec import CampaignSpec, _canonical_json
from trackmpc.scenario.spec import merge_specs

__all__ = ["RunTask", "derive_seed", "expand"]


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
        row: dict[str, Any] = {
            "run_index": self.index,
            "run_id": self.run_id,
            "scenario": self.scenario,
        }
        row.update(dict(self.columns))
        row.update(variant=self.variant, seed_index=self.seed_index, seed=self.seed)
        if "duration_s" not in row:
            row["duration_s"] = self.duration_s
        return row


def _group_words(scenario: str, point: Mapping[str, Any]) -> tuple[int, int]:
    digest = hashlib.sha256(
        _canonical_json({"scenario": scenario, "grid": dict(point)}).encode()
    ).digest()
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
                    overrides = merge_specs(
                        base_overrides, {"controller": {"variant": variant}, "seed": seed}
                    )
                    run_id = hashlib.sha256(
                        _canonical_json(
                            {
                                "scenario": scenario,
                                "grid": grid_map,
                                "variant": variant,
                                "seed_index": seed_index,
                                "seed": seed,
                                "duration_s": spec.duration_s,
                                "overrides": spec.overrides,
                            }
                        ).encode()
                    ).hexdigest()[:16]
                    tasks.append(
                        RunTask(
                            index=len(tasks),
                            run_id=run_id,
                            scenario=scenario,
                            scenario_source=source,
                            grid=grid,
                            columns=cols,
                            variant=variant,
                            seed_index=seed_index,
                            seed=seed,
                            duration_s=float(duration) if duration is not None else None,
                            overrides=overrides,
                        )
                    )
    return tasks
