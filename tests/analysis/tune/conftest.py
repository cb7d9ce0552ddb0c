"""A tiny scenario set for the tuning tests: two entries, two seeds, 1 s runs.

The controllers' deadline is 5 s, so a solve slowed down by a loaded machine never changes a run
(the tests compare studies and their reproductions exactly)."""

from __future__ import annotations

import pytest
import yaml

TINY = {
    "name": "tiny",
    "role": "tune",
    "description": "two short entries for the tests",
    "seeds": {"count": 2, "base": 7},
    "duration_s": 1.0,
    "entries": [
        {
            "scenario": "slalom-trees",
            "label": "slalom",
            "overrides": {"controller": {"deadline_s": 5.0}},
        },
        {
            "scenario": "keyhole-undulating",
            "label": "keyhole-50kg",
            "overrides": {"payload": {"mass_kg": 50.0}, "controller": {"deadline_s": 5.0}},
            "weight": 2.0,
        },
    ],
}


@pytest.fixture
def tiny_set_file(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY, sort_keys=False))
    return path
