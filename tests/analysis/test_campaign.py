"""Monte-Carlo campaigns: expansion and seeding, backends, failures, resume, statistics, report."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from trackmpc.analysis import campaign as cmp
from trackmpc.analysis.campaign import TIMING_COLUMNS, CampaignError, executors
from trackmpc.analysis.campaign.expansion import _group_words
from trackmpc.analysis.campaign.store import _normalise
from trackmpc.errors import OutputExistsError
from trackmpc.plots.campaign import campaign_distribution_png

#: A tiny campaign: 2 payloads x 2 seeds x 2 variants of 6 s runs = 8 runs.
TINY = {
    "name": "tiny",
    "description": "test campaign",
    "scenarios": ["field-50kg"],
    "grid": {"payload.mass_kg": [0, 50]},
    "variants": ["conventional", "improved"],
    "seeds": {"count": 2, "base": 7},
    "duration_s": 6,
    # a step that overruns its deadline on a loaded machine takes the fallback and changes the
    # run; the equality tests below compare the deterministic part
    "overrides": {"controller": {"deadline_s": 5.0}},
}


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    """The table without its wall-clock columns (those differ between repetitions)."""
    return df.drop(columns=list(TIMING_COLUMNS)).reset_index(drop=True)


@pytest.fixture(scope="module")
def tiny_spec():
    return cmp.load_campaign(TINY)


@pytest.fixture(scope="module")
def reference_run(tiny_spec, tmp_path_factory):
    """The tiny campaign run in-process (workers=1): the reference table."""
    out = tmp_path_factory.mktemp("campaign") / "ref"
    seen = []
    df = cmp.run_campaign(tiny_spec, out, progress=lambda done, total: seen.append((done, total)))
    return out, df, seen


# -- spec and expansion --------------------------------------------------------------------
def test_builtin_campaigns_load():
    names = cmp.builtin_campaigns()
    assert {"paper-question", "smoke"} <= set(names)
    paper = cmp.load_campaign("paper-question")
    assert paper.grid == {
        "payload.mass_kg": [0, 50, 100],
        "plant.soil": ["compacted_orchard", "lete_sand"],
    }
    assert set(paper.variants) == {
        "conventional",
        "improved",
        "improved-paper-lm",
        "improved-plus",
        "feedforward-only",
        "adaptive",
    }
    assert paper.overrides == {"plant": {"kernel": "compiled"}}
    assert paper.seeds.count == 20 and paper.n_runs == 3 * 2 * 6 * 20 == len(cmp.expand(paper))
    smoke = cmp.load_campaign("smoke")
    assert smoke.n_runs == 8 and smoke.duration_s == 8


def test_expansion_order_ids_and_overrides(tiny_spec):
    tasks = cmp.expand(tiny_spec)
    assert len(tasks) == tiny_spec.n_runs == 8
    assert [t.index for t in tasks] == list(range(8))
    assert len({t.run_id for t in tasks}) == 8
    # scenario x grid point x seed x variant, variant innermost
    assert [(dict(t.grid)["payload.mass_kg"], t.seed_index, t.variant) for t in tasks[:4]] == [
        (0, 0, "conventional"),
        (0, 0, "improved"),
        (0, 1, "conventional"),
        (0, 1, "improved"),
    ]
    t = tasks[5]
    assert t.overrides == {
        "duration_s": 6.0,
        "payload": {"mass_kg": 50},
        "controller": {"deadline_s": 5.0, "variant": "improved"},
        "seed": t.seed,
    }
    # the expansion is a pure function of the spec
    again = cmp.expand(cmp.load_campaign(TINY))
    assert [(a.run_id, a.seed) for a in tasks] == [(b.run_id, b.seed) for b in again]


def test_seeds_are_paired_across_variants_and_spawned(tiny_spec):
    tasks = cmp.expand(tiny_spec)
    by_key = {}
    for t in tasks:
        by_key.setdefault((dict(t.grid)["payload.mass_kg"], t.seed_index), set()).add(t.seed)
    assert all(len(s) == 1 for s in by_key.values())  # same noise for every variant
    assert len({next(iter(s)) for s in by_key.values()}) == 4  # distinct across seeds and points
    # the documented derivation: the i-th child of SeedSequence(base, spawn_key=words).spawn(n)
    w0, w1 = _group_words("field-50kg", {"payload.mass_kg": 50})
    children = np.random.SeedSequence(7, spawn_key=(w0, w1)).spawn(2)
    expected = int(children[1].generate_state(1, np.uint64)[0]) & (2**63 - 1)
    assert cmp.derive_seed(7, "field-50kg", {"payload.mass_kg": 50}, 1) == expected
    assert [
        t.seed for t in tasks if dict(t.grid)["payload.mass_kg"] == 50 and t.seed_index == 1
    ] == [expected, expected]


def test_run_ids_do_not_depend_on_other_runs():
    base = {
        (t.variant, dict(t.grid)["payload.mass_kg"], t.seed_index): (t.run_id, t.seed)
        for t in cmp.expand(cmp.load_campaign(TINY))
    }
    bigger = dict(
        TINY,
        variants=["improved-plus", "improved", "conventional"],
        grid={"payload.mass_kg": [100, 50, 0.0]},
        seeds={"count": 3, "base": 7},
    )
    other = {
        (t.variant, dict(t.grid)["payload.mass_kg"], t.seed_index): (t.run_id, t.seed)
        for t in cmp.expand(cmp.load_campaign(bigger))
    }
    for key, value in base.items():
        assert other[key] == value  # 0 and 0.0 are the same grid value
    # another seed base gives other seeds and run ids
    moved = cmp.expand(cmp.load_campaign(dict(TINY, seeds={"count": 2, "base": 8})))
    assert not {t.seed for t in moved} & {s for _, s in base.values()}


@pytest.mark.parametrize(
    "change, words",
    [
        ({"colour": "red"}, ["colour", "unknown field", "scenarios"]),
        ({"variants": ["conventional", "turbo"]}, ["variants", "'turbo'", "improved-plus"]),
        ({"seeds": 0}, ["seeds.count", "greater than or equal to 1"]),
        ({"seeds": {"count": 2, "bas": 1}}, ["seeds.bas", "unknown field", "base"]),
        (
            {"grid": {"terrain.parts.1.amplitude_m": [0.01, 0.02]}},
            ["grid", "terrain.parts.1.amplitude_m", "mappings only", "replaced wholesale"],
        ),
        (
            {"grid": {"payload.mas_kg": [1]}},
            ["grid", "'mas_kg' is not a field of 'payload'", "mass_kg"],
        ),
        ({"grid": {"plant.patches.x_min_m": [1]}}, ["grid", "'plant.patches' is a list"]),
        ({"grid": {"seed": [1, 2]}}, ["grid", "'seed'", "seeds"]),
        ({"grid": {"controller.variant": ["improved"]}}, ["grid", "variants"]),
        ({"grid": {"payload.mass_kg": []}}, ["grid", "no values"]),
        ({"grid": {"payload.mass_kg": [50, 50.0]}}, ["grid", "more than once"]),
        ({"grid": {"payload.mass_kg": 50}}, ["grid.payload.mass_kg", "list"]),
        ({"grid": {"payload": [{"mass_kg": 1}], "payload.mass_kg": [2]}}, ["overlap"]),
        ({"overrides": {"controller": {"variant": "improved"}}}, ["overrides", "variants"]),
        ({"overrides": {"sensors": {"noize": True}}}, ["overrides", "'noize'", "position_sigma_m"]),
        ({"overrides": {"duration_s": 3}}, ["overrides", "top-level 'duration_s'"]),
        ({"baseline": "improved-plus"}, ["baseline", "not one of the variants"]),
        ({"duration_s": -1}, ["duration_s", "greater than 0"]),
        ({"scenarios": []}, ["scenarios", "at least 1"]),
    ],
)
def test_spec_validation_errors_name_the_field(change, words):
    with pytest.raises(CampaignError) as info:
        cmp.load_campaign(dict(TINY, **change))
    message = str(info.value)
    assert message.startswith("campaign 'tiny'")
    for word in words:
        assert word in message, message


def test_load_campaign_sources(tmp_path):
    with pytest.raises(CampaignError, match="not a built-in .*paper-question"):
        cmp.load_campaign("no-such-campaign")
    with pytest.raises(CampaignError, match="does not exist"):
        cmp.load_campaign(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nscenarios: [a\n")
    with pytest.raises(CampaignError, match="not valid YAML at line"):
        cmp.load_campaign(bad)
    # a relative scenario path is resolved against the campaign file's folder ...
    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "mine.yaml").write_text("name: mine\nextends: field-50kg\n")
    good = tmp_path / "c.yaml"
    good.write_text("name: c\nscenarios: [sc/mine.yaml]\nvariants: [improved]\nseeds: 1\n")
    task = cmp.expand(cmp.load_campaign(good))[0]
    assert task.scenario == "sc/mine.yaml"  # ... but the table and run_id use it as written
    assert task.scenario_source == str(tmp_path / "sc" / "mine.yaml")


# -- running -------------------------------------------------------------------------------
def test_in_process_run_table(reference_run, tiny_spec):
    out, df, seen = reference_run
    tasks = cmp.expand(tiny_spec)
    assert list(df["run_id"]) == [t.run_id for t in tasks]
    assert list(df["run_index"]) == list(range(8))
    assert (df["status"] == "ok").all() and df["error"].isna().all()
    assert list(df.columns[:4]) == ["run_index", "run_id", "scenario", "payload.mass_kg"]
    for col in (
        "variant",
        "seed_index",
        "seed",
        "wall_s",
        "tracking_cm_mean",
        "lateral_cm_max",
        "solve_ms_p99",
        "deadline_misses",
        "steps",
        "end_reason",
    ):
        assert col in df.columns
    assert (df["steps"] == 60).all() and (df["end_reason"] == "completed").all()
    assert (df["constraint_violations"] == 0).all()
    assert seen[0] == (0, 8) and seen[-1] == (8, 8) and len(seen) == 9
    # one part file per run, and the consolidated table is what is stored
    assert sorted(p.stem for p in (out / "runs").glob("*.parquet")) == sorted(df["run_id"])
    pd.testing.assert_frame_equal(df, pd.read_parquet(out / "results.parquet"))
    # the same run outside the campaign gives the same metrics (oracle: simulate + metrics)
    from trackmpc.scenario.run import run
    from trackmpc.scenario.spec import build, load_scenario
    from trackmpc.sim.metrics import compute_metrics

    row = df.iloc[5]
    sc = load_scenario("field-50kg", {"payload": {"mass_kg": 50}, **TINY["overrides"]})
    log = run(sc, controller="improved", seed=int(row["seed"]), duration_s=6).log
    m = compute_metrics(log, build(sc).reference).to_dict()
    assert row["tracking_cm_mean"] == m["tracking_cm"]["mean"]
    assert row["lateral_cm_max"] == m["lateral_cm"]["max"]
    assert row["heading_rad_rms"] == m["heading_rad"]["rms"]


def test_two_local_workers_give_the_same_table(reference_run, tiny_spec, tmp_path):
    _, ref, _ = reference_run
    df = cmp.run_campaign(tiny_spec, tmp_path / "w2", workers=2)
    pd.testing.assert_frame_equal(_comparable(df), _comparable(ref))


def test_dask_in_process_cluster_gives_the_same_table(reference_run, tiny_spec, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, ref, _ = reference_run
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        df = cmp.run_campaign(tiny_spec, tmp_path / "dask", backend="dask", scheduler=client)
    pd.testing.assert_frame_equal(_comparable(df), _comparable(ref))


def test_failed_runs_are_rows_and_the_rest_completes(tmp_path):
    spec = cmp.load_campaign(
        dict(
            TINY,
            scenarios=["field-50kg", "no/such/scenario.yaml"],
            grid={"payload.mass_kg": [-5, 0]},
            variants=["conventional"],
            seeds=1,
        )
    )
    df = cmp.run_campaign(spec, tmp_path / "out")
    assert len(df) == 4
    status = dict(zip(zip(df["scenario"], df["payload.mass_kg"]), df["status"]))
    assert status == {
        ("field-50kg", -5): "failed",
        ("field-50kg", 0): "ok",
        ("no/such/scenario.yaml", -5): "failed",
        ("no/such/scenario.yaml", 0): "failed",
    }
    errors = df.set_index(["scenario", "payload.mass_kg"])["error"]
    assert "ScenarioError" in errors[("field-50kg", -5)]
    assert "payload.mass_kg" in errors[("field-50kg", -5)]
    assert "does not exist" in errors[("no/such/scenario.yaml", 0)]
    failed = df[df["status"] == "failed"]
    assert failed["tracking_cm_mean"].isna().all() and failed["steps"].isna().all()
    ok = df[df["status"] == "ok"]
    assert ok["error"].isna().all() and ok["tracking_cm_mean"].notna().all()
    # failures show in the report
    report = cmp.campaign_report(tmp_path / "out").read_text()
    assert "## Failed runs" in report and "does not exist" in report


def test_keyboard_interrupt_keeps_finished_runs_and_resume_skips_them(
    reference_run, tiny_spec, tmp_path, monkeypatch
):
    _, ref, _ = reference_run
    out = tmp_path / "out"
    real = cmp.run_task
    calls: list[str] = []

    def interrupted(task):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(task.run_id)
        return real(task)

    monkeypatch.setattr(executors, "run_task", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cmp.run_campaign(tiny_spec, out)
    kept = pd.read_parquet(out / "results.parquet")  # consolidated on the interruption
    assert list(kept["run_id"]) == calls
    assert sorted(p.stem for p in (out / "runs").glob("*.parquet")) == sorted(calls)

    resumed: list[str] = []

    def counting(task):
        resumed.append(task.run_id)
        return real(task)

    monkeypatch.setattr(executors, "run_task", counting)
    progress = []
    df = cmp.run_campaign(
        tiny_spec, out, resume=True, progress=lambda done, total: progress.append(done)
    )
    assert sorted(resumed) == sorted(set(ref["run_id"]) - set(calls))
    assert progress[0] == 3 and progress[-1] == 8
    pd.testing.assert_frame_equal(_comparable(df), _comparable(ref))

    # resuming a complete campaign runs nothing; a lost results.parquet is rebuilt from the
    # part files, and lost part files are restored from results.parquet
    resumed.clear()
    (out / "results.parquet").unlink()
    for path in list((out / "runs").glob("*.parquet"))[:3]:
        path.unlink()
    df2 = cmp.run_campaign(tiny_spec, out, resume=True)
    assert len(resumed) == 3
    pd.testing.assert_frame_equal(_comparable(df2), _comparable(ref))
    resumed.clear()
    for path in (out / "runs").glob("*.parquet"):
        path.unlink()
    df3 = cmp.run_campaign(tiny_spec, out, resume=True)
    assert resumed == []
    pd.testing.assert_frame_equal(_comparable(df3), _comparable(ref))


def test_interrupt_with_worker_processes(reference_run, tiny_spec, tmp_path):
    """Ctrl-C in the parent (here: from the progress callback) with a process pool."""
    _, ref, _ = reference_run
    out = tmp_path / "out"

    def stop_after_two(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cmp.run_campaign(tiny_spec, out, workers=2, progress=stop_after_two)
    kept = pd.read_parquet(out / "results.parquet")
    assert len(kept) == 2 == len(list((out / "runs").glob("*.parquet")))
    df = cmp.run_campaign(tiny_spec, out, resume=True)
    pd.testing.assert_frame_equal(_comparable(df), _comparable(ref))


def test_refuses_to_overwrite_and_never_touches_a_users_files(tiny_spec, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    one = cmp.load_campaign(
        dict(TINY, grid={"payload.mass_kg": [0]}, variants=["conventional"], seeds=1)
    )
    # a folder holding only other files does not hold campaign results: it is used as it is
    cmp.run_campaign(one, out)
    assert (out / "notes.txt").read_text() == "mine"
    with pytest.raises(
        OutputExistsError, match="already holds results written by trackmpc .*--resume or --overw"
    ):
        cmp.run_campaign(tiny_spec, out)
    with pytest.raises(CampaignError, match="contradict"):
        cmp.run_campaign(tiny_spec, out, resume=True, overwrite=True)
    # the user's own report, table, figure and a stray run file, beside the campaign's
    mine = {
        "report.md": "my report",
        "summary.csv": "my,table",
        "figures/my-plot.png": "my figure",
        "runs/0123456789abcdef.parquet": "not a run of trackmpc",
    }
    for rel, text in mine.items():
        (out / rel).parent.mkdir(exist_ok=True)
        (out / rel).write_text(text)

    def untouched():
        return all((out / rel).read_text() == text for rel, text in mine.items())

    df = cmp.run_campaign(one, out, overwrite=True)
    assert len(df) == 1 and untouched() and (out / "notes.txt").read_text() == "mine"
    # the report would replace the user's report.md: refused before any statistics, no file
    # of the report written
    with pytest.raises(OutputExistsError, match="summary.csv exists and trackmpc did not write"):
        cmp.campaign_report(out, figure=campaign_distribution_png)
    assert untouched() and not list((out / "figures").glob("00-*.png"))
    for rel in ("report.md", "summary.csv"):  # the user moves their two files aside
        (out / rel).rename(out / f"{rel}.mine")
        mine[f"{rel}.mine"] = mine.pop(rel)
    report = cmp.campaign_report(out, figure=campaign_distribution_png)
    assert report.read_text().startswith("# Campaign") and untouched()
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert "my-plot.png" in figures and len(figures) > 1
    assert (
        cmp.campaign_report(out, figure=campaign_distribution_png) == report
    )  # its own report is replaced by the next one
    # overwrite removes exactly what trackmpc wrote: the report's files too, none of the user's
    cmp.run_campaign(one, out, overwrite=True)
    assert not report.exists() and (out / "figures" / "my-plot.png").read_text() == "my figure"
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["my-plot.png"]
    assert untouched()
    # resuming a folder of another campaign is refused
    with pytest.raises(CampaignError, match="holds campaign 'tiny', not 'other'"):
        cmp.run_campaign(dict(TINY, name="other"), out, resume=True)
    with pytest.raises(CampaignError, match="backend 'spark'"):
        cmp.run_campaign(one, tmp_path / "x", backend="spark")
    with pytest.raises(CampaignError, match="workers"):
        cmp.run_campaign(one, tmp_path / "x", workers=0)


def test_a_users_campaign_json_is_refused_before_any_run(tiny_spec, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "campaign.json").write_text('{"mine": true}')
    with pytest.raises(OutputExistsError, match="campaign.json exists and trackmpc did not"):
        cmp.run_campaign(tiny_spec, out)
    assert (out / "campaign.json").read_text() == '{"mine": true}'
    assert not (out / "runs").exists() and not (out / "results.parquet").exists()  # no run


# -- statistics ----------------------------------------------------------------------------
def _synthetic(values_a, values_b, point="p"):
    rows = []
    for variant, values in (("base", values_a), ("new", values_b)):
        for i, v in enumerate(values):
            rows.append(
                {
                    "run_index": len(rows),
                    "run_id": f"{variant}{i}{point}",
                    "scenario": "s",
                    "payload.mass_kg": point,
                    "variant": variant,
                    "seed_index": i,
                    "seed": 100 + i,
                    "status": "ok",
                    "error": None,
                    "tracking_cm_mean": v,
                }
            )
    return pd.DataFrame(rows)


def test_summarise_against_hand_checked_values():
    a = np.array([1.0, 1.2, 0.9, 1.4, 1.1, 1.3, 1.0, 1.25])
    b = a - np.array([0.10, 0.25, 0.05, 0.40, 0.15, 0.30, 0.20, 0.35])  # all better, distinct
    df = _synthetic(a, b).sample(frac=1.0, random_state=3)  # row order must not matter
    s = cmp.summarise(df, baseline="base", indicators=["tracking_cm_mean"], n_boot=4000, seed=1)
    assert list(s["variant"]) == ["base", "new"] or set(s["variant"]) == {"base", "new"}
    base = s[s["variant"] == "base"].iloc[0]
    new = s[s["variant"] == "new"].iloc[0]
    assert base["n"] == 8 and base["mean"] == pytest.approx(a.mean())
    assert base["std"] == pytest.approx(a.std(ddof=1))
    assert base["note"] == "baseline" and np.isnan(base["p_value"])
    for row, x in ((base, a), (new, b)):
        assert row["ci_low"] < row["mean"] < row["ci_high"]
        ref = stats.bootstrap(
            (x,),
            np.mean,
            n_resamples=4000,
            method="percentile",
            confidence_level=0.95,
            random_state=0,
        ).confidence_interval
        se = x.std(ddof=1) / np.sqrt(x.size)
        assert row["ci_low"] == pytest.approx(ref.low, abs=0.25 * se)
        assert row["ci_high"] == pytest.approx(ref.high, abs=0.25 * se)
    d = b - a  # hand-computed paired differences
    assert new["n_pairs"] == 8
    assert new["diff_mean"] == pytest.approx(d.mean()) == pytest.approx(-0.225)
    assert new["diff_pct"] == pytest.approx(100 * -0.225 / a.mean())
    assert new["diff_ci_low"] < -0.225 < new["diff_ci_high"] < 0
    # all 8 differences negative and distinct: exact two-sided p = 2 / 2^8
    assert new["p_value"] == pytest.approx(2 / 2**8)
    assert new["p_value"] == pytest.approx(stats.wilcoxon(b, a).pvalue)
    # deterministic, seeded
    again = cmp.summarise(
        df.iloc[::-1], baseline="base", indicators=["tracking_cm_mean"], n_boot=4000, seed=1
    )
    assert (
        again.set_index("variant")["ci_low"].to_dict() == s.set_index("variant")["ci_low"].to_dict()
    )
    other = cmp.summarise(df, baseline="base", indicators=["tracking_cm_mean"], n_boot=4000, seed=2)
    assert other.set_index("variant")["ci_low"]["new"] != new["ci_low"]


def test_summarise_mixed_signs_pairing_and_edge_cases():
    a = np.array([2.0, 2.5, 1.8, 2.2, 2.9, 2.4, 2.1, 2.6, 2.3])
    b = a + np.array([0.3, -0.1, 0.2, 0.45, -0.25, 0.05, 0.15, -0.35, 0.0])
    df = _synthetic(a, b)
    df.loc[(df["variant"] == "base") & (df["seed_index"] == 4), "status"] = "failed"
    s = cmp.summarise(df, baseline="base", indicators=["tracking_cm_mean"])
    new = s[s["variant"] == "new"].iloc[0]
    keep = np.arange(9) != 4  # the failed baseline run has no pair
    d = (b - a)[keep]
    assert new["n"] == 9 and new["n_pairs"] == 8
    assert s[s["variant"] == "base"].iloc[0]["n_failed"] == 1
    assert new["diff_mean"] == pytest.approx(d.mean())
    assert new["p_value"] == pytest.approx(stats.wilcoxon(d).pvalue)
    assert "1 zero differences dropped" in new["note"] and "without a baseline pair" in new["note"]
    # fewer than 6 pairs: no test
    few = cmp.summarise(_synthetic(a[:5], b[:5]), baseline="base", indicators=["tracking_cm_mean"])
    row = few[few["variant"] == "new"].iloc[0]
    assert np.isnan(row["p_value"]) and "n < 6" in row["note"]
    assert row["diff_mean"] == pytest.approx((b[:5] - a[:5]).mean())
    # identical variants: all differences zero
    same = cmp.summarise(_synthetic(a, a), baseline="base", indicators=["tracking_cm_mean"])
    row = same[same["variant"] == "new"].iloc[0]
    assert np.isnan(row["p_value"]) and "all paired differences are zero" in row["note"]
    assert row["diff_mean"] == 0.0
    # a single run: mean, no interval
    one = cmp.summarise(_synthetic(a[:1], b[:1]), baseline="base", indicators=["tracking_cm_mean"])
    assert one["mean"].notna().all() and one["ci_low"].isna().all()
    # groups: one row per (scenario, grid point, variant, indicator)
    two = pd.concat([_synthetic(a, b, "p"), _synthetic(a, b + 1, "q")], ignore_index=True)
    two["run_index"] = range(len(two))
    s2 = cmp.summarise(two, baseline="base", indicators=["tracking_cm_mean"])
    assert len(s2) == 4
    assert s2.set_index(["payload.mass_kg", "variant"]).loc[
        ("q", "new"), "diff_mean"
    ] == pytest.approx((b + 1 - a).mean())
    with pytest.raises(CampaignError, match="baseline 'conventional' is not a variant"):
        cmp.summarise(two, indicators=["tracking_cm_mean"])
    with pytest.raises(CampaignError, match="indicator"):
        cmp.summarise(two, baseline="base", indicators=["nope"])


# -- report --------------------------------------------------------------------------------
def test_report(reference_run):
    out, _, _ = reference_run
    path = cmp.campaign_report(out, n_boot=500, figure=campaign_distribution_png)
    assert path == out / "report.md"
    text = path.read_text()
    assert text.startswith("# Campaign `tiny`")
    assert "### `tracking_cm_mean`" in text and "### `lateral_cm_max`" in text
    assert "| field-50kg | 50 | improved | 2 |" in text
    assert "baseline `conventional`" in text
    figures = [
        line.split("](")[1].rstrip(")") for line in text.splitlines() if line.startswith("![")
    ]
    assert len(figures) == 3
    for rel in figures:
        assert (out / rel).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 2 * 2 * len(cmp.DEFAULT_INDICATORS)
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["name"] == "tiny" and meta["grid_columns"] == ["payload.mass_kg"]
    # the run time is the campaign's measured wall time (one session, all 8 runs), and the
    # summed run and CPU times of the table, in seconds for a short campaign (not "0.0 min")
    (session,) = meta["sessions"]
    assert session["runs"] == 8 and session["wall_s"] > 0
    df = pd.read_parquet(out / "results.parquet")
    line = next(x for x in text.splitlines() if x.startswith("- runs: 8 of 8"))
    assert f"wall time {session['wall_s']:.1f} s;" in line
    assert f"run time summed over the runs {df['wall_s'].sum():.1f} s" in line
    assert f"(CPU {df['cpu_s'].sum():.1f} s)" in line


def test_report_two_grid_keys_from_a_results_table(tmp_path):
    """Report and figures from a results table alone (no campaign.json), two grid keys."""
    rng = np.random.default_rng(0)
    rows = []
    for mass in (0, 100):
        for soil in ("compacted_orchard", "heavy_clay"):
            for i in range(6):
                for variant in ("conventional", "improved"):
                    rows.append(
                        {
                            "run_index": len(rows),
                            "run_id": f"r{len(rows)}",
                            "scenario": "my/field.yaml",
                            "payload.mass_kg": mass,
                            "plant.soil": soil,
                            "variant": variant,
                            "seed_index": i,
                            "seed": i,
                            "status": "ok",
                            "wall_s": 1.0,
                            "tracking_cm_mean": rng.uniform(0.1, 1.0),
                            "lateral_cm_max": rng.uniform(0.5, 3.0),
                            "heading_rad_mean": rng.uniform(0.0, 0.02),
                            "deadline_misses": 0,
                            "steps": 80,
                            "end_reason": "completed",
                        }
                    )
    rows[2].update(status="failed", error="ScenarioError: boom", tracking_cm_mean=None)
    df = _normalise(
        pd.DataFrame(rows),
        ["payload.mass_kg", "plant.soil"],
        {"payload.mass_kg": "int64", "plant.soil": "str"},
    )
    df.to_parquet(tmp_path / "results.parquet", index=False)
    text = cmp.campaign_report(
        tmp_path, indicators=["tracking_cm_mean"], n_boot=200, figure=campaign_distribution_png
    ).read_text()
    assert "| my/field.yaml | 100 | heavy_clay | improved | 6 |" in text
    assert "ScenarioError: boom" in text and "(47 ok, 1 failed)" in text
    pngs = sorted((tmp_path / "figures").glob("*.png"))
    assert [p.name for p in pngs] == [
        "00-field-heading_rad_mean.png",
        "00-field-lateral_cm_max.png",
        "00-field-tracking_cm_mean.png",
    ]
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert len(summary) == 2 * 2 * 2
    row = summary[
        (summary["payload.mass_kg"] == 0)
        & (summary["plant.soil"] == "compacted_orchard")
        & (summary["variant"] == "improved")
    ].iloc[0]
    assert row["n_pairs"] == 5 and "1 runs without a baseline pair" in row["note"]


def test_plausibility_warnings_are_a_column_and_a_report_section(reference_run, tmp_path):
    out, df, _ = reference_run
    assert "warnings" in df.columns and df["warnings"].isna().all()  # plausible runs
    flagged = tmp_path / "flagged"
    flagged.mkdir()
    (flagged / "campaign.json").write_bytes((out / "campaign.json").read_bytes())
    changed = df.copy()
    changed.loc[0, "warnings"] = "left track speed 0.60 m/s (1-s mean) from its command"
    changed.to_parquet(flagged / "results.parquet", index=False)
    text = cmp.campaign_report(flagged, n_boot=100).read_text()
    assert "## Runs with plausibility warnings" in text
    assert f"| {df.loc[0, 'run_id']} |" in text and "left track speed 0.60 m/s" in text
