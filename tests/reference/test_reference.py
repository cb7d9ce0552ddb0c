"""Tests of trackmpc.reference against closed forms (circles, lines, sines, planes)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import (
    InvalidReferenceError,
    Reference,
    ReferenceSample,
    ReferenceShape,
    TurnDirection,
    reference_from_shape,
    shape_waypoints,
)
from trackmpc.terrain import AttitudeMethod, PlaneTerrain

#: The look-up and geometry tests use a constant speed (no start/stop ramps).
CONSTANT_SPEED = {"start_at_rest": False, "stop_at_rest": False}


def interior(ref: Reference, margin_m: float) -> np.ndarray:
    return (ref.s_m > margin_m) & (ref.s_m < ref.length_m - margin_m)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index ranges of the True runs of a boolean array."""
    edges = np.diff(np.concatenate(([0], mask.astype(int), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


# ---------------------------------------------------------------- geometry


def test_circle_curvature_heading_rate_and_time():
    radius, speed = 4.0, 0.8
    ref = reference_from_shape("circle", speed, radius_m=radius, **CONSTANT_SPEED)
    assert ref.length_m == pytest.approx(2 * math.pi * radius, rel=1e-4)
    away = interior(ref, 0.5)
    np.testing.assert_allclose(ref.curvature_per_m[away], 1 / radius, rtol=1e-3)
    np.testing.assert_allclose(ref.t_s, ref.s_m / speed, rtol=0, atol=1e-9)
    assert ref.duration_s == pytest.approx(ref.length_m / speed)
    # heading grows at v / R in time and is unwrapped past pi
    t = np.linspace(1.0, ref.duration_s - 1.0, 50)
    theta = ref.sample(t).theta_rad
    np.testing.assert_allclose(np.diff(theta) / np.diff(t), speed / radius, rtol=1e-3)
    assert ref.theta_rad[-1] == pytest.approx(2 * math.pi, abs=1e-3)
    np.testing.assert_allclose(
        np.hypot(ref.points[:, 0], ref.points[:, 1] - radius), radius, atol=1e-6
    )


def test_straight_has_zero_curvature_and_constant_heading():
    ref = reference_from_shape(
        "straight", 1.2, length_m=25.0, heading_rad=0.7, origin_m=(3.0, -1.0)
    )
    np.testing.assert_allclose(ref.curvature_per_m, 0.0, atol=1e-9)
    np.testing.assert_allclose(ref.theta_rad, 0.7, atol=1e-12)
    assert ref.length_m == pytest.approx(25.0, abs=1e-9)
    np.testing.assert_allclose(ref.points[-1], [3 + 25 * math.cos(0.7), -1 + 25 * math.sin(0.7)])
    assert np.max(np.diff(ref.s_m)) <= 0.05 + 1e-12


def test_right_turns_have_negative_curvature():
    ref = reference_from_shape("arc", 1.0, radius_m=3.0, angle_rad=math.pi / 2, direction="right")
    np.testing.assert_allclose(ref.curvature_per_m[interior(ref, 0.3)], -1 / 3.0, rtol=1e-3)
    assert ref.theta_rad[-1] == pytest.approx(-math.pi / 2, abs=1e-5)
    np.testing.assert_allclose(ref.points[-1], [3.0, -3.0], atol=1e-9)


def test_figure_eight_curvature_changes_sign():
    radius = 5.0
    ref = reference_from_shape(ReferenceShape.FIGURE_EIGHT, 1.0, radius_m=radius)
    lap = 2 * math.pi * radius
    first = (ref.s_m > 0.5) & (ref.s_m < lap - 0.5)
    second = (ref.s_m > lap + 0.5) & (ref.s_m < 2 * lap - 0.5)
    np.testing.assert_allclose(ref.curvature_per_m[first], 1 / radius, rtol=1e-3)
    np.testing.assert_allclose(ref.curvature_per_m[second], -1 / radius, rtol=1e-3)


def test_s_curve_curvature_matches_closed_form():
    amp, length = 1.0, 12.0
    ref = reference_from_shape("s_curve", 1.0, amplitude_m=amp, length_m=length)
    x = ref.points[:, 0]
    np.testing.assert_allclose(ref.points[:, 1], amp * np.sin(2 * np.pi * x / length), atol=1e-6)
    k = 2 * np.pi / length
    exact = -amp * k**2 * np.sin(k * x) / (1 + (amp * k * np.cos(k * x)) ** 2) ** 1.5
    away = interior(ref, 0.5)
    np.testing.assert_allclose(ref.curvature_per_m[away], exact[away], atol=1e-3 * np.max(exact))


@pytest.mark.parametrize("n_rows", [1, 4])
def test_orchard_rows_straights_and_u_turns(n_rows):
    row, gap = 12.0, 2.4
    ref = reference_from_shape(
        "orchard_rows", 1.0, n_rows=n_rows, row_length_m=row, row_spacing_m=gap
    )
    k = ref.curvature_per_m
    straights = [r for r in runs(np.abs(k) < 1e-3) if ref.s_m[r[1] - 1] - ref.s_m[r[0]] > 1.0]
    assert len(straights) == n_rows
    for a, b in straights:
        assert ref.s_m[b - 1] - ref.s_m[a] == pytest.approx(row, abs=0.6)
    turn_k = 1 / (gap / 2)
    turns = [
        r
        for r in runs(np.abs(np.abs(k) - turn_k) < 1e-3 * turn_k)
        if ref.s_m[r[1] - 1] - ref.s_m[r[0]] > 1.0
    ]
    assert len(turns) == n_rows - 1
    signs = [np.sign(k[a]) for a, _ in turns]
    assert signs == [(-1.0) ** i for i in range(n_rows - 1)]  # serpentine: left, right, ...
    assert ref.length_m == pytest.approx(n_rows * row + (n_rows - 1) * math.pi * gap / 2, rel=1e-4)
    # row i lies at y = i * gap, driven alternately east and west
    end = ref.points[-1]
    assert end[1] == pytest.approx((n_rows - 1) * gap, abs=1e-9)
    assert end[0] == pytest.approx(row if n_rows % 2 else 0.0, abs=1e-9)


def test_orchard_rows_with_small_turn_radius_adds_headland_leg():
    pts = shape_waypoints(
        "orchard_rows",
        n_rows=2,
        row_length_m=5.0,
        row_spacing_m=3.0,
        turn_radius_m=1.0,
        first_turn="right",
    )
    assert np.max(pts[:, 0]) == pytest.approx(6.0, abs=1e-9)  # row end + radius
    np.testing.assert_allclose(pts[-1], [0.0, -3.0], atol=1e-9)


# ---------------------------------------------------------------- speed profile


def test_slowing_in_tight_curves_respects_lateral_accel():
    a_lat, a_long, v_d = 0.3, 0.4, 1.5
    ref = reference_from_shape(
        "orchard_rows",
        v_d,
        n_rows=3,
        row_length_m=15.0,
        row_spacing_m=2.0,
        max_lateral_accel_mps2=a_lat,
        max_longitudinal_accel_mps2=a_long,
        **CONSTANT_SPEED,
    )
    v, k = ref.speed_mps, ref.curvature_per_m
    assert np.all(v**2 * np.abs(k) <= a_lat * (1 + 1e-9))
    assert v.min() == pytest.approx(math.sqrt(a_lat * 1.0), rel=1e-2)  # turn radius 1 m
    assert v.max() == pytest.approx(v_d)  # full speed again mid-row
    accel = np.diff(v) / np.diff(ref.t_s)
    assert np.max(np.abs(accel)) <= a_long * (1 + 1e-6)
    np.testing.assert_allclose(np.diff(ref.t_s), 2 * np.diff(ref.s_m) / (v[1:] + v[:-1]))


def test_start_and_stop_at_rest_ramp_at_the_longitudinal_limit():
    a, v_d, length = 0.5, 0.4, 10.0
    ref = Reference.from_waypoints(
        [[0.0, 0.0], [length, 0.0]],
        v_d,
        start_at_rest=True,
        stop_at_rest=True,
        max_longitudinal_accel_mps2=a,
    )
    v, s = ref.speed_mps, ref.s_m
    assert v[0] == 0.0 and v[-1] == 0.0
    ramp = s <= v_d**2 / (2 * a)
    np.testing.assert_allclose(v[ramp], np.sqrt(2 * a * s[ramp]), rtol=1e-9)  # v = sqrt(2 a s)
    np.testing.assert_allclose(v[::-1][ramp], np.sqrt(2 * a * s[ramp]), rtol=1e-9, atol=1e-9)
    assert np.all(np.isfinite(ref.t_s)) and np.all(np.diff(ref.t_s) > 0)
    accel = np.diff(v) / np.diff(ref.t_s)
    assert np.max(np.abs(accel)) <= a * (1 + 1e-6)
    # the oracle: each ramp covers v^2/2a in v/a seconds instead of v/2a at v_d
    assert ref.duration_s == pytest.approx(length / v_d + 2 * v_d / (2 * a), abs=0.02)


def test_the_default_ramp_acceleration_is_half_the_increment_limited_rate():
    from trackmpc.model.limits import InputLimits
    from trackmpc.reference import (
        DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2,
        increment_limited_acceleration,
    )

    table2 = InputLimits()
    assert (
        DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2
        == increment_limited_acceleration(table2.max_increment_mps, 0.1)
        == 0.5
    )


def test_no_ramps_without_a_longitudinal_limit():
    ref = Reference.from_waypoints(
        [[0.0, 0.0], [5.0, 0.0]],
        0.4,
        start_at_rest=True,
        stop_at_rest=True,
        max_longitudinal_accel_mps2=None,
    )
    np.testing.assert_array_equal(ref.speed_mps, 0.4)


def test_constant_speed_without_limit():
    ref = reference_from_shape("circle", 0.7, radius_m=1.0, **CONSTANT_SPEED)
    np.testing.assert_array_equal(ref.speed_mps, 0.7)


# ---------------------------------------------------------------- look-ups


def test_horizon_returns_n_plus_one_samples_spaced_by_period():
    ref = reference_from_shape("circle", 1.0, radius_m=5.0, start_time_s=2.0, **CONSTANT_SPEED)
    hz = ref.horizon(3.0, 12, 0.1)
    assert len(hz) == 13 and hz.x_m.shape == (13,)
    np.testing.assert_allclose(hz.t_s, 3.0 + 0.1 * np.arange(13))
    np.testing.assert_allclose(np.diff(hz.s_m), 0.1, atol=1e-9)  # constant speed 1 m/s
    np.testing.assert_allclose(hz.s_m, 1.0 + 0.1 * np.arange(13), atol=1e-9)
    phi = hz.s_m / 5.0
    np.testing.assert_allclose(hz.x_m, 5 * np.sin(phi), atol=1e-4)
    np.testing.assert_allclose(hz.y_m, 5 - 5 * np.cos(phi), atol=1e-4)
    assert hz.pose.shape == (13, 3)


def test_sample_beyond_the_end_stops_at_the_final_point():
    ref = reference_from_shape("straight", 1.0, length_m=10.0, **CONSTANT_SPEED)
    end = ref.sample(np.array([ref.duration_s, ref.duration_s + 0.5, 1e6]))
    np.testing.assert_allclose(end.x_m, 10.0, atol=1e-9)
    np.testing.assert_allclose(end.s_m, 10.0, atol=1e-9)
    np.testing.assert_array_equal(end.speed_mps, [1.0, 0.0, 0.0])
    before = ref.sample(-1.0)
    assert before.x_m == 0.0 and before.speed_mps == 0.0
    mid = ref.sample(4.25)
    assert isinstance(float(mid.x_m), float) and mid.x_m == pytest.approx(4.25)


def test_sample_at_s_and_multidimensional_times():
    ref = reference_from_shape("straight", 2.0, length_m=10.0, **CONSTANT_SPEED)
    at = ref.sample_at_s([0.0, 5.0, 99.0])
    np.testing.assert_allclose(at.t_s, [0.0, 2.5, 5.0])
    np.testing.assert_allclose(at.x_m, [0.0, 5.0, 10.0])
    assert ref.sample(np.ones((2, 3))).x_m.shape == (2, 3)


# ---------------------------------------------------------------- projection


def test_project_recovers_known_offsets_on_a_straight():
    ref = reference_from_shape("straight", 1.0, length_m=20.0)
    s, cross, j = ref.project(7.3, 0.3)
    assert (s, cross) == pytest.approx((7.3, 0.3), abs=1e-9)
    assert isinstance(j, int) and ref.points[j, 0] <= 7.3 <= ref.points[j + 1, 0]
    s, cross, j = ref.project(7.3, -0.3, s_hint_m=7.0, window_m=1.0)
    assert (s, cross) == pytest.approx((7.3, -0.3), abs=1e-9)
    assert ref.points[j, 0] <= 7.3 <= ref.points[j + 1, 0]
    x = np.linspace(0.5, 19.5, 40)
    s, cross, _ = ref.project(x, 0.25 * np.sin(x))
    np.testing.assert_allclose(s, x, atol=1e-9)
    np.testing.assert_allclose(cross, 0.25 * np.sin(x), atol=1e-9)
    s, cross, _ = ref.project(-2.0, 0.4)  # before the start: clamped to s = 0
    assert (s, cross) == pytest.approx((0.0, 0.4))


def test_project_on_circle_and_hint_resolves_crossing():
    radius = 3.0
    ref = reference_from_shape("circle", 1.0, radius_m=radius)
    phi = np.array([0.3, 1.5, 3.0, 4.4])
    r = np.array([radius - 0.2, radius + 0.1, radius - 0.05, radius + 0.3])
    s, cross, _ = ref.project(r * np.sin(phi), radius - r * np.cos(phi))
    # on the polyline (spacing h) the foot of an off-path point shifts along a chord by up to
    # (h / 2) |R - r| / R, here < 3 mm
    np.testing.assert_allclose(s, radius * phi, atol=3e-3)
    # inside a left turn = left; chords sit inside the arc by at most the sagitta h^2 / (8 R)
    np.testing.assert_allclose(cross, radius - r, atol=0.05**2 / (8 * radius) + 1e-9)
    # the figure-eight crosses itself at the origin: the hint picks the branch
    eight = reference_from_shape("figure_eight", 1.0, radius_m=radius)
    lap = 2 * math.pi * radius
    s_late, _, _ = eight.project(0.01, 0.0, s_hint_m=lap, window_m=1.0)
    s_early, _, _ = eight.project(0.01, 0.0, s_hint_m=0.0, window_m=1.0)
    assert s_late == pytest.approx(lap + 0.01, abs=1e-3)
    assert s_early == pytest.approx(0.01, abs=1e-3)


# ---------------------------------------------------------------- 3-D and terrain


def test_three_d_waypoints_keep_z():
    wp = np.array([[0, 0, 1.0], [5, 0, 1.5], [10, 2, 2.0], [15, 2, 2.5]])
    ref = Reference.from_waypoints(wp, 1.0)
    s, _, _ = ref.project(wp[:, 0], wp[:, 1])
    np.testing.assert_allclose(ref.sample_at_s(s).z_m, wp[:, 2], atol=1e-4)
    np.testing.assert_array_equal(ref.pitch_rad, 0.0)
    line = Reference.from_waypoints([[0, 0, 0], [10, 0, 2]], 1.0)
    np.testing.assert_allclose(line.z_m, 0.2 * line.points[:, 0], atol=1e-12)


@pytest.mark.parametrize("method", list(AttitudeMethod))
def test_terrain_preview_on_plane_matches_analytic(method):
    sx, sy = 0.1, -0.06
    plane = PlaneTerrain(slope_x=sx, slope_y=sy, height_m=0.5)
    ref = reference_from_shape(
        "circle", 1.0, radius_m=4.0, terrain=plane, vehicle=VehicleParams(), attitude_method=method
    )
    th = ref.theta_rad
    u = sx * np.cos(th) + sy * np.sin(th)  # slope along the heading
    w = -sx * np.sin(th) + sy * np.cos(th)  # slope to the left
    np.testing.assert_allclose(ref.pitch_rad, -np.arctan(u), atol=1e-12)
    np.testing.assert_allclose(ref.roll_rad, np.arctan(w / np.sqrt(1 + u**2)), atol=1e-12)
    np.testing.assert_allclose(
        ref.z_m, plane.height(ref.points[:, 0], ref.points[:, 1]), atol=1e-12
    )
    # heading east on the circle's first point: uphill along X
    assert ref.pitch_rad[0] == pytest.approx(-math.atan(sx), abs=1e-6)
    assert ref.sample(0.0).pitch_rad == pytest.approx(ref.pitch_rad[0])


# ---------------------------------------------------------------- waypoint handling


def test_duplicate_waypoints_are_removed_and_smoothing_works():
    wp = [[0, 0], [0, 0], [5, 0], [5, 0], [10, 0]]
    ref = Reference.from_waypoints(wp, 1.0)
    assert ref.length_m == pytest.approx(10.0)
    rng = np.random.default_rng(0)
    x = np.linspace(0, 30, 61)
    noisy = np.column_stack((x, 0.05 * rng.standard_normal(61)))
    rough = Reference.from_waypoints(noisy, 1.0)
    smooth = Reference.from_waypoints(noisy, 1.0, smoothing=61 * 0.05**2)
    assert np.max(np.abs(smooth.curvature_per_m)) < 0.2 * np.max(np.abs(rough.curvature_per_m))


@pytest.mark.parametrize(
    "waypoints, speed, words",
    [
        ([[0.0, 0.0]], 1.0, ["fewer than two distinct", "zero total length"]),
        ([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]], 1.0, ["fewer than two distinct"]),
        ([[0.0, 0.0], [np.nan, 1.0], [2.0, 2.0]], 1.0, ["waypoints", "rows [1]", "NaN or inf"]),
        ([[0.0, 0.0], [1.0, np.inf]], 1.0, ["NaN or inf"]),
        (np.zeros((4, 5)), 1.0, ["shape (4, 5)", "(N, 2)", "(N, 3)"]),
        ([1.0, 2.0, 3.0], 1.0, ["shape (3,)"]),
        ([["a", "b"], ["c", "d"]], 1.0, ["numeric"]),
        ([[0.0, 0.0], [1.0, 0.0]], 0.0, ["speed_mps", "> 0"]),
        ([[0.0, 0.0], [1.0, 0.0]], -1.0, ["speed_mps"]),
        ([[0.0, 0.0], [1.0, 0.0]], math.nan, ["speed_mps", "finite"]),
    ],
)
def test_bad_waypoints_rejected_with_clear_messages(waypoints, speed, words):
    with pytest.raises(InvalidReferenceError) as info:
        Reference.from_waypoints(waypoints, speed)
    assert isinstance(info.value, ValueError)
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: reference_from_shape("spiral", 1.0), ["spiral", "straight", "orchard_rows"]),
        (lambda: reference_from_shape("circle", 1.0, radius=2.0), ["radius", "radius_m"]),
        (lambda: reference_from_shape("arc", 1.0, radius_m=2.0), ["missing", "angle_rad"]),
        (lambda: reference_from_shape("circle", 1.0, radius_m=-2.0), ["radius_m", "> 0"]),
        (
            lambda: reference_from_shape("arc", 1.0, radius_m=2.0, angle_rad=1.0, direction="up"),
            ["direction", "one of left, right"],
        ),
        (
            lambda: reference_from_shape(
                "orchard_rows", 1.0, n_rows=0, row_length_m=5.0, row_spacing_m=2.0
            ),
            ["n_rows", "integer >= 1"],
        ),
        (
            lambda: reference_from_shape(
                "orchard_rows",
                1.0,
                n_rows=2,
                row_length_m=5.0,
                row_spacing_m=2.0,
                turn_radius_m=1.5,
            ),
            ["turn_radius_m", "<="],
        ),
        (
            lambda: Reference.from_waypoints([[0, 0], [1, 0]], 1.0, sample_spacing_m=0.0),
            ["sample_spacing_m"],
        ),
        (
            lambda: Reference.from_waypoints([[0, 0], [1, 0]], 1.0, max_lateral_accel_mps2=0.0),
            ["max_lateral_accel_mps2"],
        ),
        (lambda: Reference.from_waypoints([[0, 0], [1, 0]], 1.0, terrain="hilly"), ["terrain"]),
        (
            lambda: reference_from_shape("straight", 1.0, length_m=3.0).horizon(0.0, -1, 0.1),
            ["n_steps"],
        ),
        (
            lambda: reference_from_shape("straight", 1.0, length_m=3.0).horizon(0.0, 5, 0.0),
            ["period_s"],
        ),
        (
            lambda: reference_from_shape("straight", 1.0, length_m=3.0).project(
                0.0, 0.0, window_m=1.0
            ),
            ["window_m", "s_hint_m"],
        ),
    ],
)
def test_bad_parameters_rejected_with_clear_messages(call, words):
    with pytest.raises(InvalidReferenceError) as info:
        call()
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize(
    "call, owner, name",
    [
        (
            lambda: Reference.from_waypoints([[0, 0], [1, 0]], "1.0"),
            "Reference.from_waypoints",
            "speed_mps",
        ),
        (
            lambda: Reference.from_waypoints([[0, 0], [1, 0]], 1.0, smoothing=-1.0),
            "Reference.from_waypoints",
            "smoothing",
        ),
        (
            lambda: Reference.from_waypoints([[0, 0], [1, 0]], 1.0, start_time_s=math.inf),
            "Reference.from_waypoints",
            "start_time_s",
        ),
        (
            lambda: shape_waypoints("straight", length_m=2.0, origin_m=(0.0,)),
            "shape_waypoints",
            "origin_m",
        ),
        (lambda: shape_waypoints("circle", radius_m=1.0, laps=True), "circle", "laps"),
        (
            lambda: shape_waypoints(
                "orchard_rows", n_rows=2.0, row_length_m=5.0, row_spacing_m=2.0
            ),
            "orchard_rows",
            "n_rows",
        ),
        (
            lambda: reference_from_shape("straight", 1.0, length_m=3.0).horizon(
                0.0, 2, np.array([0.1, 0.2])
            ),
            "Reference.horizon",
            "period_s",
        ),
        (
            lambda: reference_from_shape("straight", 1.0, length_m=3.0).project(
                1.0, 0.0, s_hint_m=1.0, window_m=0.0
            ),
            "Reference.project",
            "window_m",
        ),
        (
            lambda: reference_from_shape("straight", 1.0, length_m=3.0).project(
                1.0, 0.0, s_hint_m=1.0, window_m=math.nan
            ),
            "Reference.project",
            "window_m",
        ),
    ],
)
def test_parameter_errors_name_owner_and_field(call, owner, name):
    with pytest.raises(
        InvalidReferenceError, match=rf"^{owner}\.{name} = .+ is not allowed: it must be "
    ):
        call()


def test_turn_directions_are_an_enum_or_its_values():
    for turn in TurnDirection:
        by_member = shape_waypoints("arc", radius_m=2.0, angle_rad=1.0, direction=turn)
        np.testing.assert_array_equal(
            by_member, shape_waypoints("arc", radius_m=2.0, angle_rad=1.0, direction=turn.value)
        )
    right = shape_waypoints("circle", radius_m=2.0, direction="right")
    assert np.max(right[:, 1]) < 1e-9 < -np.min(right[:, 1])  # a right circle lies to the right


# ---------------------------------------------------------------- scalar and batched fast paths


def _fast_refs():
    return {
        "orchard": reference_from_shape(
            "orchard_rows",
            0.8,
            n_rows=3,
            row_length_m=20.0,
            row_spacing_m=3.0,
            max_lateral_accel_mps2=0.3,
            start_time_s=-4.0,
            terrain=PlaneTerrain(slope_x=0.05, slope_y=0.02),
        ),
        "figure_eight": reference_from_shape("figure_eight", 1.0, radius_m=3.0),
        "short": Reference.from_waypoints([[0.0, 0.0], [1.0, 0.5]], 0.5),
    }


FAST_REFS = _fast_refs()


COLUMNS = [f.name for f in dataclasses.fields(ReferenceSample)]


def _fields(sample: ReferenceSample) -> list[np.ndarray]:
    return [np.asarray(getattr(sample, name)) for name in COLUMNS]


def _assert_same_sample(fast: ReferenceSample, general: ReferenceSample) -> None:
    for name, a, b in zip(COLUMNS, _fields(fast), _fields(general)):
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_array_equal(a, b, err_msg=name)  # in fact the same arithmetic


@pytest.mark.parametrize("name", list(FAST_REFS))
def test_scalar_sample_equals_array_sample(name):
    ref = FAST_REFS[name]
    rng = np.random.default_rng(len(name))
    times = np.concatenate(
        (
            rng.uniform(ref.start_time_s - 2, ref.end_time_s + 2, 200),
            [ref.start_time_s, ref.end_time_s, ref.t_s[1], ref.t_s[-2]],
        )
    )
    for t in times:
        for query in (float(t), np.float64(t)):
            fast = ref.sample(query)
            assert all(isinstance(getattr(fast, n), np.float64) for n in COLUMNS)
            general = ref.sample(np.array([t]))
            _assert_same_sample(
                fast, ReferenceSample(**{n: getattr(general, n)[0] for n in COLUMNS})
            )
            _assert_same_sample(fast, ref.sample(np.asarray(t)))  # 0-d: the array path
    _assert_same_sample(ref.sample(3), ref.sample(np.asarray(3.0)))
    nan = ref.sample(math.nan)
    assert math.isnan(nan.x_m) and nan.t_s != nan.t_s


@pytest.mark.parametrize("name", list(FAST_REFS))
def test_scalar_sample_at_s_equals_array_lookup(name):
    ref = FAST_REFS[name]
    for s in np.linspace(-1.0, ref.length_m + 1.0, 101):
        _assert_same_sample(ref.sample_at_s(float(s)), ref.sample_at_s(np.asarray(s)))


@pytest.mark.parametrize("name", list(FAST_REFS))
def test_horizon_equals_sample_of_the_horizon_times(name):
    ref = FAST_REFS[name]
    rng = np.random.default_rng(7)
    starts = np.concatenate(
        (
            rng.uniform(ref.start_time_s - 3, ref.end_time_s + 1, 100),
            [ref.start_time_s, ref.end_time_s - 1.2, ref.end_time_s],
        )
    )
    for n_steps, period in ((12, 0.1), (0, 0.2), (30, 0.05), (12, 0.1)):
        for t0 in starts:
            hz = ref.horizon(float(t0), n_steps, period)
            assert len(hz) == n_steps + 1
            _assert_same_sample(hz, ref.sample(float(t0) + np.arange(n_steps + 1) * period))
    with pytest.raises(InvalidReferenceError, match="period_s"):
        ref.horizon(0.0, 12, 0.0)
    with pytest.raises(InvalidReferenceError, match="n_steps"):
        ref.horizon(0.0, -1, 0.1)
    _assert_same_sample(
        ref.horizon(0.0, 4, np.array([0.1])),  # unhashable period: still works
        ref.sample(np.arange(5) * 0.1),
    )


def test_sample_construction_shortcut_equals_dataclass():
    ref = FAST_REFS["orchard"]
    fast = ref.horizon(3.0, 5, 0.1)
    slow = ReferenceSample(**{n: getattr(fast, n) for n in COLUMNS})
    _assert_same_sample(fast, slow)
    assert repr(fast) == repr(slow) and fast.pose.shape == (6, 3)
    with pytest.raises(AttributeError):
        fast.x_m = 0.0  # still frozen


def _project_queries(ref: Reference, n: int, seed: int):
    rng = np.random.default_rng(seed)
    s_true = rng.uniform(-0.5, ref.length_m + 0.5, n)
    at = ref.sample_at_s(s_true)
    off = rng.normal(0.0, 0.3, n)
    x = at.x_m - off * np.sin(at.theta_rad) + np.where(s_true < 0, s_true, 0.0)
    y = at.y_m + off * np.cos(at.theta_rad)
    hint = s_true + rng.normal(0.0, 0.2, n)
    return x, y, hint


@pytest.mark.parametrize("window", [None, 1.0, 0.01, 50.0])
@pytest.mark.parametrize("name", list(FAST_REFS))
def test_scalar_project_with_hint_equals_vectorised(name, window):
    ref = FAST_REFS[name]
    x, y, hint = _project_queries(ref, 150, 3)
    s, cross, index = ref.project(x, y, s_hint_m=hint, window_m=window)
    for k in range(len(x)):
        fast = ref.project(float(x[k]), float(y[k]), s_hint_m=float(hint[k]), window_m=window)
        assert isinstance(fast[0], float) and isinstance(fast[2], int)
        general = ref.project(
            np.array([x[k]]), np.array([y[k]]), s_hint_m=np.array([hint[k]]), window_m=window
        )
        np.testing.assert_allclose(fast[:2], [general[0][0], general[1][0]], rtol=0, atol=1e-12)
        assert fast[2] == general[2][0] == index[k]
        np.testing.assert_allclose(fast[:2], [s[k], cross[k]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", list(FAST_REFS))
def test_scalar_global_project_equals_vectorised(name):
    ref = FAST_REFS[name]
    x, y, _ = _project_queries(ref, 150, 4)
    s, cross, index = ref.project(x, y)
    for k in range(len(x)):
        fast = ref.project(float(x[k]), float(y[k]))
        np.testing.assert_allclose(fast[:2], [s[k], cross[k]], rtol=0, atol=1e-12)
        assert fast[2] == index[k]
    with pytest.raises(InvalidReferenceError, match="window_m"):
        ref.project(1.0, 2.0, window_m=1.0)
    with pytest.raises(ValueError):  # as the general path: the KD-tree needs finite points
        ref.project(math.nan, 0.0)


def test_chunked_vectorised_project_equals_one_block():
    ref = FAST_REFS["orchard"]
    x, y, hint = _project_queries(ref, 1000, 5)  # > one chunk, last chunk partial
    hint[::97] += 30.0  # a few far-off hints widen one chunk's window span
    s, cross, index = ref.project(x, y, s_hint_m=hint)
    for k in range(len(x)):  # each point alone: its own window, no chunk
        alone = ref.project(x[k : k + 1], y[k : k + 1], s_hint_m=hint[k : k + 1])
        assert index[k] == alone[2][0]
        np.testing.assert_allclose((s[k], cross[k]), (alone[0][0], alone[1][0]), rtol=0, atol=1e-12)
    s2, _, i2 = ref.project(x.reshape(10, 100), y.reshape(10, 100), s_hint_m=hint.reshape(10, 100))
    assert s2.shape == i2.shape == (10, 100)
    np.testing.assert_array_equal(s2.ravel(), s)


def test_arc_length_at_is_the_samples_arc_length():
    ref = Reference.from_shape("orchard_rows", 0.4, n_rows=2, row_length_m=10.0, row_spacing_m=4.0)
    rng = np.random.default_rng(5)
    times = list(rng.uniform(-5.0, ref.end_time_s + 5.0, 500)) + [0.0, ref.end_time_s, -1.0]
    times += list(ref.t_s)  # the table's own knots: the segment choice at a tie
    times += [float(np.nextafter(t, np.inf)) for t in ref.t_s[::7]]
    for t in times:
        assert ref.arc_length_at(t) == float(ref.sample(t).s_m)
    assert ref.arc_length_at(np.float64(3.0)) == float(ref.sample(3.0).s_m)
