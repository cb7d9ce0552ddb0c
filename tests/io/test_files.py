"""Data safety: output folders remember what trackmpc wrote (manifest), ``--overwrite`` removes
only that, files are readable by others, JSON is standard JSON."""

from __future__ import annotations

import json
import math
import os
import stat

import numpy as np
import pytest

from trackmpc.analysis.replay import setup_from_log
from trackmpc.cli import main
from trackmpc.errors import OutputExistsError
from trackmpc.io.files import (
    MANIFEST_NAME,
    OutputFolder,
    atomic_write_text,
    json_ready,
    to_json_text,
)
from trackmpc.io.runlog import RunLog

QUICK = ["--duration", "2", "--quiet"]


def _strict_json(text: str):
    """json.loads that refuses Infinity/NaN (not JSON)."""

    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def user_folder(tmp_path):
    """A folder holding a user's own files, as in the issue."""
    folder = tmp_path / "work"
    (folder / "src").mkdir(parents=True)
    (folder / "src" / "main.py").write_text("print('mine')\n")
    (folder / "README.txt").write_text("my notes\n")
    return folder


def test_overwrite_never_deletes_a_users_files(user_folder, capsys):
    # a folder of foreign files only does not "hold results": no --overwrite needed
    assert main(["simulate", "figure-eight-nominal", "--out", str(user_folder), *QUICK]) == 0
    assert (user_folder / "figure-eight-nominal_improved.parquet").is_file()
    assert main(["simulate", "figure-eight-nominal", "--out", str(user_folder), *QUICK]) == 2
    assert "already holds results" in capsys.readouterr().err
    assert main(["simulate", "paper-sim", "--out", str(user_folder), "--overwrite", *QUICK]) == 0
    assert (user_folder / "src" / "main.py").read_text() == "print('mine')\n"
    assert (user_folder / "README.txt").read_text() == "my notes\n"
    # the earlier run's files were trackmpc's: removed; the new run's are listed
    assert not (user_folder / "figure-eight-nominal_improved.parquet").exists()
    listed = _strict_json((user_folder / MANIFEST_NAME).read_text())["files"]
    assert sorted(listed) == [
        "metrics.json",
        "paper-sim_improved.json",
        "paper-sim_improved.parquet",
    ]


def test_a_foreign_file_is_never_replaced(user_folder, capsys):
    (user_folder / "metrics.json").write_text('{"mine": true}')
    assert main(["simulate", "paper-sim", "--out", str(user_folder), "--overwrite", *QUICK]) == 2
    err = capsys.readouterr().err
    assert "metrics.json exists and trackmpc did not write it" in err
    assert len(err.strip().splitlines()) == 1
    assert (user_folder / "metrics.json").read_text() == '{"mine": true}'


def test_output_folder_manifest_rules(tmp_path):
    out = OutputFolder(tmp_path / "o")
    out.write_text("a/b/table.md", "x")
    out.write_text("top.csv", "y")
    (tmp_path / "o" / "a" / "notes.txt").write_text("user")
    assert out.has("a/b/table.md") and not out.has("a/notes.txt")
    with pytest.raises(OutputExistsError, match="already holds results"):
        OutputFolder(tmp_path / "o")
    kept = OutputFolder(tmp_path / "o", resume=True)
    assert kept.has("top.csv")  # resume keeps everything
    OutputFolder(tmp_path / "o", overwrite=True)
    # listed files and the folders they emptied are gone; a folder holding a user file stays
    assert not (tmp_path / "o" / "top.csv").exists() and not (tmp_path / "o" / "a" / "b").exists()
    assert (tmp_path / "o" / "a" / "notes.txt").read_text() == "user"
    with pytest.raises(ValueError, match="inside the output folder"):
        kept.claim("../escape.txt")
    with pytest.raises(ValueError, match="contradict"):
        OutputFolder(tmp_path / "o", overwrite=True, resume=True)
    # a manifest naming files outside the folder is not followed
    (tmp_path / "victim.txt").write_text("keep")
    (tmp_path / "o" / MANIFEST_NAME).write_text(json.dumps({"files": ["../victim.txt"]}))
    OutputFolder(tmp_path / "o", overwrite=True)
    assert (tmp_path / "victim.txt").read_text() == "keep"


def test_files_are_readable_by_others_under_the_usual_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        os.umask(0o077)
        atomic_write_text(tmp_path / "private.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "private.txt").stat().st_mode) == 0o600  # umask respected


def test_json_is_standard_json():
    value = {
        "a": math.inf,
        "b": [math.nan, np.float64(1.5), np.int64(2)],
        "c": np.array([1, 2]),
        "d": -math.inf,
        "e": np.bool_(True),
    }
    assert _strict_json(to_json_text(value)) == {
        "a": None,
        "b": [None, 1.5, 2],
        "c": [1, 2],
        "d": None,
        "e": True,
    }
    assert json_ready((1, "x")) == [1, "x"]


def test_run_metadata_is_standard_json_and_the_spec_reloads(tmp_path, capsys):
    # figure-eight-nominal's slip law has pole_shift_friction: .inf; paper-sim's terrain has
    # infinite wavelengths: both must survive the JSON metadata
    for name in ("figure-eight-nominal", "paper-sim"):
        out = tmp_path / name
        assert main(["simulate", name, "--out", str(out), "--json", *QUICK]) == 0
        data = json.loads(capsys.readouterr().out)
        text = (out / f"{name}_improved.json").read_text()
        meta = _strict_json(text)
        assert meta["warnings"] == [] and data["warnings"] == []
        _strict_json((out / "metrics.json").read_text())
        log = RunLog.load(out / f"{name}_improved.parquet")
        setup = setup_from_log(log)  # the logged specification builds the same set-up
        assert setup.name == name and np.isfinite(setup.reference.duration_s)
    assert meta["spec"]["terrain"]["components"][0][2] == "Infinity"
    log = RunLog(log.columns, {**log.metadata, "odd": math.inf})
    path = log.save(tmp_path / "odd.parquet")
    assert _strict_json(path.with_suffix(".json").read_text())["odd"] is None
    assert RunLog.load(path).metadata["odd"] is None


def test_claim_all_checks_every_path_before_it_lists_any(tmp_path):
    from trackmpc.io.files import OutputFolder

    folder = OutputFolder(tmp_path / "out")
    (folder.root / "c.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="c.txt exists and trackmpc did not write it"):
        folder.claim_all(["a.txt", "b/b.txt", "c.txt"])
    assert folder.files == () and OutputFolder(folder.root, resume=True).files == ()
    paths = folder.claim_all(["a.txt", "b/b.txt", "a.txt"])
    assert paths == [folder.root / "a.txt", folder.root / "b" / "b.txt", folder.root / "a.txt"]
    assert OutputFolder(folder.root, resume=True).files == ("a.txt", "b/b.txt")
