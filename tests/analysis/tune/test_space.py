"""Search spaces: the defaults derived from a controller's configuration, files, assembly of
the controller's parameters."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import yaml

from trackmpc._validate import Integer, Real, Validated, param
from trackmpc.analysis.tune import (
    DimensionKind,
    SearchSpace,
    default_space,
    load_set,
    load_space,
    space_for,
)
from trackmpc.control.nmpc.presets import PRESETS
from trackmpc.control.supervisor.config import SupervisorConfig
from trackmpc.errors import TuneError


def dims(space):
    return {d.name: d for d in space.dimensions}


def test_nmpc_default_space_searches_weights_horizon_and_the_estimator():
    space = default_space("improved", "nmpc", PRESETS["improved"])
    d = dims(space)
    assert set(d) == {
        "q_heading",
        "r",
        "s",
        "horizon_steps",
        "estimator_window_samples",
        "estimator_prior_weight",
    }
    assert (d["q_heading"].low, d["q_heading"].high, d["q_heading"].log) == (1.0, 100.0, True)
    assert d["r"].targets == ("r_weights.0", "r_weights.1")  # left/right tied
    assert d["horizon_steps"].kind is DimensionKind.INT
    # the defaults are the preset's own values (Table 2 and the estimator's prior)
    params = space.params(space.defaults())
    ocp = PRESETS["improved"].ocp
    assert params["q_weights"] == list(ocp.q_weights)
    assert params["r_weights"] == list(ocp.r_weights) and params["s_weights"] == list(ocp.s_weights)
    assert params["horizon_steps"] == ocp.horizon_steps
    assert params["estimator_prior_weight"] == PRESETS["improved"].estimator.prior_weight


def test_presets_without_an_estimator_or_a_prior_search_less():
    assert "estimator_window_samples" not in dims(
        default_space("conventional", "nmpc", PRESETS["conventional"])
    )
    paper = dims(default_space("improved-paper-lm", "nmpc", PRESETS["improved-paper-lm"]))
    assert "estimator_window_samples" in paper and "estimator_prior_weight" not in paper


def test_the_space_of_a_study_is_the_one_the_controller_runs_with_on_the_set():
    space = space_for("improved", load_set("tune"))
    assert space.to_dict() == default_space("improved", "nmpc", PRESETS["improved"]).to_dict()


def test_a_presets_unsearched_parameters_stay_fixed_with_a_given_space_too():
    from trackmpc.analysis.tune.dimensions import Dimension
    from trackmpc.control.registry import ControllerChoice

    given = SearchSpace(
        (
            Dimension(
                name="k_x_per_s",
                kind=DimensionKind.FLOAT,
                low=0.1,
                high=2.0,
                targets=("k_x_per_s",),
                default=0.5,
            ),
        ),
        {"k_y_per_m2": 20.0},
    )
    preset = ControllerChoice(
        name="kanayama",
        params={"k_x_per_s": 0.7, "k_y_per_m2": 30.0, "dead_reckoning_limit_s": 2.5},
    )
    space = space_for(preset, load_set("tune"), given)
    # what the space searches or fixes wins; the rest is the preset's
    assert space.params({"k_x_per_s": 1.0}) == {
        "k_x_per_s": 1.0,
        "k_y_per_m2": 20.0,
        "dead_reckoning_limit_s": 2.5,
    }


@dataclass(frozen=True, kw_only=True)
class _GainsConfig(SupervisorConfig):
    lookahead_m: float = param(1.5, Real(0.3, 3.0))
    gain: float = param(0.8, Real(0.0, low_open=True))
    window: int = param(8, Integer(5, 10))
    off: float = param(0.0, Real(0.0))


def test_baseline_default_space_comes_from_the_config_constraints():
    space = default_space("my-baseline", "baseline", _GainsConfig())
    d = dims(space)
    # not the supervisor's settings (but its delay compensation, as adaptive has), not a zero
    assert set(d) == {"lookahead_m", "gain", "window", "delay_compensation_s", "delay_source"}
    assert d["delay_source"].choices == ("assumed", "measured")
    assert d["delay_source"].default == "assumed"
    assert (d["lookahead_m"].low, d["lookahead_m"].high) == (0.3, 3.0)  # clipped to Real()
    assert (d["gain"].low, d["gain"].high) == pytest.approx((0.08, 8.0))
    assert (d["window"].low, d["window"].high) == (5, 10)
    assert (d["delay_compensation_s"].low, d["delay_compensation_s"].high) == (0.0, 0.25)
    assert space.params(space.defaults()) == {
        "lookahead_m": 1.5,
        "gain": 0.8,
        "window": 8,
        "delay_compensation_s": 0.0,
        "delay_source": "assumed",
        "lever_arm_compensation": True,
    }


def test_a_controller_without_numbers_needs_a_space_file():
    @dataclass(frozen=True, kw_only=True)
    class Flags(Validated):
        pass

    with pytest.raises(TuneError, match="--space"):
        default_space("flags", "baseline", Flags())
    with pytest.raises(TuneError, match="--space"):
        default_space("plugin", "plugin", None)


def test_space_file_with_choices_ties_and_fixed_components(tmp_path):
    path = tmp_path / "space.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "controller": "improved-plus",
                "dimensions": {
                    "q_pos": {
                        "low": 10,
                        "high": 100,
                        "log": True,
                        "targets": ["q_weights.0", "q_weights.1"],
                    },
                    "horizon_steps": {"low": 8, "high": 16, "type": "int", "default": 12},
                    "input_reference": {"choices": ["curvature", "curvature_slip_aware"]},
                },
                "fixed": {"q_weights.2": 10.0, "solver": "gauss_newton"},
            }
        )
    )
    space = load_space(path, "improved-plus")
    assert space.params({"q_pos": 20.0, "horizon_steps": 9, "input_reference": "curvature"}) == {
        "q_weights": [20.0, 20.0, 10.0],
        "horizon_steps": 9,
        "input_reference": "curvature",
        "solver": "gauss_newton",
    }
    assert space.defaults() is None  # q_pos has no default
    with pytest.raises(TuneError, match="is for controller 'improved-plus', not 'improved'"):
        load_space(path, "improved")


@pytest.mark.parametrize(
    "data,match",
    [
        (
            {"dimensions": {"a": {"low": 1, "high": 2, "targets": ["q_weights.0", "q_weights.2"]}}},
            r"not \[1\]",
        ),
        (
            {
                "dimensions": {
                    "a": {"low": 1, "high": 2, "targets": ["horizon_steps"]},
                    "b": {"low": 1, "high": 2, "targets": ["horizon_steps"]},
                }
            },
            "more than once",
        ),
        ({"dimensions": {"a": {"low": 0, "high": 2, "log": True}}}, "log: true"),
        ({"dimensions": {"a": {"low": 3, "high": 2}}}, "low <= high"),
        ({"dimensions": {"a": {"low": 1, "high": 2, "choices": [1, 2]}}}, "not both"),
        ({"dimensions": {}}, "dimensions"),
    ],
)
def test_bad_space_files_are_refused(tmp_path, data, match):
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(TuneError, match=match):
        load_space(path)


def test_suggest_samples_inside_the_ranges():
    import optuna

    space = default_space("improved", "nmpc", PRESETS["improved"])
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    for _ in range(20):
        trial = study.ask()
        values = space.suggest(trial)
        assert all(d.contains(values[d.name]) for d in space.dimensions)
        study.tell(trial, 0.0)
    with pytest.raises(TuneError, match=r"components \[2\] of 'q_weights' but not \[0, 1\]"):
        SearchSpace(space.dimensions, {})  # q_weights.0 and .1 no longer fixed
