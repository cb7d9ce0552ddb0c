"""Optuna studies over a controller's parameters on a scenario set (:func:`tune`) and the
evaluation of a chosen controller on another set (:func:`validate`).

A study (Optuna, minimising the :mod:`~trackmpc.analysis.tune.objective`) lives in a storage
(SQLite by default: ``sqlite:///<out>/study.db``), so it is resumable -- running :func:`tune` again
with the same storage and study name adds trials -- and inspectable with ``optuna-dashboard``.
Every trial is one batch of campaign runs (:mod:`~trackmpc.analysis.tune.batch`): the controller
with the trial's parameters on every entry of the set x its first K seeds; Optuna's MedianPruner
may stop it after any entry.  The sampler is a seeded TPE, so a study is reproducible.  A study
records what it was made on and refuses to resume with any of it changed; a ``test`` set is
refused.

The parts: :mod:`~trackmpc.analysis.tune.settings` (:class:`StudySettings`),
:mod:`~trackmpc.analysis.tune.storage` (the Optuna storage, sampler, pruner and recorded
settings) and :mod:`~trackmpc.analysis.tune.trials` (the runs of a trial, :class:`TrialReport`);
every name of ``__all__`` is importable from here.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trackmpc.analysis.tune.default_spaces import default_space
from trackmpc.analysis.tune.dimensions import SearchSpace
from trackmpc.analysis.tune.objective import DEFAULT_OBJECTIVE, Objective, parse_objective
from trackmpc.analysis.tune.sets import ScenarioSet, load_set
from trackmpc.analysis.tune.settings import StudySettings
from trackmpc.analysis.tune.space import load_space
from trackmpc.analysis.tune.storage import (
    _existing_trials,
    _optuna,
    _pruner,
    _record,
    _sampler,
    _sqlite_folder,
)
from trackmpc.analysis.tune.trials import (
    TrialReport,
    _backend,
    _reporter,
    _rows_by_entry,
    _scales,
    _trial_function,
)
from trackmpc.control.registry import ControllerChoice, resolve
from trackmpc.errors import TuneError
from trackmpc.scenario.preset import plain

__all__ = [
    "TuneResult",
    "Validation",
    "space_for",
    "tune",
    "validate",
]

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` returns."""

    study: Any  # the optuna.Study
    storage: str
    outputs: dict[str, Path]  # the files written (empty without out_dir)

    @property
    def best_choice(self) -> ControllerChoice:
        """The best complete trial's controller and parameters."""
        from trackmpc.analysis.tune.report import best_choice

        return best_choice(self.study)


@dataclass(frozen=True)
class Validation:
    """A controller evaluated on a set (:func:`validate`)."""

    choice: ControllerChoice
    scenario_set: ScenarioSet
    objective: Objective
    value: float
    entry_scores: dict[str, float]
    rows: dict[str, list[dict[str, Any]]]
    reference_rows: dict[str, list[dict[str, Any]]] = field(default_factory=dict)


def _as_set(scenario_set: ScenarioSet | str | Path) -> ScenarioSet:
    return scenario_set if isinstance(scenario_set, ScenarioSet) else load_set(scenario_set)


def _as_objective(objective: Objective | str | None) -> Objective:
    if isinstance(objective, Objective):
        return objective
    return parse_objective(objective or DEFAULT_OBJECTIVE)


def space_for(
    controller: str | ControllerChoice,
    scenario_set: ScenarioSet,
    space: SearchSpace | str | Path | None = None,
) -> SearchSpace:
    """The search space of a study: ``space`` (a space or a file) or the controller's default,
    derived from the configuration it runs with on the set's first entry.  For a
    :class:`ControllerChoice` (a preset) the default space is centred on its parameters, and
    (with any space) those no dimension or fixed value sets are fixed at the preset's values."""
    choice = controller if isinstance(controller, ControllerChoice) else None
    name = controller.name if isinstance(controller, ControllerChoice) else controller
    if isinstance(space, SearchSpace):
        sp = space
    elif space is not None:
        sp = load_space(space, name)
    else:
        from trackmpc.scenario.run import controller_config, prepare

        entry = resolve(name)
        first = scenario_set.entries[0]
        _, setup = prepare(first.source, overrides=first.overrides)
        config = controller_config(setup, controller) if entry.config is not None else None
        sp = default_space(name, entry.kind, config)
    if choice is None or not choice.params:
        return sp
    set_by_space = {t.split(".")[0] for d in sp.dimensions for t in d.targets}
    set_by_space |= {t.split(".")[0] for t in sp.fixed}
    kept = {k: v for k, v in choice.params.items() if k not in set_by_space}
    return SearchSpace(sp.dimensions, {**kept, **sp.fixed})


def tune(
    controller: str | ControllerChoice,
    scenario_set: ScenarioSet | str | Path,
    *,
    storage: str | None = None,
    out_dir: str | Path | None = None,
    study_name: str | None = None,
    objective: Objective | str | None = None,
    space: SearchSpace | str | Path | None = None,
    settings: StudySettings | None = None,
    on_trial: Callable[[TrialReport], None] | None = None,
    on_run: Callable[[int, int], None] | None = None,
) -> TuneResult:
    """Search ``controller``'s parameters on ``scenario_set``; returns the study and the files
    written.

    Parameters
    ----------
    controller : str or ControllerChoice
        Any registered controller (``trackmpc.control.registry.controller_names()``) or
        module:Class; or a choice with parameters (a preset, :func:`load_preset`): the study
        then searches around the preset and starts from it.
    scenario_set : ScenarioSet, or a built-in name or path for :func:`load_set`
        Its role must be ``tune`` or ``validate`` (a ``test`` set is refused).
    storage : str, optional
        An Optuna storage URL (default ``sqlite:///<out_dir>/study.db``).
    out_dir : str or Path, optional
        Where :func:`~trackmpc.analysis.tune.report.write_outputs` puts the preset, summary, history
        figure, importance and trial table -- also when the study is interrupted (Ctrl-C).
    study_name : str, optional
        Default ``"<controller>@<set>"``.
    objective : Objective or str, optional
        Default :data:`~trackmpc.analysis.tune.objective.DEFAULT_OBJECTIVE` normalised by
        ``conventional``.
    space : SearchSpace or a file, optional
        Default: :func:`~trackmpc.analysis.tune.space.default_space` of the controller.
    settings : StudySettings, optional
    on_trial : callable, optional
        Called with a :class:`TrialReport` after every trial.
    on_run : callable, optional
        Called as ``on_run(done, total)`` after every run of the current batch.

    Raises
    ------
    TuneError
        A test set, settings that differ from the study's recorded ones, an unusable reference.
    """
    optuna = _optuna()
    settings = settings or StudySettings()
    if storage is None:
        if out_dir is None:
            raise TuneError("give a storage URL or an out_dir (whose study.db is the default)")
        storage = f"sqlite:///{Path(out_dir) / 'study.db'}"
    sset = _as_set(scenario_set)
    if sset.role.reported_only:
        raise TuneError(
            f"set {sset.name!r} has role {sset.role.value!r}: it is reported, never used for a "
            "choice; tune on a set with role 'tune'"
        )
    sp = space_for(controller, sset, space)
    if isinstance(controller, ControllerChoice):  # a preset: its controller, centred on it
        controller = controller.name
    resolve(controller)
    obj = _as_objective(objective)
    name = study_name or f"{controller}@{sset.name}"
    recorded = {
        "controller": controller,
        "set": sset.name,
        "set_source": sset.source,
        "set_digest": sset.digest,
        "seeds": settings.seeds,
        "objective": obj.to_dict(),
        "space": plain(sp.to_dict()),
        "duration_s": settings.duration_s,
        "deadline_s": settings.deadline_s,
        "sampler_seed": settings.seed,
        "entries": [e.name for e in sset.entries],
        "weights": [e.weight for e in sset.entries],
    }
    _sqlite_folder(storage)
    n_existing = _existing_trials(optuna, storage, name)
    study = optuna.create_study(
        storage=storage,
        study_name=name,
        direction="minimize",
        sampler=_sampler(optuna, settings, n_existing or 0),
        pruner=_pruner(optuna, settings),
        load_if_exists=True,
    )
    _record(study, recorded)
    if settings.trials:  # each session's start and sampler settings, to reproduce the study
        sessions = list(study.user_attrs.get("sessions", []))
        study.set_user_attr(
            "sessions",
            sessions
            + [
                {
                    "start": n_existing or 0,
                    "seed": settings.seed,
                    "startup_trials": settings.startup_trials,
                    "prune": settings.prune,
                    "default_trial": settings.default_trial,
                }
            ],
        )
    try:
        _optimise(study, controller, sset, obj, sp, settings, on_trial, on_run)
    finally:
        outputs = {} if out_dir is None else _write(study, out_dir, storage)
    return TuneResult(study=study, storage=storage, outputs=outputs)


def _write(study: Any, out_dir: str | Path, storage: str) -> dict[str, Path]:
    from trackmpc.analysis.tune.report import write_outputs

    return write_outputs(study, out_dir, storage)


def _optimise(
    study: Any,
    controller: str,
    sset: ScenarioSet,
    obj: Objective,
    sp: SearchSpace,
    settings: StudySettings,
    on_trial: Callable[[TrialReport], None] | None,
    on_run: Callable[[int, int], None] | None,
) -> None:
    if settings.trials == 0:
        return
    with _backend(settings) as scheduler:
        if "scales" not in study.user_attrs:
            scales, ref_rows = _scales(obj, sset, settings, scheduler, on_run)
            study.set_user_attr("scales", scales)
            study.set_user_attr("reference_means", {k: obj.means(r) for k, r in ref_rows.items()})
        scales = study.user_attrs["scales"]
        defaults = sp.defaults()
        if not study.trials and settings.default_trial and defaults is not None:
            study.enqueue_trial(defaults, user_attrs={"origin": "defaults"})
        evaluate = _trial_function(controller, sset, obj, sp, scales, settings, scheduler, on_run)
        callbacks = [] if on_trial is None else [_reporter(sset, on_trial)]
        study.optimize(
            evaluate, n_trials=settings.trials, callbacks=callbacks, gc_after_trial=False
        )


def validate(
    choice: ControllerChoice | str,
    scenario_set: ScenarioSet | str | Path,
    *,
    objective: Objective | str | None = None,
    settings: StudySettings | None = None,
    on_run: Callable[[int, int], None] | None = None,
) -> Validation:
    """Evaluate a controller (a preset's choice, or a name with its defaults) on a set: every
    entry x seeds, the reference controller on the same runs, per-entry scores and the
    objective.  Any set may be used (this is how test-set numbers are reported)."""
    settings = settings or StudySettings()
    sset = _as_set(scenario_set)
    obj = _as_objective(objective)
    if isinstance(choice, str):
        choice = ControllerChoice(name=choice)
    resolve(choice.name)
    with _backend(settings) as scheduler:
        by_entry = _rows_by_entry(sset, choice.name, choice.params, settings, scheduler, on_run)
        scales, ref_rows = _scales(obj, sset, settings, scheduler, on_run)
    scores = {name: obj.entry_score(r, scales[name]) for name, r in by_entry.items()}
    value = obj.combine([scores[e.name] for e in sset.entries], [e.weight for e in sset.entries])
    return Validation(
        choice=choice,
        scenario_set=sset,
        objective=obj,
        value=value,
        entry_scores=scores,
        rows=by_entry,
        reference_rows=ref_rows,
    )
