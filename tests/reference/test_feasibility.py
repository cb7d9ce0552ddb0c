"""Is a reference drivable: speed and curved-track speed against the limit, a spline that swings
away from its waypoints (trackmpc.reference.feasibility), checked before every run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.errors import ScenarioError
from trackmpc.reference import Reference
from trackmpc.reference.feasibility import overshoot_m, reference_findings
from trackmpc.scenario.run import prepare, run
from trackmpc.scenario.spec import load_scenario

B = 0.68  # Table 1's track gauge (m)


@pytest.mark.parametrize("sides", [4, 6, 12])
def test_the_overshoot_of_a_circle_over_its_inscribed_polygon_is_the_sagitta(sides):
    radius = 3.0
    dense = np.linspace(0.0, 2.0 * math.pi, 721)[:-1]
    circle = Reference.from_waypoints(radius * np.column_stack([np.cos(dense), np.sin(dense)]), 0.3)
    angles = np.linspace(0.0, 2.0 * math.pi, sides + 1)
    polygon = radius * np.column_stack([np.cos(angles), np.sin(angles)])
    distance, _ = overshoot_m(circle, polygon)
    sagitta = radius * (1.0 - math.cos(math.pi / sides))  # closed form
    assert distance == pytest.approx(sagitta, abs=2e-3)  # the path's 5 cm sampling


def test_a_reference_faster_than_the_tracks_is_not_drivable():
    ref = Reference.from_shape("straight", 0.8, length_m=20.0)
    (finding,) = reference_findings(ref, track_gauge_m=B, max_speed_mps=0.6)
    assert "not drivable" in finding and "0.8 m/s" in finding and "0.6 m/s" in finding
    assert reference_findings(ref, track_gauge_m=B, max_speed_mps=0.8) == []


def test_a_tight_curve_asks_the_outer_track_for_v_times_one_plus_b_over_2r():
    radius, speed = 0.5, 0.5
    ref = Reference.from_shape("circle", speed, radius_m=radius, laps=1.0)
    outer = speed * (1.0 + B / (2.0 * radius))  # 0.84 m/s
    (finding,) = reference_findings(ref, track_gauge_m=B, max_speed_mps=0.6)
    assert f"{outer:.3g} m/s" in finding and "radius 0.50 m" in finding
    assert reference_findings(ref, track_gauge_m=B, max_speed_mps=outer * 1.01) == []


LENS = [[0, 0], [15, 0], [17, 2], [15, 4], [0, 4]]  # the README's old example
TURN = [
    [0, 0], [5, 0], [10, 0], [15, 0], [16, 0.27], [16.73, 1], [17, 2],
    [16.73, 3], [16, 3.73], [15, 4], [10, 4], [5, 4], [0, 4],
]  # fmt: skip


def test_a_swinging_spline_is_warned_about_before_the_run_and_in_the_log():
    lens = {"reference": {"waypoints": LENS, "speed_mps": 0.35}, "duration_s": 2.0}
    _, setup = prepare("field-50kg", overrides=lens)
    (warning,) = setup.warnings
    assert "swings 1.96 m away from their polyline" in warning
    assert run(load_scenario("field-50kg", lens)).log.metadata["warnings"][0] == warning
    turn = {"reference": {"waypoints": TURN, "speed_mps": 0.35}}
    assert prepare("field-50kg", overrides=turn)[1].warnings == ()


def test_a_scenario_too_fast_for_the_tracks_is_refused():
    with pytest.raises(ScenarioError, match=r"reference.speed_mps = 3.0: its speed reaches 3 m/s"):
        prepare("paper-sim", overrides={"reference": {"speed_mps": 3.0}})
