"""``trackmpc controllers``: every registered controller, on screen and as JSON."""

from __future__ import annotations

import json

from trackmpc.cli import main
from trackmpc.control.nmpc.presets import PRESETS
from trackmpc.control.registry import controller_names


def test_controllers_json_lists_every_registered_name(capsys):
    assert main(["controllers", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["controllers"]
    assert [r["name"] for r in rows] == list(controller_names())
    kinds = {r["name"]: r["kind"] for r in rows}
    assert all(kinds[p] == "nmpc" for p in PRESETS)
    assert [n for n, k in kinds.items() if k == "baseline"] == [
        "pure-pursuit",
        "stanley",
        "kanayama",
        "mppi",
    ]
    assert all(r["description"] for r in rows)


def test_controllers_table(capsys):
    assert main(["controllers"]) == 0
    out = capsys.readouterr().out
    for name in ("improved", "conventional", "pure-pursuit", "stanley", "kanayama", "mppi"):
        assert name in out
