"""The study's report pieces on synthetic studies (no runs): parameter importance against a
known answer, the history figure with complete, pruned and default trials."""

from __future__ import annotations

import io

import optuna
import pytest
from matplotlib.image import imread

from trackmpc.analysis.tune import history_png, importance

SETTINGS = {
    "controller": "conventional",
    "set": "tiny",
    "entries": ["a"],
    "objective": {
        "expression": "lateral_cm.mean",
        "reference": "conventional",
        "violation_penalty": 1.0,
        "deadline_penalty": 0.0,
        "failure_score": 10.0,
    },
}


def synthetic_study(n=30):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    study.set_user_attr("settings", SETTINGS)
    # only x matters; y is noise-free but irrelevant
    study.optimize(
        lambda t: (t.suggest_float("x", -1, 1) - 0.3) ** 2 + 0.0 * t.suggest_float("y", -1, 1),
        n_trials=n,
    )
    return study


def test_importance_finds_the_only_parameter_that_matters():
    imp = importance(synthetic_study())
    assert set(imp) == {"x", "y"} and sum(imp.values()) == pytest.approx(1.0)
    assert imp["x"] > 0.8 > imp["y"]


def test_importance_needs_enough_trials():
    assert "needs at least 5 complete trials (3 so far)" == importance(synthetic_study(3))


def test_history_figure_draws_complete_pruned_and_default_trials():
    study = synthetic_study(6)
    dist = {"x": optuna.distributions.FloatDistribution(-1, 1)}
    study.add_trial(
        optuna.trial.create_trial(
            params={"x": 0.9},
            distributions=dist,
            state=optuna.trial.TrialState.PRUNED,
            intermediate_values={0: 3.0, 1: 2.5},
        )
    )
    study.add_trial(
        optuna.trial.create_trial(
            params={"x": 0.3}, distributions=dist, value=0.05, user_attrs={"origin": "defaults"}
        )
    )
    png = history_png(study)
    image = imread(io.BytesIO(png), format="png")
    assert image.shape[0] > 400 and image.shape[1] > 800
    assert image[..., :3].std() > 0.05  # not a blank canvas
