"""A vehicle's own CSV / Parquet log: the minimal columns, any rate, one-line errors."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from trackmpc.errors import InvalidParameterError
from trackmpc.io.vehicle_log import is_run_log, read_vehicle_log


def _write(path, header, rows):
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def _line(path, rate_hz=25.0, seconds=4.0, speed=0.5, heading=0.3, extra=None):
    """A straight drive at ``speed`` along ``heading``, sampled at ``rate_hz``."""
    t = np.arange(0.0, seconds + 1e-9, 1.0 / rate_hz) + 100.0  # a receiver's own time base
    x, y = speed * (t - 100.0) * math.cos(heading), speed * (t - 100.0) * math.sin(heading)
    header = ["stamp", "east", "north", "left", "right"] + list(extra or {})
    rows = [
        [ti, xi, yi, speed, speed] + [f(i) for f in (extra or {}).values()]
        for i, (ti, xi, yi) in enumerate(zip(t, x, y))
    ]
    return _write(path, header, rows)


MAP = {"t_s": "stamp", "x_m": "east", "y_m": "north", "v_sl_mps": "left", "v_sr_mps": "right"}


def test_five_columns_at_any_rate_become_a_run_log_on_the_control_grid(tmp_path):
    path = _line(tmp_path / "drive.csv")
    assert not is_run_log(path)
    log = read_vehicle_log(path, MAP)
    t = log["meas_t_s"]
    assert np.allclose(np.diff(t), 0.1) and t[0] == pytest.approx(100.0) and len(log) == 41
    assert np.allclose(log["meas_x_m"], 0.5 * (t - 100.0) * math.cos(0.3), atol=1e-12)
    # no heading column: the course over ground where the vehicle moves, and the log says so
    inner = log["meas_theta_rad"][8:-8]  # the chord over +-0.8 s
    assert np.allclose(inner, 0.3, atol=1e-9) and np.all(np.isnan(log["meas_theta_rad"][:8]))
    notes = " ".join(log.metadata["notes"])
    assert "course over ground" in notes and "resampled from 25 Hz" in notes
    assert set(log["meas_fix_quality"]) == {"rtk_fixed"} and np.all(log["meas_pitch_rad"] == 0)


def test_a_standing_vehicle_has_no_course_heading(tmp_path):
    log = read_vehicle_log(_line(tmp_path / "still.csv", speed=0.0), MAP)
    assert np.all(np.isnan(log["meas_theta_rad"]))


def test_optional_columns_and_parquet(tmp_path):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    t = np.arange(0.0, 2.0001, 0.05)
    table = pa.table(
        {
            "t_s": t,
            "x_m": t,
            "y_m": 0 * t,
            "v_sl_mps": 1 + 0 * t,
            "v_sr_mps": 1 + 0 * t,
            "theta_rad": np.where(t < 1.0, 3.1, -3.1),  # crosses +-pi: interpolated unwrapped
            "fix_quality": ["rtk_fixed" if v < 1.0 else "rtk_float" for v in t],
        }
    )
    pq.write_table(table, tmp_path / "v.parquet")
    log = read_vehicle_log(tmp_path / "v.parquet")
    assert np.all(np.abs(np.abs(log["meas_theta_rad"]) - 3.1) < 0.2)
    assert log["meas_fix_quality"][0] == "rtk_fixed" and log["meas_fix_quality"][-1] == "rtk_float"


@pytest.mark.parametrize(
    ("columns", "rows", "match"),
    [
        (["stamp", "east"], [[0, 0]], "column 'north' \\(y_m\\) is missing"),
        (
            ["stamp", "east", "north", "left", "right"],
            [[0, 0, 0, 1, 1], [0, 0, 0, 1, 1]],
            "row 2 is not allowed: times must be finite and strictly increasing",
        ),
        (
            ["stamp", "east", "north", "left", "right"],
            [[0, 0, 0, "fast", 1], [1, 0, 0, 1, 1]],
            "column 'left' \\(v_sl_mps\\) row 1 = 'fast'",
        ),
    ],
)
def test_a_bad_file_is_one_line_naming_the_column(tmp_path, columns, rows, match):
    path = _write(tmp_path / "bad.csv", columns, rows)
    with pytest.raises(InvalidParameterError, match=match) as info:
        read_vehicle_log(path, MAP)
    assert "\n" not in str(info.value)


def test_a_bad_mapping_or_fix_quality_is_refused(tmp_path):
    path = _line(tmp_path / "d.csv", extra={"gps": lambda i: "rtk" if i == 3 else "rtk_fixed"})
    with pytest.raises(InvalidParameterError, match="--column speed=... is not allowed"):
        read_vehicle_log(path, {**MAP, "speed": "x"})
    with pytest.raises(InvalidParameterError, match="no column 'heading'"):
        read_vehicle_log(path, {**MAP, "theta_rad": "heading"})
    with pytest.raises(InvalidParameterError, match="fix_quality row 4 = 'rtk'"):
        read_vehicle_log(path, {**MAP, "fix_quality": "gps"})
