"""The log commands end to end: ``simulate --mcap``, ``replay``, ``identify``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from eq5_plant import eq5_log
from trackmpc.cli import main
from trackmpc.estimation.prior import load_prior
from trackmpc.io.mcap import read_mcap

K_TRUE = np.array([0.05, 0.08, -0.04, -0.06, 0.02, 0.03])


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    """paper-sim, 6 s, with a deadline no machine misses (replay is then exact)."""
    path = tmp_path_factory.mktemp("scenario") / "short.yaml"
    path.write_text(
        "name: short\nextends: paper-sim\nduration_s: 6.0\ncontroller: {deadline_s: 5.0}\n"
    )
    return path


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_mcap_opens_with_the_mcap_reader_and_replays_exactly(scenario, tmp_path, capsys):
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    out = _json(
        capsys,
        [
            "simulate",
            str(scenario),
            "--mcap",
            str(path),
            "--json",
            "--quiet",
            "--out",
            str(tmp_path / "out"),
        ],
    )
    assert out["mcap"] == str(path)
    with path.open("rb") as fh:
        reader = make_reader(fh)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        counts = reader.get_summary().statistics.channel_message_counts
    assert {"/trackmpc/cmd", "/trackmpc/odom/true", "/trackmpc/diagnostics"} <= topics
    assert set(counts.values()) == {60}  # one message of each topic per control step
    log = read_mcap(path)
    from trackmpc.io.runlog import RunLog

    saved = RunLog.load(out["log"])
    np.testing.assert_array_equal(log["cmd_v_sl_mps"], saved["cmd_v_sl_mps"])

    same = _json(capsys, ["replay", str(path), "--json"])
    assert same["identical"] and same["steps"] == 60 and same["diverging_steps"] == 0
    other = _json(
        capsys, ["replay", str(path), "--variant", "conventional", "--json", "--tolerance", "0.001"]
    )
    assert not other["identical"] and other["diverging_steps"] > 0
    assert other["controller"] == "conventional"
    assert main(["replay", str(path), "--variant", "no-such-controller"]) == 2
    assert "unknown variant" in capsys.readouterr().err


def test_identify_recovers_a_known_slip_map_within_its_error_bars(tmp_path, capsys):
    log_path = eq5_log(K_TRUE, duration_s=300.0, seed=11).save(tmp_path / "eq5.parquet")
    prior_path, plot = tmp_path / "prior.yaml", tmp_path / "fit.png"
    doc = _json(
        capsys,
        [
            "identify",
            str(log_path),
            "--out",
            str(prior_path),
            "--plot",
            str(plot),
            "--bootstrap",
            "300",
            "--json",
        ],
    )
    k, std = np.array(doc["k"]), np.array(doc["std"])
    assert np.all(np.abs(k - K_TRUE) <= 3.0 * std), (k - K_TRUE) / std
    assert np.all(std < 0.02)
    assert np.all(np.array(doc["fit"]["ci_low"]) <= K_TRUE + 3 * std)
    np.testing.assert_array_equal(load_prior(prior_path).k, k)
    assert plot.stat().st_size > 10_000
    assert main(["identify", str(log_path), "--bootstrap", "0"]) == 0
    assert "k1" in capsys.readouterr().out
    assert main(["identify", str(tmp_path / "missing.parquet")]) == 2
    assert "no such file" in capsys.readouterr().err
