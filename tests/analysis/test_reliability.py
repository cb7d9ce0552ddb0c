"""The fault study (trackmpc.analysis.reliability) and a 5-minute long run of the controller.

Every fault case runs in the full closed loop (simulator sensors, actuators, kinematic plant of
``paper-sim``) for 20 s with the fault at 6 s, and must: keep every command finite and inside the
amplitude and increment limits (stops included), name the fault, stop when the case says so (and
only then) and recover when the fault clears.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fakeclock import FakeClock
from trackmpc.analysis.reliability import (
    FAULT_CASES,
    ControllerFault,
    FaultInjectingController,
    command_violations,
    fault_table_markdown,
    long_run,
    run_closed_loop,
    run_fault_study,
)
from trackmpc.interfaces import Status
from trackmpc.plots.fault_campaign import plot_fault_campaign
from trackmpc.plots.reliability import plot_fault_study
from trackmpc.scenario.run import controller_config, run
from trackmpc.scenario.spec import build, load_scenario

DURATION_S, FAULT_START_S = 20.0, 6.0


@pytest.fixture(scope="module")
def study():
    return {
        r.name: r
        for r in run_fault_study("paper-sim", duration_s=DURATION_S, fault_start_s=FAULT_START_S)
    }


def test_the_study_covers_every_fault_of_the_issue():
    kinds = {f.kind.value for c in FAULT_CASES.values() for f in c.sensor_faults}
    kinds |= {f.kind for c in FAULT_CASES.values() for f in c.controller_faults}
    assert kinds >= {
        "gnss_dropout",
        "position_outlier",
        "heading_flip",
        "imu_spike",
        "encoder_freeze",
        "timestamp_repeat",
        "timestamp_out_of_order",
        "timestamp_jump",
        "solver_failure",
        "estimator_divergence",
        "nonfinite_fields",
    }
    durations = (
        {f.duration_s for f in FAULT_CASES["gnss_dropout_1s"].sensor_faults}
        | {f.duration_s for f in FAULT_CASES["gnss_dropout_5s"].sensor_faults}
        | {f.duration_s for f in FAULT_CASES["gnss_dropout_permanent"].sensor_faults}
    )
    assert durations == {1.0, 5.0, math.inf}


@pytest.mark.parametrize("name", list(FAULT_CASES))
def test_fault_case_is_safe_names_the_fault_stops_and_recovers_as_specified(study, name):
    r = study[name]
    case = FAULT_CASES[name]
    assert r.violations == 0
    assert r.expected_faults_seen, r.faults_seen
    if case.expect_stop is not None:
        assert r.stopped == case.expect_stop, r.status_counts
    assert r.recovered == case.expect_recovery, r.status_counts
    assert r.passed
    assert r.max_cm < 5.0  # no excursion: the fault-free maximum is ~0.5 cm here
    last = r.log["status"][-1]
    if case.expect_recovery:
        assert last in ("ok", Status.SOLVER_SLOW_PLAN.value)  # (a late step is timing, not fault)
    else:
        assert last == "stopped"


def test_dead_reckoning_is_bounded_by_the_configured_limit(study):
    # 1 s default: 10 dead-reckoned steps (+1 for the rounding of 10 x 0.1 s), then a stop
    assert study["gnss_dropout_5s"].status_counts["dead_reckoning"] == 11
    assert study["gnss_dropout_5s_dr5s"].status_counts["dead_reckoning"] == 50
    assert not study["gnss_dropout_5s_dr5s"].stopped  # (only the start-up gate's 2 steps)
    permanent = study["gnss_dropout_permanent"].log
    t = permanent["t_s"]
    stopped = np.asarray(permanent["status"]) == Status.STOPPED.value
    assert stopped[t > FAULT_START_S + 2.0].all()  # DR 1 s + deceleration, then held at zero
    u = np.stack([permanent["cmd_v_sl_mps"], permanent["cmd_v_sr_mps"]], axis=1)
    assert np.all(u[t > FAULT_START_S + 2.0] == 0.0)


def test_a_heading_flip_is_bridged_not_adopted(study):
    r = study["heading_flip"]
    assert r.max_cm < 3.0  # adopting the flipped heading turned the vehicle around (1.5 m)
    assert "gnss_heading_outlier" in r.faults_seen and r.recovered


def test_a_diverging_estimator_never_reaches_the_model(study):
    log = study["estimator_divergence"].log
    k = np.stack([log[f"k{i}"] for i in range(1, 7)], axis=1)
    assert np.all(np.isfinite(k)) and np.max(np.abs(k)) <= 2.0


def test_table_and_figure(study, tmp_path):
    results = list(study.values())
    table = fault_table_markdown(results)
    assert table.count("\n") == len(results) + 3
    for r in results:
        assert f"| {r.name} | {r.mean_cm:.2f} | {r.max_cm:.2f} |" in table
    path = plot_fault_study(results, tmp_path / "faults")
    assert path.suffix == ".png" and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["faults.png"]  # atomic: no temp file left


def test_closed_loop_helper_reproduces_the_simulator():
    sc = load_scenario("paper-sim", {"duration_s": 4.0})
    ours = run_closed_loop(build(sc))
    theirs = run(sc).log
    for column in theirs.columns:
        if theirs[column].dtype == object or column.endswith("_ms"):
            continue  # strings compared below; wall times differ
        np.testing.assert_array_equal(ours[column], theirs[column], err_msg=column)
    assert list(ours["status"]) == list(theirs["status"])


def test_injection_wrapper_without_faults_is_the_plain_controller():
    setup = build(load_scenario("paper-sim", {"duration_s": 3.0}))
    plain = run_closed_loop(setup)
    wrapped = run_closed_loop(
        setup,
        lambda s: FaultInjectingController(
            s.controller_vehicle,
            controller_config(s),
            s.reference,
            faults=[ControllerFault(kind="solver_failure", t_start_s=100.0, duration_s=1.0)],
        ),
    )
    np.testing.assert_array_equal(plain["cmd_v_sl_mps"], wrapped["cmd_v_sl_mps"])
    assert command_violations(plain) == 0


def test_command_violations_counts_a_too_large_step():
    log = run_closed_loop(build(load_scenario("paper-sim", {"duration_s": 1.0})))
    data = {c: np.array(log[c]) for c in log.columns}
    data["cmd_v_sl_mps"][5] += 0.2
    bad = type(log)(data, log.metadata)
    assert command_violations(bad) == 2  # the jump up and the jump back


def test_five_minute_run_has_no_leak_and_bounded_state():
    # on a fake clock, so that a loaded machine cannot make a step late; deadline behaviour is
    # tested with a clock that does make steps late (test_deadline_overrun_uses_the_shifted_plan
    # in tests/control/test_controller.py); the wall-clock figure is benchmarks/bench_long_run.py's
    r = long_run(300.0, warmup_s=30.0, clock=FakeClock())
    assert r.steps == 3000
    assert r.violations == 0
    assert r.memory_growth_bytes < 1 * 2**20  # Python heap after warm-up (measured: ~5 kB)
    assert r.max_window_length <= 20
    assert r.max_abs_k <= 2.0
    assert r.max_cte_m < 0.05
    assert r.status_counts["stopped"] > 0 and r.status_counts["ok"] > 2500  # faults did happen


# ------------------------------------------------------------------ the fault campaign

SMALL_CAMPAIGN = {
    "name": "faults-ci",
    "scenarios": ["paper-sim"],
    "variants": ["improved"],
    "seeds": {"count": 2, "base": 5},
}
SMALL_CASES = ["gnss_dropout_5s", "heading_flip", "solver_failure", "gnss_dropout_permanent"]


@pytest.fixture(scope="module")
def campaign_runs():
    from trackmpc.analysis.reliability import run_fault_campaign

    return run_fault_campaign(
        SMALL_CAMPAIGN, cases=SMALL_CASES, fault_start_s=FAULT_START_S, after_s=14.0
    )


def test_the_built_in_fault_campaign_covers_every_case_scenario_mass_and_ten_seeds():
    from trackmpc.analysis.campaign import load_campaign
    from trackmpc.analysis.reliability import fault_tasks
    from trackmpc.scenario.spec import builtin_scenarios

    spec = load_campaign("faults")
    # the paper's scenarios (Tables 3-6) and the noise-free figure-eight
    assert (
        set(spec.scenarios)
        == {"paper-sim", "field-noload", "field-50kg", "field-100kg", "figure-eight-nominal"}
        <= set(builtin_scenarios())
    )
    assert spec.grid == {"payload.mass_kg": [0, 100]} and spec.seeds.count >= 10
    tasks = fault_tasks(spec)
    assert len(tasks) == spec.n_runs * (len(FAULT_CASES) + 1)
    assert {t.case for t in tasks} == {"none", *FAULT_CASES}


def test_fault_campaign_rows_are_safe_and_paired(campaign_runs):
    from trackmpc.analysis.reliability import summarise

    df = campaign_runs
    assert len(df) == 2 * (len(SMALL_CASES) + 1) and df["error"].isna().all()
    assert (df["violations"] == 0).all() and (df["nonfinite"] == 0).all()
    none = df[df["case"] == "none"]
    assert (none["delay_s"] == 0.0).all() and none["stop_s"].isna().all()
    dropout = df[df["case"] == "gnss_dropout_5s"]
    # dead reckoning for 1 s, then 0.4 m/s down to 0 at 0.1 m/s per step (+- a step)
    assert dropout["stop_s"].between(1.3, 1.7).all() and dropout["recovered"].all()
    assert (dropout["delay_s"] > 2.0).all()  # about the 5 s outage minus the dead reckoning
    permanent = df[df["case"] == "gnss_dropout_permanent"]
    assert not permanent["recovered"].any() and permanent["stop_s"].notna().all()
    summary = summarise(df).set_index("case")
    assert summary["passed"].all()
    assert (
        summary.loc["heading_flip", "recovered"]
        == summary.loc["heading_flip", "sensors_recover"]
        == 2
    )
    assert summary.loc["gnss_dropout_permanent", "sensors_recover"] == 0


def test_fault_campaign_outputs(campaign_runs, tmp_path):
    import pandas as pd

    from trackmpc.analysis.reliability import summarise, write_fault_campaign

    paths = write_fault_campaign(campaign_runs, tmp_path, figure=plot_fault_campaign)
    table = paths["table"].read_text()
    assert table.count("\n| ") == len(SMALL_CASES) + 2  # the header, fault-free and the cases
    assert "| heading_flip | 2 | 0 | 0 |" in table
    summary = pd.read_csv(paths["summary"])
    assert list(summary["case"]) == list(summarise(campaign_runs)["case"])
    assert len(pd.read_csv(paths["runs"])) == len(campaign_runs)
    assert paths["figure"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _assert_same_rows(two, campaign_runs):
    """``two`` (seed 0, case heading_flip and its fault-free pair) = the in-process rows."""
    mine = campaign_runs[
        (campaign_runs["seed_index"] == 0) & campaign_runs["case"].isin(["none", "heading_flip"])
    ]
    columns = ["case", "violations", "stop_s", "recovered", "recovery_s", "mean_cm", "max_cm"]
    pd_testing = pytest.importorskip("pandas.testing")
    pd_testing.assert_frame_equal(
        two[columns].reset_index(drop=True), mine[columns].reset_index(drop=True)
    )


def test_fault_campaign_is_the_same_in_worker_processes(campaign_runs):
    from trackmpc.analysis.reliability import run_fault_campaign

    two = run_fault_campaign(
        {**SMALL_CAMPAIGN, "seeds": {"count": 1, "base": 5}},
        cases=["heading_flip"],
        fault_start_s=FAULT_START_S,
        after_s=14.0,
        workers=2,
    )
    _assert_same_rows(two, campaign_runs)


def test_fault_campaign_is_the_same_on_a_dask_cluster(campaign_runs):
    """The dask backend (trackmpc.analysis.campaign.executors.dask_client, shared with the
    Monte-Carlo
    campaigns) gives the rows of the in-process run."""
    distributed = pytest.importorskip("distributed")
    from trackmpc.analysis.reliability import run_fault_campaign

    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        two = run_fault_campaign(
            {**SMALL_CAMPAIGN, "seeds": {"count": 1, "base": 5}},
            cases=["heading_flip"],
            fault_start_s=FAULT_START_S,
            after_s=14.0,
            backend="dask",
            scheduler=client,
        )
    _assert_same_rows(two, campaign_runs)
