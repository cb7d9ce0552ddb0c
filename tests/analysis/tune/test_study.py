"""Studies end to end on a tiny set (two entries, two seeds, 1 s runs): the outputs, resuming,
the seeded sampler, presets that run, validation reproducing a trial, pruning's stop."""

from __future__ import annotations

import math
import shlex

import optuna
import pytest
import yaml

import trackmpc
from trackmpc.analysis.tune import (
    StudySettings,
    load_preset,
    load_set,
    preset_overrides,
    run_batch,
    set_batch,
    tune,
    validate,
)
from trackmpc.cli import main
from trackmpc.errors import TuneError

QUICK = StudySettings(trials=2, startup_trials=1)


@pytest.fixture(autouse=True)
def _quiet_optuna():
    optuna.logging.set_verbosity(optuna.logging.WARNING)


def params_of(study):
    return [t.params for t in study.trials]


def test_a_tiny_study_end_to_end_through_the_cli_and_its_reproduction(
    tiny_set_file, tmp_path, capsys
):
    out = tmp_path / "study"
    args = [
        "tune",
        "conventional",
        "--set",
        str(tiny_set_file),
        "--startup-trials",
        "1",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(args + ["--trials", "2"]) == 0
    assert main(args + ["--trials", "1", "--seed", "5"]) == 0  # a second session
    text = capsys.readouterr().out
    assert "best trial" in text and "3 trials" in text
    for name in (
        "study.db",
        "preset.yaml",
        "summary.md",
        "history.png",
        "importance.md",
        "trials.csv",
        "space.yaml",
    ):
        assert (out / name).is_file(), name
    assert (out / "history.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    study = optuna.load_study(study_name="conventional@tiny", storage=f"sqlite:///{out}/study.db")
    assert len(study.trials) == 3
    # trial 0 is the controller as it ships: it is the reference, so it scores the weights' sum
    assert study.trials[0].user_attrs["origin"] == "defaults"
    assert study.trials[0].value == pytest.approx(2.0, rel=1e-12)
    summary = (out / "summary.md").read_text()
    assert f"trial {study.best_trial.number}, objective {study.best_value:.4g}" in summary
    choice = load_preset(out / "preset.yaml")
    assert choice.name == "conventional"
    assert choice.params == study.best_trial.user_attrs["params"]
    # the summary's commands, one per session, reproduce the study in a fresh folder
    block = summary.split("## Reproduce")[1].split("```")[1]
    commands = [shlex.split(line) for line in block.strip().splitlines()]
    assert len(commands) == 2 and all(
        c[:3] == ["trackmpc", "tune", "conventional"] for c in commands
    )
    for command in commands:
        assert main(command[1:] + ["--quiet"]) == 0
    again = optuna.load_study(
        study_name="conventional@tiny", storage=f"sqlite:///{out}-reproduced/study.db"
    )
    assert params_of(again) == params_of(study)
    assert [t.value for t in again.trials] == [t.value for t in study.trials]
    assert load_preset(f"{out}-reproduced/preset.yaml") == choice


def test_resuming_adds_trials_and_refuses_other_settings(tiny_set_file, tmp_path):
    storage = f"sqlite:///{tmp_path}/study.db"
    random = StudySettings(trials=2, startup_trials=10)  # every trial from the seeded RNG
    first = params_of(tune("conventional", tiny_set_file, storage=storage, settings=random).study)
    assert len(first) == 2
    again = tune("conventional", tiny_set_file, storage=storage, settings=random).study
    assert [t.number for t in again.trials] == [0, 1, 2, 3]
    assert params_of(again)[:2] == first
    # the resumed sampler is seeded afresh (SeedSequence of the trial count): no repeats
    assert all(p not in first for p in params_of(again)[2:])
    with pytest.raises(TuneError, match="objective"):
        tune(
            "conventional",
            tiny_set_file,
            storage=storage,
            settings=QUICK,
            objective="lateral_cm.max",
        )
    with pytest.raises(TuneError, match="seeds"):
        tune(
            "conventional",
            tiny_set_file,
            storage=storage,
            settings=StudySettings(trials=1, seeds=1),
        )


def test_the_sampler_is_deterministic_given_its_seed(tiny_set_file, tmp_path):
    settings = StudySettings(trials=3, startup_trials=1, default_trial=False)
    a = tune(
        "conventional", tiny_set_file, storage=f"sqlite:///{tmp_path}/a.db", settings=settings
    ).study
    b = tune(
        "conventional", tiny_set_file, storage=f"sqlite:///{tmp_path}/b.db", settings=settings
    ).study
    assert params_of(a) == params_of(b)  # trial 0 random, trials 1-2 from TPE
    assert [t.value for t in a.trials] == [t.value for t in b.trials]
    c = tune(
        "conventional",
        tiny_set_file,
        storage=f"sqlite:///{tmp_path}/c.db",
        settings=StudySettings(trials=1, seed=1, default_trial=False),
    ).study
    assert params_of(c)[0] != params_of(a)[0]


def test_a_preset_runs_and_validation_reproduces_its_trial(tiny_set_file, tmp_path):
    result = tune(
        "conventional",
        tiny_set_file,
        out_dir=tmp_path,
        settings=StudySettings(trials=2, startup_trials=1),
    )
    study, preset = result.study, tmp_path / "preset.yaml"
    choice = load_preset(preset)
    assert choice == result.best_choice
    # the preset is a controller trackmpc.run accepts, and its controller block scenario
    # overrides that give the same run
    sset = load_set(tiny_set_file)
    entry = sset.entries[0]
    seed = sset.entry_seeds(entry)[0]
    direct = trackmpc.scenario.run.run(entry.source, controller=choice, seed=seed, duration_s=1.0)
    merged = trackmpc.scenario.run.run(
        entry.source, seed=seed, duration_s=1.0, overrides=preset_overrides(preset)
    )
    assert direct.controller_name == merged.controller_name == "conventional"
    assert direct.metrics.lateral_cm.mean == merged.metrics.lateral_cm.mean
    # evaluating the preset on the set it was tuned on gives the best trial's objective
    check = validate(choice, sset)
    assert check.value == pytest.approx(study.best_value, rel=1e-12)
    assert check.entry_scores == pytest.approx(
        study.best_trial.user_attrs["entry_scores"], rel=1e-12
    )


def test_a_study_of_a_preset_file_starts_from_it_and_keeps_what_it_does_not_search(
    tiny_set_file, tmp_path
):
    """`trackmpc tune PRESET.yaml`: the preset's controller, the default space centred on the
    preset's values, the first trial the preset itself, and the preset's parameters that no
    dimension searches fixed at their values."""
    first = tmp_path / "first"
    tune("kanayama", tiny_set_file, out_dir=first, settings=QUICK)
    preset = load_preset(first / "preset.yaml")
    source = tmp_path / "start.yaml"
    doc = yaml.safe_load((first / "preset.yaml").read_text())
    # one setting the default space does not search: kept as the preset has it
    doc["controller"]["params"]["dead_reckoning_limit_s"] = 2.5
    source.write_text(yaml.safe_dump(doc))
    assert main(
        ["tune", str(source), "--set", str(tiny_set_file), "--trials", "1", "--seeds", "1",
         "--duration", "1", "--out", str(tmp_path / "second"), "--quiet"]
    ) == 0  # fmt: skip
    study = optuna.load_study(
        study_name=f"kanayama@{load_set(tiny_set_file).name}",
        storage=f"sqlite:///{tmp_path / 'second' / 'study.db'}",
    )
    (trial,) = study.trials
    params = trial.user_attrs["params"]
    assert params["dead_reckoning_limit_s"] == 2.5
    for key, value in preset.params.items():
        same = (
            params[key] == value
            if isinstance(value, str | bool)
            else math.isclose(params[key], value, rel_tol=1e-12)
        )
        assert same, key


def test_a_test_set_is_never_tuned_on(tmp_path):
    with pytest.raises(TuneError, match="role 'test'"):
        tune("conventional", "test", storage=f"sqlite:///{tmp_path}/x.db", settings=QUICK)


def test_stopping_a_batch_after_an_entry_cancels_the_rest(tiny_set_file):
    sset = load_set(tiny_set_file)
    batch = set_batch(sset, "conventional", seeds=2)
    done, seen = [], []

    class Stop(Exception):
        pass

    def entry_done(index, entry, rows):
        seen.append((index, entry.name, [r["seed_index"] for r in rows]))
        raise Stop

    with pytest.raises(Stop):
        run_batch(batch, entry_done=entry_done, run_done=lambda d, t: done.append((d, t)))
    assert seen == [(0, "slalom", [0, 1])]
    assert done == [(1, 4), (2, 4)]  # the second entry's runs never started
    rows = run_batch(batch)
    assert [len(r) for r in rows] == [2, 2]
    assert all(r["status"] == "ok" and math.isfinite(r["lateral_cm_mean"]) for e in rows for r in e)
