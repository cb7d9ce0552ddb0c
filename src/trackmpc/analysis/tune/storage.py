"""The Optuna side of a study (:mod:`trackmpc.analysis.tune.study`): the optional import, the seeded
sampler and the pruner a session opens the study with, the folder of a SQLite storage, the
trials a stored study already has, and the settings a study records so that resuming it with
other ones is refused (the study's ``settings`` user attribute; its keys are those of the
studies already stored, e.g. ``docs/tuning/*/study.db``).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.analysis.tune.settings import StudySettings
from trackmpc.errors import TuneError

__all__: list[str] = []

#: Study attributes that must match when a study is resumed.
_RECORDED = (
    "controller",
    "set",
    "set_digest",
    "seeds",
    "objective",
    "space",
    "duration_s",
    "deadline_s",
)


def _optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise TuneError("trackmpc tune needs Optuna: pip install 'trackmpc[tune]'") from None
    return optuna


def _sampler(optuna: Any, settings: StudySettings, n_existing: int) -> Any:
    seed = int(
        np.random.SeedSequence(settings.seed, spawn_key=(n_existing,)).generate_state(1, np.uint32)[
            0
        ]
    )
    with warnings.catch_warnings():  # multivariate TPE is marked experimental
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(
            seed=seed, multivariate=True, n_startup_trials=settings.startup_trials
        )


def _pruner(optuna: Any, settings: StudySettings) -> Any:
    if not settings.prune:
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(
        n_startup_trials=min(5, settings.startup_trials), n_warmup_steps=1
    )


def _sqlite_folder(storage: str) -> None:
    """Create the folder of a SQLite storage file (SQLite creates the file, not its folder)."""
    prefix = "sqlite:///"
    if (
        isinstance(storage, str)
        and storage.startswith(prefix)
        and storage[len(prefix) :] not in ("", ":memory:")
    ):
        Path(storage[len(prefix) :]).parent.mkdir(parents=True, exist_ok=True)


def _existing_trials(optuna: Any, storage: str, name: str) -> int | None:
    for summary in optuna.study.get_all_study_summaries(storage):
        if summary.study_name == name:
            return int(summary.n_trials)
    return None


def _record(study: Any, recorded: Mapping[str, Any]) -> None:
    """Record the study's settings, or refuse to resume it with other ones."""
    old = study.user_attrs.get("settings")
    if old is None:
        study.set_user_attr("settings", dict(recorded))
        return
    changed = [k for k in _RECORDED if old.get(k) != recorded.get(k)]
    if changed:
        what = "; ".join(f"{k}: study {old.get(k)!r}, now {recorded.get(k)!r}" for k in changed)
        raise TuneError(
            f"study {study.study_name!r} was made with other settings ({what}); its "
            "trials would not be comparable: give another --study-name or storage"
        )
