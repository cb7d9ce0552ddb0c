"""Seeded closed-loop logs are bit-identical to the recorded golden runs (see tests/golden.py)."""

from __future__ import annotations

import numpy as np
import pytest

from golden import ADDED_COLUMNS, GOLDEN_DIR, RUNS, record


@pytest.mark.parametrize("stem,scenario,variant,duration", RUNS, ids=[r[0] for r in RUNS])
def test_log_matches_golden(stem, scenario, variant, duration):
    golden = np.load(GOLDEN_DIR / f"{stem}.npz")
    now = record(scenario, variant, duration)
    recorded = [name for name in now if name not in ADDED_COLUMNS or name in golden.files]
    assert sorted(recorded) == sorted(golden.files)
    differing = [
        name
        for name in golden.files
        if not np.array_equal(now[name], golden[name], equal_nan=now[name].dtype.kind == "f")
    ]
    assert not differing, f"columns differ from the golden run: {differing}"
    if "meas_fix_quality" not in golden.files:  # white RTK noise only: always fixed, 1 cm
        assert set(now["meas_fix_quality"]) == {"rtk_fixed"}
        assert np.all(now["meas_position_sigma_m"] == 0.01)
