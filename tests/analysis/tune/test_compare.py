"""Several controllers on a set with paired statistics (trackmpc.analysis.tune.compare)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy.stats import wilcoxon

from trackmpc.analysis.tune import compare_on_set, comparison_markdown, load_set, write_comparison
from trackmpc.control.registry import ControllerChoice
from trackmpc.errors import TuneError

#: One short entry with 6 seeds: enough pairs for a Wilcoxon test.
SIX = {
    "name": "six",
    "role": "test",
    "description": "one short entry, six seeds",
    "seeds": {"count": 6, "base": 11},
    "duration_s": 2.0,
    "entries": [
        {
            "scenario": "paper-sim",
            "label": "paper-2s",
            "overrides": {"controller": {"deadline_s": 5.0}},
        }
    ],
}


@pytest.fixture(scope="module")
def six_set(tmp_path_factory):
    path = tmp_path_factory.mktemp("sets") / "six.yaml"
    path.write_text(yaml.safe_dump(SIX, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def comparison(six_set):
    # the same controller twice, one with a deliberately poor heading weight
    poor = ControllerChoice(name="conventional", params={"q_weights": [50.0, 50.0, 0.01]})
    return compare_on_set(["conventional", poor], six_set, labels=["conventional", "poor"])


def test_every_controller_runs_every_seed_on_the_same_noise(comparison):
    runs = comparison.runs
    assert sorted(runs["variant"].unique()) == ["conventional", "poor"]
    seeds = {v: sorted(g["seed"]) for v, g in runs.groupby("variant")}
    assert seeds["conventional"] == seeds["poor"] and len(seeds["poor"]) == 6


def test_the_paired_statistics_match_scipy_on_the_runs(comparison):
    runs = comparison.runs
    a = runs[runs["variant"] == "conventional"].sort_values("seed_index")["lateral_cm_mean"]
    b = runs[runs["variant"] == "poor"].sort_values("seed_index")["lateral_cm_mean"]
    d = b.to_numpy() - a.to_numpy()
    row = comparison.summary_row("paper-2s", "poor", "lateral_cm_mean")
    assert row["diff_mean"] == pytest.approx(float(np.mean(d)))
    if np.any(d != 0):
        assert row["p_value"] == pytest.approx(float(wilcoxon(d).pvalue))
    assert row["mean"] == pytest.approx(float(b.mean()))
    # a win is exactly: lower mean and median, and p below alpha
    expect = bool(np.mean(d) > 0 and np.median(d) > 0 and row["p_value"] < comparison.alpha)
    assert comparison.wins("lateral_cm_mean", "paper-2s", "poor") is expect


def test_the_report_and_the_files(comparison, tmp_path):
    text = comparison_markdown(comparison)
    assert "## `lateral_cm_mean`" in text and "## Verdict" in text and "## Incidents" in text
    assert "conventional vs poor" in text
    paths = write_comparison(comparison, tmp_path)
    assert {p.name for p in paths.values()} == {
        "comparison.md",
        "summary.csv",
        "verdict.csv",
        "runs.csv",
    }
    verdict = pd.read_csv(paths["verdict"])
    assert list(verdict["entry"]) == ["paper-2s"] and bool(verdict["followable"][0])
    inc = comparison.incidents()
    assert list(inc["runs"]) == [6, 6]


def test_bad_input_names_what_is_wrong(six_set):
    with pytest.raises(TuneError, match="at least two"):
        compare_on_set(["conventional"], six_set)
    with pytest.raises(TuneError, match="unique label"):
        compare_on_set(["conventional", "improved"], six_set, labels=["a", "a"])
    with pytest.raises(TuneError, match="alpha"):
        compare_on_set(["conventional", "improved"], six_set, alpha=1.5)
    assert load_set(six_set).name == "six"


def test_the_cli_compares_names_and_preset_files(six_set, tmp_path):
    preset = tmp_path / "slow.yaml"
    preset.write_text(
        yaml.safe_dump(
            {
                "name": "slow-heading",
                "controller": {
                    "variant": "conventional",
                    "params": {"q_weights": [50.0, 50.0, 0.01]},
                },
            }
        )
    )
    out = tmp_path / "out"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "trackmpc.cli",
            "tune",
            "--compare",
            f"conventional,{preset}",
            "--set",
            str(six_set),
            "--seeds",
            "2",
            "--out",
            str(out),
            "--json",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["controllers"] == ["conventional", "slow-heading"]
    assert (out / "comparison.md").exists()
    n = {r["variant"]: r["n"] for r in doc["summary"] if r["indicator"] == "lateral_cm_mean"}
    assert n == {"conventional": 2, "slow-heading": 2}
    # 2 pairs: no test, and the note says why
    notes = [r["note"] for r in doc["summary"] if r["variant"] == "slow-heading"]
    assert all("too few" in str(n) or "zero" in str(n) for n in notes)
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "trackmpc.cli",
            "tune",
            "--compare",
            "conventional,no-such-controller",
            "--set",
            str(six_set),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode != 0 and "no-such-controller" in bad.stderr


def test_an_extended_comparison_reuses_the_matching_runs(six_set, comparison, monkeypatch):
    import trackmpc.analysis.tune.compare as compare_module

    ran: list[str] = []
    real = compare_module.run_batch

    def counting(batch, **kw):
        ran.append(batch.controller)
        return real(batch, **kw)

    monkeypatch.setattr(compare_module, "run_batch", counting)
    poor = ControllerChoice(name="conventional", params={"q_weights": [50.0, 50.0, 0.01]})
    again = compare_on_set(
        ["conventional", poor, "feedforward-only"],
        six_set,
        labels=["conventional", "poor", "ff"],
        seeds=2,
        reuse=comparison.runs,
    )
    # two of the six seeds: not the same runs, everything runs
    assert ran == ["conventional", "conventional", "feedforward-only"]
    ran.clear()
    extended = compare_on_set(
        ["conventional", poor, "feedforward-only"],
        six_set,
        labels=["conventional", "poor", "ff"],
        reuse=comparison.runs,
    )
    assert ran == ["feedforward-only"]  # the two earlier controllers' six runs are kept
    kept = extended.runs[extended.runs["variant"] == "poor"]["lateral_cm_mean"].to_numpy()
    before = comparison.runs[comparison.runs["variant"] == "poor"]["lateral_cm_mean"]
    np.testing.assert_array_equal(np.sort(kept), np.sort(before.to_numpy()))
    assert len(again.runs) == 6


def test_a_comparison_is_recomputed_from_its_runs(comparison):
    from trackmpc.analysis.tune import comparison_from_runs

    again = comparison_from_runs(
        comparison.runs, comparison.choices, comparison.labels, comparison.scenario_set
    )
    pd.testing.assert_frame_equal(again.summary, comparison.summary)
    with pytest.raises(TuneError, match="no controller"):
        comparison_from_runs(
            comparison.runs, comparison.choices, ["conventional", "other"], comparison.scenario_set
        )


def test_a_win_needs_mean_median_and_the_test(comparison):
    """Rebuild the rule from the runs: 'poor' (a tiny heading weight) against conventional."""
    runs = comparison.runs
    for ind in ("lateral_cm_mean", "heading_rad_mean"):
        a = runs[runs["variant"] == "conventional"].sort_values("seed_index")[ind].to_numpy()
        b = runs[runs["variant"] == "poor"].sort_values("seed_index")[ind].to_numpy()
        d = b - a
        expect = bool(
            np.mean(d) > 0
            and np.median(d) > 0
            and np.any(d != 0)
            and wilcoxon(d).pvalue < comparison.alpha
        )
        assert comparison.wins(ind, "paper-2s", "poor") is expect


def test_outcomes_are_mirrored_when_the_first_controller_changes(comparison):
    from trackmpc.analysis.tune import comparison_from_runs

    mirror = comparison_from_runs(
        comparison.runs, comparison.choices[::-1], comparison.labels[::-1], comparison.scenario_set
    )
    flip = {"better": "worse", "worse": "better", "tie": "tie"}
    for ind in ("lateral_cm_mean", "heading_rad_mean"):
        ours = comparison.outcome(ind, "paper-2s", "poor")
        assert mirror.outcome(ind, "paper-2s", "conventional") == flip[ours]
    assert "## At a glance" in comparison_markdown(comparison)


def test_the_glance_bolds_the_lowest_mean_of_each_row_whoever_has_it(comparison):
    from trackmpc.analysis.tune import comparison_from_runs

    mirror = comparison_from_runs(
        comparison.runs, comparison.choices[::-1], comparison.labels[::-1], comparison.scenario_set
    )
    firsts = set()
    for c in (comparison, mirror):  # the lowest mean is the first controller's in one of them
        text = comparison_markdown(c)
        glance = text[text.index("## At a glance") :]
        for ind, head in (
            ("lateral_cm_mean", "| lateral (cm) |"),
            ("heading_rad_mean", "| heading"),
        ):
            means = {label: c.indicator_mean("paper-2s", label, ind) for label in c.labels}
            best = min(means, key=means.get)
            firsts.add(best == c.labels[0])
            table = glance[glance.index(head) :]
            row = next(line for line in table.splitlines() if line.startswith("| paper-2s |"))
            cells = [cell.strip() for cell in row.strip("|").split("|")][1:]
            bold = [label for label, cell in zip(c.labels, cells, strict=True) if "**" in cell]
            assert bold == [best]
    assert firsts == {True, False}


def test_smallest_p_value_is_the_exact_tests_closed_form():
    from trackmpc.analysis.tune.comparison import smallest_p_value

    # all n differences of one sign: the exact two-sided signed-rank p is 2 / 2**n
    for n in (6, 7, 8, 12):
        assert smallest_p_value(n) == pytest.approx(2.0 / 2**n, rel=1e-12)
    assert np.isnan(smallest_p_value(5)) and np.isnan(smallest_p_value(0))


def test_a_verdict_says_why_it_is_not_a_win(comparison):
    from trackmpc.analysis.tune import comparison_from_runs

    # six seeds can never reach p < 0.01: the reason is the seeds, whatever the runs say
    assert comparison.why_not("paper-2s") == (
        "6 paired seeds cannot give p < 0.01 (at best 0.031); it takes >= 8"
    )
    loose = comparison_from_runs(
        comparison.runs,
        comparison.choices,
        comparison.labels,
        comparison.scenario_set,
        alpha=0.05,
    )
    reason = loose.why_not("paper-2s")
    for ind in ("lateral_cm_mean", "heading_rad_mean"):
        word = {"better": None, "tie": "ties", "worse": "loses to"}[
            loose.outcome(ind, "paper-2s", "poor")
        ]
        assert (word is None) is (f"{ind.split('_')[0]} {word} poor" not in reason)


def test_progress_counts_runs_and_each_finished_controller_is_handed_over(six_set):
    calls: list[tuple[int, int]] = []
    handed: list[tuple[str, int]] = []
    compare_on_set(
        ["conventional", "feedforward-only"],
        six_set,
        seeds=2,
        on_run=lambda done, total: calls.append((done, total)),
        on_controller=lambda label, runs: handed.append((label, len(runs))),
    )
    assert calls[0] == (0, 4) and calls[-1] == (4, 4)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls) and {t for _, t in calls} == {4}
    assert handed == [("conventional", 2), ("feedforward-only", 4)]


class InterruptingController:
    """A controller whose first step is a Ctrl-C: an interrupted comparison, in process."""

    name = "interrupting"

    def reset(self, last_command=None):
        pass

    def step(self, measurement):
        raise KeyboardInterrupt


def interrupting(context):
    return InterruptingController()


def test_an_interrupted_cli_comparison_keeps_what_finished_and_resumes(six_set, tmp_path, capsys):
    from trackmpc.cli import main

    out = tmp_path / "cmp"
    common = ["--set", str(six_set), "--seeds", "2", "--out", str(out), "--quiet"]
    argv = ["tune", "--compare", f"conventional,{__name__}:interrupting", *common]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "the runs of conventional are in" in err and "--resume runs only the others" in err
    first = pd.read_csv(out / "runs.csv")
    assert list(first["variant"]) == ["conventional", "conventional"]
    # without --resume or --overwrite the folder is refused; a user's file is never replaced
    assert main(["tune", "--compare", "conventional,feedforward-only", *common]) == 2
    assert "already holds results written by trackmpc" in capsys.readouterr().err
    assert main(["tune", "--compare", "conventional,feedforward-only", *common, "--resume"]) == 0
    capsys.readouterr()
    done = pd.read_csv(out / "runs.csv")
    assert list(done["variant"]) == ["conventional"] * 2 + ["feedforward-only"] * 2
    # the conventional runs were kept, not made again (their wall times are the first session's)
    kept = done[done["variant"] == "conventional"]["wall_s"].to_numpy()
    np.testing.assert_array_equal(kept, first["wall_s"].to_numpy())
    (out / "notes.md").write_text("mine")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "comparison.md").write_text("my comparison")
    argv = ["tune", "--compare", "conventional,feedforward-only", *common[:-3], "--out", str(mine)]
    assert main([*argv, "--quiet"]) == 2
    assert "comparison.md exists and trackmpc did not write it" in capsys.readouterr().err
    assert (mine / "comparison.md").read_text() == "my comparison"
    assert not (mine / "runs.csv").exists()  # refused before any run


def test_where_the_lateral_deviation_is_comes_from_the_runs_part_columns(comparison):
    """The part table's cells are the means of the runs' part columns (set here to known values),
    the row's lowest in bold; a part no run has is left out, and runs without part columns (made
    before they existed) give no section."""
    from trackmpc.analysis.tune import comparison_from_runs

    runs = comparison.runs.copy()
    poor = runs["variant"] == "poor"
    runs["turns_lateral_cm_mean"] = np.where(poor, 3.0, 1.0) + 0.1 * runs["seed_index"]
    runs["straights_lateral_cm_mean"] = np.where(poor, 0.5, 0.7)
    runs["rtk_float_lateral_cm_mean"] = np.nan  # no float fix in any run
    c = comparison_from_runs(runs, comparison.choices, comparison.labels, comparison.scenario_set)
    text = comparison_markdown(c)
    where = text[text.index("## Where the lateral deviation is") :]
    where = where[: where.index("## Verdict")]
    rows = {
        line.split("|")[2].strip(): [cell.strip() for cell in line.strip("|").split("|")][2:]
        for line in where.splitlines()
        if line.startswith("| paper-2s |")
    }
    assert set(rows) == {"turns", "straights"}
    assert rows["turns"][0] == "**1.25**" and rows["turns"][1].startswith("3.25 ")
    assert rows["straights"][0] == "0.70" and rows["straights"][1].startswith("**0.50**")
    assert c.run_mean("paper-2s", "conventional", "turns_lateral_cm_mean") == pytest.approx(1.25)
    bare = runs.drop(columns=[c for c in runs.columns if c.startswith(("turns_", "straights_"))])
    bare = bare.drop(columns=[c for c in bare.columns if c.startswith("rtk_float_")])
    old = comparison_from_runs(bare, comparison.choices, comparison.labels, c.scenario_set)
    assert "## Where the lateral deviation is" not in comparison_markdown(old)
    assert np.isnan(old.run_mean("paper-2s", "poor", "turns_lateral_cm_mean"))
