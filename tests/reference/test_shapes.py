"""The headland and manoeuvre shapes of trackmpc.reference.shapes: keyhole (bulb) turns, slaloms
and loops with tight corners, checked against their closed-form geometry, a second construction
(a keyhole turn of angle 0 is orchard_rows' U-turn) and Eq. 6 curvature of the sampled points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.errors import InvalidReferenceError
from trackmpc.model.feedforward import curvature
from trackmpc.reference import keyhole_angle_rad, reference_from_shape, shape_waypoints, slalom_arcs


def headings(pts: np.ndarray) -> np.ndarray:
    d = np.diff(pts, axis=0)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def test_keyhole_angle_closed_form_and_limits():
    # w = 2 r (2 cos phi - 1): a U-turn at w = 2 r, 60 deg as w -> 0
    assert keyhole_angle_rad(3.0, 1.5) == pytest.approx(0.0, abs=1e-12)
    assert keyhole_angle_rad(1e-9, 1.0) == pytest.approx(math.pi / 3, abs=1e-6)
    w, r = 2.0, 1.5
    phi = keyhole_angle_rad(w, r)
    assert 2 * r * (2 * math.cos(phi) - 1) == pytest.approx(w, rel=1e-12)


@pytest.mark.parametrize("first_turn", ["left", "right"])
def test_keyhole_rows_geometry(first_turn):
    n, row, w, r = 3, 8.0, 2.0, 1.5
    pts = shape_waypoints(
        "keyhole_rows",
        n_rows=n,
        row_length_m=row,
        row_spacing_m=w,
        turn_radius_m=r,
        first_turn=first_turn,
        point_spacing_m=0.01,
    )
    sag = r * (1 - math.cos(0.01 / r))  # how far a sampled arc may fall short of its extreme
    side = 1.0 if first_turn == "left" else -1.0
    phi = keyhole_angle_rad(w, r)
    # ends on row n-1 (at y = (n-1) w on the first turn's side), at x = row for odd n
    np.testing.assert_allclose(pts[-1], [row, side * (n - 1) * w], atol=1e-9)
    # the middle arc's centre is (2 r sin phi, r (2 cos phi - 1)) from the row end: the bulb
    # reaches 2 r sin(phi) + r beyond the row ends and r (2 cos phi - 1) - r beside the row
    assert pts[:, 0].max() == pytest.approx(row + 2 * r * math.sin(phi) + r, abs=sag)
    assert pts[:, 0].min() == pytest.approx(-(2 * r * math.sin(phi) + r), abs=sag)
    y = side * pts[:, 1]
    assert y.min() == pytest.approx(r * (2 * math.cos(phi) - 1) - r, abs=sag)
    # total heading change: +pi then -pi (serpentine)
    th = headings(pts)
    assert th[-1] - th[0] == pytest.approx(0.0, abs=1e-6)
    # every point of the first headland lies on one of its three circles of radius r: away
    # (centre beside the row end), around (the middle arc's centre), away again (mirrored)
    head = pts[(pts[:, 0] > row) & (side * pts[:, 1] < w + r)]
    centres = np.array(
        [[row, -r], [row + 2 * r * math.sin(phi), r * (2 * math.cos(phi) - 1)], [row, w + r]]
    ) * [1.0, side]
    dist = np.abs(np.linalg.norm(head[:, None, :] - centres[None], axis=2) - r).min(axis=1)
    assert dist.max() < 1e-9
    # and the sampled curvature (Eq. 6) is 1/r away from the junctions of opposite arcs
    k = np.abs(curvature(head))
    assert np.median(k) == pytest.approx(1 / r, rel=1e-3)


def test_keyhole_with_radius_half_the_spacing_is_the_u_turn_of_orchard_rows():
    kw = {"n_rows": 3, "row_length_m": 6.0, "row_spacing_m": 3.0}
    keyhole = reference_from_shape("keyhole_rows", 0.5, turn_radius_m=1.5, **kw)
    u_turn = reference_from_shape("orchard_rows", 0.5, **kw)
    assert keyhole.length_m == pytest.approx(u_turn.length_m, rel=1e-6)  # chords differ
    np.testing.assert_allclose(keyhole.points, u_turn.points, atol=1e-6)


def test_keyhole_rejects_a_radius_that_fits_between_the_rows():
    with pytest.raises(
        InvalidReferenceError, match="keyhole_rows.turn_radius_m = 1.*>= row_spacing_m / 2 = 1.5"
    ):
        shape_waypoints(
            "keyhole_rows", n_rows=2, row_length_m=5.0, row_spacing_m=3.0, turn_radius_m=1.0
        )


def test_slalom_arcs_closed_form():
    alpha, r = slalom_arcs(3.0, 0.5)
    assert 2 * r * math.sin(alpha) == pytest.approx(3.0)  # chord between inflections
    assert r * (1 - math.cos(alpha)) == pytest.approx(0.5)  # sagitta = amplitude


@pytest.mark.parametrize("n_gates", [2, 5, 6])
def test_slalom_passes_its_gates(n_gates):
    s, amp, lead = 3.0, 0.6, 1.5
    pts = shape_waypoints(
        "slalom",
        n_gates=n_gates,
        gate_spacing_m=s,
        amplitude_m=amp,
        lead_m=lead,
        point_spacing_m=0.01,
    )
    alpha, r = slalom_arcs(s, amp)
    assert pts[-1, 0] == pytest.approx(2 * lead + (n_gates - 1) * s, abs=1e-9)
    # gate k at x = lead + k s, alternately on the lead-in's line and 2 A to its left
    for k in range(n_gates):
        x_gate = lead + k * s
        near = np.abs(pts[:, 0] - x_gate) < 0.02
        expected = 0.0 if k % 2 == 0 else 2 * amp
        assert pts[near, 1] == pytest.approx(expected, abs=1e-3)
    weave = (pts[:, 0] > lead + 0.05) & (pts[:, 0] < lead + (n_gates - 1) * s - 0.05)
    assert pts[weave, 1].min() >= -1e-9 and pts[weave, 1].max() <= 2 * amp + 1e-9
    k = np.abs(curvature(pts))
    np.testing.assert_allclose(
        k[weave][10:-10][np.abs(pts[weave][10:-10, 1] - amp) > 0.02], 1 / r, rtol=5e-3
    )
    th = headings(pts)  # of chords 0.01 m long: within 0.01 / r of the arcs' tangents
    assert np.abs(th).max() == pytest.approx(alpha, abs=0.01 / r)
    assert th[-1] == pytest.approx(0.0, abs=1e-9)


def test_slalom_right_first_is_the_mirror_image():
    kw = {"n_gates": 4, "gate_spacing_m": 2.5, "amplitude_m": 0.4}
    left = shape_waypoints("slalom", **kw)
    right = shape_waypoints("slalom", first_turn="right", **kw)
    np.testing.assert_allclose(right, left * [1.0, -1.0], atol=1e-12)


def test_slalom_rejects_amplitude_beyond_half_the_gate_spacing():
    with pytest.raises(InvalidReferenceError, match="slalom.amplitude_m"):
        shape_waypoints("slalom", n_gates=3, gate_spacing_m=2.0, amplitude_m=1.5)
    with pytest.raises(InvalidReferenceError, match="slalom.n_gates"):
        shape_waypoints("slalom", n_gates=1, gate_spacing_m=2.0, amplitude_m=0.5)


@pytest.mark.parametrize("laps,direction", [(1, "left"), (2, "right")])
def test_corner_loop_closes_with_quarter_circle_corners(laps, direction):
    length, width, r = 8.0, 4.0, 0.8
    kw = {
        "length_m": length,
        "width_m": width,
        "corner_radius_m": r,
        "laps": laps,
        "direction": direction,
    }
    pts = shape_waypoints("corner_loop", point_spacing_m=0.01, **kw)
    np.testing.assert_allclose(pts[-1], pts[0], atol=1e-9)  # a closed loop
    perimeter = 2 * (length + width) - 8 * r + 2 * math.pi * r
    assert reference_from_shape("corner_loop", 0.5, **kw).length_m == pytest.approx(
        laps * perimeter, rel=1e-4
    )
    side = 1.0 if direction == "left" else -1.0
    sag = r * (1 - math.cos(0.01 / r))
    assert pts[:, 0].min() == pytest.approx(-r, abs=sag)
    assert pts[:, 0].max() == pytest.approx(length - r, abs=sag)
    assert (side * pts[:, 1]).max() == pytest.approx(width, abs=1e-9)
    th = headings(pts)
    # chords 0.01 m long: the last one's heading is 0.005 / r short of the tangent
    assert th[-1] - th[0] == pytest.approx(side * 2 * math.pi * laps, abs=0.01 / r)
    # the corners are quarter circles of radius r round the block's inner corners
    inner = np.array(
        [[length - 2 * r, r], [length - 2 * r, width - r], [0.0, width - r], [0.0, r]]
    ) * [1.0, side]
    y = side * pts[:, 1]
    corner_pts = pts[
        ((pts[:, 0] < 0.0) | (pts[:, 0] > length - 2 * r)) & ((y < r) | (y > width - r))
    ]
    dist = np.abs(np.linalg.norm(corner_pts[:, None] - inner[None], axis=2) - r).min(axis=1)
    assert corner_pts.size and dist.max() < 1e-9


def test_corner_loop_with_full_radius_has_no_straight_on_the_short_sides():
    pts = shape_waypoints("corner_loop", length_m=6.0, width_m=2.0, corner_radius_m=1.0)
    assert len(pts) == len(np.unique(np.round(pts, 9), axis=0)) + 1  # only the closing point
    with pytest.raises(InvalidReferenceError, match="corner_loop.corner_radius_m"):
        shape_waypoints("corner_loop", length_m=6.0, width_m=2.0, corner_radius_m=1.2)
