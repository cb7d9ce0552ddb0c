"""The calibrated orchard scenarios: reproducible, much harder than the clean ones, and -- for
the conventional NMPC, the only controller they were calibrated with -- inside the calibration
band of the paper's field tables (docs/field-calibration.md).

The band test (``trackmpc calibration``: 6 seeds of the three full runs) takes ~35 s here; it is
marked slow (``pytest -m slow`` runs it alone).
The fast version checks one seed of the first 30 s of each run against a wide sanity band.
"""

from __future__ import annotations

import numpy as np
import pytest

from trackmpc.analysis.calibration import (
    DEFAULT_BAND,
    FIELD_SCENARIOS,
    check_calibration,
    paper_target,
)
from trackmpc.scenario.run import run

SCENARIOS = FIELD_SCENARIOS
#: The calibration band of the issue: [0.67, 1.5] x the paper's conventional means.
BAND = DEFAULT_BAND
#: Conventional-NMPC means of the paper's field tables (Tables 4-6): lateral cm, heading rad.
PAPER = {
    name: (paper_target(name).lateral_cm, paper_target(name).heading_rad) for name in SCENARIOS
}


def test_same_scenario_and_seed_give_a_bit_identical_log():
    a = run("field-noload", controller="conventional", duration_s=8.0, seed=5).log
    b = run("field-noload", controller="conventional", duration_s=8.0, seed=5).log
    c = run("field-noload", controller="conventional", duration_s=8.0, seed=6).log
    for name, values in a.columns.items():
        if name in ("solve_ms", "step_ms", "deadline_missed"):
            continue
        other = b.columns[name]
        if values.dtype.kind == "f":
            assert np.array_equal(values, other, equal_nan=True), name
        else:
            assert list(values) == list(other), name
    assert not np.array_equal(a["meas_x_m"], c["meas_x_m"])
    assert np.array_equal(a["true_x_m"][:1], c["true_x_m"][:1])  # same start, other noise


@pytest.mark.parametrize("name", SCENARIOS)
def test_calibrated_runs_are_far_harder_than_the_clean_ones(name):
    """Seeds 1 and 2, first 40 s: the measured lateral error several times the clean run's and
    within a wide band of the paper (a quick stand-in for the slow band test below)."""
    hard = [run(name, controller="conventional", seed=s, duration_s=40.0).metrics for s in (1, 2)]
    clean = [
        run(f"{name}-clean", controller="conventional", seed=s, duration_s=40.0).metrics
        for s in (1, 2)
    ]
    lateral = np.mean([m.measured_lateral_cm.mean for m in hard])
    heading = np.mean([m.measured_heading_rad.mean for m in hard])
    assert lateral > 3.0 * np.mean([m.measured_lateral_cm.mean for m in clean])
    assert 0.2 * PAPER[name][0] < lateral < 3.0 * PAPER[name][0]
    assert 0.2 * PAPER[name][1] < heading < 3.0 * PAPER[name][1]
    # the measurement is not the truth: lever arm, correlated error, float episodes
    true = np.mean([m.lateral_cm.mean for m in hard])
    assert abs(lateral - true) > 0.1 * true
    assert np.mean([m.rtk_fixed_fraction for m in hard]) < 1.0


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_conventional_lands_in_the_calibration_band(name):
    """``trackmpc calibration`` (seeds 1-6, the NumPy kernel of every recorded result): the
    paper's lateral |E_y| (global frame) and heading means within [0.67x, 1.5x]."""
    (row,) = check_calibration([name], "conventional", seeds=6, band=BAND).rows
    assert row.lateral_in_band and BAND[0] <= row.lateral_ratio <= BAND[1], row.lateral_ratio
    assert row.heading_in_band and BAND[0] <= row.heading_ratio <= BAND[1], row.heading_ratio
    # the azimuth pin: the measured |E_y| / |E_x| is the paper's lateral / longitudinal split
    # where an azimuth can give it (50 and 100 kg; at no load no azimuth gets near the paper's
    # 0.21 and the rows stay along the global x axis)
    ours = float(np.mean(row.measured_lateral_cm) / np.mean(row.measured_longitudinal_cm))
    paper = row.target.lateral_cm / row.target.longitudinal_cm
    if name == "field-noload":
        assert row.site_azimuth_deg == 0.0 and ours > 2 * paper
    else:
        assert ours == pytest.approx(paper, abs=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_the_site_azimuth_is_the_pinned_one(name):
    """``trackmpc calibration --pin-azimuth``: each scenario's site_azimuth_deg is the pin,
    rounded to a degree (no pin at no load: the rows stay along the global x axis)."""
    from trackmpc.analysis.calibration import scan_azimuth
    from trackmpc.scenario.spec import load_scenario

    scan = scan_azimuth(name, "conventional", seeds=6)
    azimuth = load_scenario(name).site_azimuth_deg
    if scan.pinned_deg is None:
        assert name == "field-noload" and azimuth == 0.0
        assert abs(scan.closest_deg) <= 10.0  # where it comes nearest: within 10 deg of x
    else:
        assert round(scan.pinned_deg) == azimuth
