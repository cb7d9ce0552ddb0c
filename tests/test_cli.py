import json
import subprocess
import sys

import pytest

from trackmpc.cli import main

QUICK = ["--duration", "4", "--quiet"]
KEYS = {"tracking_cm", "lateral_cm", "longitudinal_cm", "heading_rad", "solve_ms",
        "deadline_misses", "constraint_violations"}


def test_version_and_help():
    out = subprocess.run([sys.executable, "-m", "trackmpc.cli", "--version"], capture_output=True,
                         text=True, check=True)
    assert out.stdout.startswith("trackmpc ")
    assert main([]) == 2


def test_scenarios_lists_the_builtins(capsys):
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    for name in ("paper-sim", "field-noload", "field-50kg", "field-100kg"):
        assert name in text


def test_compare_json_has_the_contract_keys(capsys):
    assert main(["compare", "figure-eight-nominal", "--json", *QUICK]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["scenario"] == "figure-eight-nominal"
    assert set(data["variants"]) == {"conventional", "improved"}
    for v in data["variants"].values():
        assert KEYS <= set(v)
        assert {"mean", "std", "max"} <= set(v["tracking_cm"])
        assert {"mean", "std", "p99", "max"} <= set(v["solve_ms"])
        assert isinstance(v["deadline_misses"], int) and v["constraint_violations"] == 0


def test_simulate_writes_a_log_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "paper-sim", "--variant", "conventional", "--out", str(out), "--json",
                 *QUICK]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["variant"] == "conventional" and (out / "metrics.json").exists()
    assert (out / "paper-sim_conventional.parquet").stat().st_size > 0
    assert main(["simulate", "paper-sim", "--out", str(out), *QUICK]) == 2
    assert "already holds results" in capsys.readouterr().err
    assert main(["simulate", "paper-sim", "--out", str(out), "--overwrite", "--format", "csv",
                 *QUICK]) == 0


@pytest.mark.parametrize("argv,message", [
    (["simulate", "no-such"], "not a built-in"),
    (["compare", "paper-sim", "--variants", "conventional,fancy"], "unknown variant"),
    (["simulate", "paper-sim", "--duration", "-1"], "--duration"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_bad_yaml_field_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nextends: paper-sim\npayload: {mass_kg: -3}\n")
    assert main(["simulate", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "payload.mass_kg" in err and len(err.strip().splitlines()) == 1


def test_bench_json_keys(capsys):
    assert main(["bench", "--steps", "60", "--json", "--quiet"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("ocp_ms", "step_ms", "ipopt_ocp_ms"):
        assert {"median", "p99", "max"} <= set(data[key])
    assert isinstance(data["deadline_misses"], int)
