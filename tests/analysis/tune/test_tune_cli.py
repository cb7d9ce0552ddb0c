"""``trackmpc sets`` and ``trackmpc tune --list-sets | --validate``; refusals exit with 2."""

from __future__ import annotations

import json

import pandas as pd

from trackmpc.analysis.tune import write_preset
from trackmpc.cli import main
from trackmpc.control.registry import ControllerChoice


def test_sets_lists_the_sets_and_the_entries_of_one(capsys):
    assert main(["sets"]) == 0
    text = capsys.readouterr().out
    assert all(name in text for name in ("tune", "validate", "test"))
    assert main(["tune", "--list-sets"]) == 0
    assert capsys.readouterr().out == text
    assert main(["sets", "test"]) == 0
    text = capsys.readouterr().out
    assert "field-100kg" in text and "corner_loop" in text


def test_validate_a_preset_and_a_name_on_a_set(tiny_set_file, tmp_path, capsys):
    preset = write_preset(
        tmp_path / "p.yaml",
        ControllerChoice(name="conventional", params={"horizon_steps": 8}),
        name="short-horizon",
    )
    out = tmp_path / "val"
    assert (
        main(
            [
                "tune",
                "--validate",
                str(preset),
                "--set",
                str(tiny_set_file),
                "--out",
                str(out),
                "--quiet",
                "--json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["params"] == {"horizon_steps": 8} and data["set"] == "tiny"
    assert [e["entry"] for e in data["entries"]] == ["slalom", "keyhole-50kg"]
    table = pd.read_csv(out / "validation.csv")
    assert list(table["runs"]) == [2, 2] and list(table["failed"]) == [0, 0]
    assert "lateral_cm.mean (conventional)" in table.columns
    assert len(pd.read_csv(out / "runs.csv")) == 4
    assert "objective" in (out / "validation.md").read_text()
    # the reference on its own defaults scores the sum of the weights exactly
    assert (
        main(
            [
                "tune",
                "--validate",
                "conventional",
                "--set",
                str(tiny_set_file),
                "--out",
                str(tmp_path / "ref"),
                "--quiet",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "conventional on set tiny: objective 2 (conventional: 2)" in text
    assert "keyhole-50kg" in text and "written to" in text


def test_refusals_are_one_line_and_exit_2(tmp_path, capsys):
    assert main(["tune", "conventional", "--set", "test", "--out", str(tmp_path)]) == 2
    assert "role 'test'" in capsys.readouterr().err
    assert main(["tune", "--out", str(tmp_path)]) == 2
    assert "CONTROLLER" in capsys.readouterr().err
    assert main(["tune", "no-such-controller", "--out", str(tmp_path)]) == 2
    assert "unknown variant" in capsys.readouterr().err
    assert main(["tune", "conventional"]) == 2
    assert "--out" in capsys.readouterr().err
    assert (
        main(["tune", "conventional", "--objective", "lateral.mean", "--out", str(tmp_path)]) == 2
    )
    assert "not a run metric" in capsys.readouterr().err
