"""The objective: metric paths, per-entry normalisation and penalties, against hand
computation."""

from __future__ import annotations

import math

import pytest

from trackmpc.analysis.tune import Objective, Term, parse_objective
from trackmpc.errors import TuneError


def row(lat, head, *, violations=0, deadline=0, status="ok", end="completed"):
    return {
        "status": status,
        "end_reason": end,
        "lateral_cm_mean": lat,
        "heading_rad_mean": head,
        "constraint_violations": violations,
        "deadline_misses": deadline,
    }


def test_parse_weights_and_paths():
    obj = parse_objective("lateral_cm.mean + 0.5*heading_rad.mean + 2e-1 * solve_ms.p99")
    assert obj.terms == (
        Term("lateral_cm.mean", 1.0),
        Term("heading_rad.mean", 0.5),
        Term("solve_ms.p99", 0.2),
    )
    assert [t.column for t in obj.terms] == ["lateral_cm_mean", "heading_rad_mean", "solve_ms_p99"]
    assert parse_objective(obj.expression).terms == obj.terms
    assert parse_objective("smoothness_mps").terms[0].column == "smoothness_mps"


@pytest.mark.parametrize(
    "text,match",
    [
        ("lateral.mean", "not a run metric"),
        ("lateral_cm.median", r"lateral_cm.<mean\|std\|max\|rms>"),
        ("lateral_cm", r"lateral_cm.<mean"),
        ("steps.mean", "not a number"),
        ("-1*lateral_cm.mean", "not allowed"),
        ("", "not allowed"),
    ],
)
def test_bad_objectives_are_refused_naming_what_is_allowed(text, match):
    with pytest.raises(TuneError, match=match):
        parse_objective(text)


def test_normalised_score_by_hand():
    obj = parse_objective(
        "lateral_cm.mean + 0.5*heading_rad.mean", violation_penalty=1.0, failure_score=10.0
    )
    # entry A: the reference has lateral 2 and 4 cm (mean 3), heading 0.01 and 0.03 (mean 0.02)
    ref_a = [row(2.0, 0.01), row(4.0, 0.03)]
    # entry B: one reference run failed; the completed one sets the scales
    ref_b = [row(10.0, 0.2), row(math.nan, math.nan, status="failed")]
    scales = {"A": obj.scales(ref_a, "A"), "B": obj.scales(ref_b, "B")}
    assert scales == {
        "A": {"lateral_cm.mean": 3.0, "heading_rad.mean": 0.02},
        "B": {"lateral_cm.mean": 10.0, "heading_rad.mean": 0.2},
    }
    trial_a = [row(1.5, 0.01), row(3.0, 0.04, violations=2)]
    trial_b = [row(5.0, 0.1), row(1.0, 0.1, end="controller raised RuntimeError: x")]
    # by hand: A = mean(1.5/3 + 0.5*0.01/0.02, 3/3 + 0.5*0.04/0.02 + 1) = mean(0.75, 3) = 1.875
    #          B = mean(5/10 + 0.5*0.1/0.2, failure 10) = mean(0.75, 10) = 5.375
    a = obj.entry_score(trial_a, scales["A"])
    b = obj.entry_score(trial_b, scales["B"])
    assert a == pytest.approx(1.875, rel=1e-15)
    assert b == pytest.approx(5.375, rel=1e-15)
    # entry weights 1 and 3: (1.875 + 3 * 5.375) / 4
    assert obj.combine([a, b], [1.0, 3.0]) == pytest.approx((1.875 + 3 * 5.375) / 4, rel=1e-15)
    # the reference itself scores the sum of the weights on every entry
    assert obj.entry_score(ref_a, scales["A"]) == pytest.approx(1.5, rel=1e-15)
    assert obj.means(trial_a) == {"lateral_cm.mean": 2.25, "heading_rad.mean": 0.025}


def test_one_scenario_cannot_dominate():
    obj = parse_objective("lateral_cm.mean")
    big = [row(300.0, 1.0)]
    small = [row(0.3, 0.001)]
    scales = {"big": obj.scales(big, "big"), "small": obj.scales(small, "small")}
    # halving the error on either entry improves the objective by the same amount
    better_big = obj.combine(
        [
            obj.entry_score([row(150.0, 1.0)], scales["big"]),
            obj.entry_score(small, scales["small"]),
        ],
        [1, 1],
    )
    better_small = obj.combine(
        [obj.entry_score(big, scales["big"]), obj.entry_score([row(0.15, 0.001)], scales["small"])],
        [1, 1],
    )
    assert better_big == pytest.approx(better_small) == pytest.approx(0.75)


def test_deadline_penalty_and_unnormalised_objective():
    obj = parse_objective("heading_rad.mean", reference=None, deadline_penalty=0.5)
    scales = obj.scales([], "any")
    assert scales == {"heading_rad.mean": 1.0}
    assert obj.run_score(row(1.0, 0.2, deadline=3), scales) == pytest.approx(0.7)


def test_a_reference_that_cannot_normalise_is_refused():
    obj = parse_objective("lateral_cm.mean")
    with pytest.raises(TuneError, match="cannot normalise"):
        obj.scales([row(0.0, 0.1)], "flat")
    with pytest.raises(TuneError, match=r"0 of 1 runs completed"):
        obj.scales([row(1.0, 0.1, status="failed")], "broken")


def test_penalties_are_checked():
    with pytest.raises(TuneError, match="violation_penalty"):
        Objective(terms=(Term("lateral_cm.mean", 1.0),), violation_penalty=-1.0)
    with pytest.raises(TuneError, match="failure_score"):
        Objective(terms=(Term("lateral_cm.mean", 1.0),), failure_score=0.0)
