"""Tuning without fooling ourselves: scenario sets, Optuna studies over any registered
controller's parameters, presets.

The protocol (``docs/tuning.md``): every choice of weights, gains and options is made on a set
whose role is ``tune``; a choice is checked on ``validate``; ``test`` is reported, never used for
a choice.  Baselines get the same procedure and trial budget as the NMPC.  Typical use::

    from trackmpc.analysis.tune import StudySettings, load_preset, tune, validate

    result = tune("improved", "tune", out_dir="runs/improved",   # study in runs/improved/study.db
                  settings=StudySettings(trials=40, seeds=3, workers=2))
    result.best_choice, result.outputs["preset"]
    check = validate(load_preset("runs/improved/preset.yaml"), "validate")

One concept per module (``sets``, ``dimensions``, ``space``, ``default_spaces``, ``objective``,
``batch``, ``settings``, ``storage``, ``trials``, ``study``, ``preset``, ``compare``,
``comparison``, ``compare_report``, ``report``); every public name is importable from here.
Optuna is an optional dependency (``pip install 'trackmpc[tune]'``); importing this package does
not import it.
"""

from trackmpc.analysis.tune.batch import Batch, run_batch, set_batch
from trackmpc.analysis.tune.compare import compare_on_set, comparison_from_runs
from trackmpc.analysis.tune.compare_report import comparison_markdown, write_comparison
from trackmpc.analysis.tune.comparison import SetComparison
from trackmpc.analysis.tune.default_spaces import default_space
from trackmpc.analysis.tune.dimensions import Dimension, DimensionKind, SearchSpace
from trackmpc.analysis.tune.objective import DEFAULT_OBJECTIVE, Objective, Term, parse_objective
from trackmpc.analysis.tune.report import (
    best_choice,
    history_png,
    importance,
    validation_table,
    write_outputs,
    write_validation,
)
from trackmpc.analysis.tune.sets import (
    EntryInfo,
    ScenarioSet,
    SetEntry,
    SetRole,
    builtin_sets,
    check_disjoint,
    load_set,
    run_pairs,
)
from trackmpc.analysis.tune.settings import StudySettings
from trackmpc.analysis.tune.space import load_space
from trackmpc.analysis.tune.study import TuneResult, Validation, space_for, tune, validate
from trackmpc.analysis.tune.trials import TrialReport
from trackmpc.errors import TuneError
from trackmpc.scenario.preset import load_preset, preset_name, preset_overrides, write_preset

__all__ = [
    "DEFAULT_OBJECTIVE",
    "Batch",
    "Dimension",
    "DimensionKind",
    "EntryInfo",
    "Objective",
    "ScenarioSet",
    "SearchSpace",
    "SetEntry",
    "SetComparison",
    "SetRole",
    "StudySettings",
    "Term",
    "TrialReport",
    "TuneError",
    "TuneResult",
    "Validation",
    "best_choice",
    "builtin_sets",
    "check_disjoint",
    "compare_on_set",
    "comparison_from_runs",
    "comparison_markdown",
    "default_space",
    "history_png",
    "importance",
    "load_preset",
    "load_set",
    "load_space",
    "parse_objective",
    "preset_name",
    "preset_overrides",
    "run_batch",
    "run_pairs",
    "set_batch",
    "write_comparison",
    "space_for",
    "tune",
    "validate",
    "validation_table",
    "write_outputs",
    "write_preset",
    "write_validation",
]
