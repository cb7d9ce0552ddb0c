"""Conversions at the ROS edge (no ROS needed): WGS-84 datum, fix quality, twist, Path -> Reference.

Oracles: the WGS-84 ellipsoid's own radii of curvature (a metre north / east at the datum is
1/M, 1/(N cos(lat)) radians), the ICR model's inverse (kinematics.track_speeds_for), and the
reference the simulator publishes (its own table) for the timed-path round trip.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.errors import InvalidParameterError, InvalidReferenceError
from trackmpc.integrations.ros.convert import (
    NAVSAT_STATUS,
    LocalFrame,
    fix_quality,
    ideal_twist,
    position_sigma,
    read_waypoints,
    reference_from_poses,
)
from trackmpc.interfaces import FixQuality
from trackmpc.model.kinematics import ICR, track_speeds_for
from trackmpc.reference import reference_from_shape

A_WGS84, F_WGS84 = 6378137.0, 1 / 298.257223563


def test_enu_matches_the_ellipsoid_radii_near_the_datum():
    lat0 = 30.0
    frame = LocalFrame(lat0, 120.0, 15.0)
    e2 = F_WGS84 * (2 - F_WGS84)
    s = math.sin(math.radians(lat0))
    meridian = A_WGS84 * (1 - e2) / (1 - e2 * s * s) ** 1.5  # M
    normal = A_WGS84 / math.sqrt(1 - e2 * s * s)  # N
    d = 1e-6  # rad: about 6 m
    east, north, up = frame.to_enu(lat0 + math.degrees(d), 120.0, 15.0)
    assert north == pytest.approx(meridian * d, rel=1e-5) and abs(east) < 1e-6
    east, north, up = frame.to_enu(lat0, 120.0 + math.degrees(d), 15.0)
    assert east == pytest.approx(normal * math.cos(math.radians(lat0)) * d, rel=1e-5)
    assert up < 0.0 and abs(up) < 1e-5  # the ellipsoid curves away below the tangent plane
    for point in [(1.2, -40.0, 0.3), (250.0, 300.0, -2.0)]:
        back = frame.to_enu(*frame.to_geodetic(*point))
        np.testing.assert_allclose(back, point, atol=1e-8)


def test_fix_quality_from_navsat_status_and_covariance():
    sigma = position_sigma(2, [0.01**2, 0, 0, 0, 0.01**2, 0, 0, 0, 0.0004])
    assert sigma == pytest.approx(0.01)
    assert math.isnan(position_sigma(0, [1.0] * 9))
    assert fix_quality(2, 0.01, 0.05) is FixQuality.RTK_FIXED
    assert fix_quality(2, math.nan, 0.05) is FixQuality.RTK_FIXED  # accuracy unknown
    assert fix_quality(2, 0.2, 0.05) is FixQuality.RTK_FLOAT
    assert fix_quality(1, 0.5, 0.05) is FixQuality.DGNSS
    assert fix_quality(0, 2.0, 0.05) is FixQuality.SINGLE
    assert fix_quality(-1, math.nan, 0.05) is FixQuality.NONE
    # the simulator's encoding reads back (RTK float needs its accuracy to be told apart)
    for quality, sigma in [
        (FixQuality.RTK_FIXED, 0.01),
        (FixQuality.RTK_FLOAT, 0.3),
        (FixQuality.DGNSS, 0.5),
        (FixQuality.SINGLE, 2.0),
        (FixQuality.NONE, math.nan),
    ]:
        assert fix_quality(NAVSAT_STATUS[quality], sigma, 0.05) is quality


def test_ideal_twist_is_inverted_by_a_differential_drive():
    gauge = 0.75
    for v_l, v_r in [(0.3, 0.5), (-0.2, 0.2), (0.4, 0.4)]:
        v_x, omega = ideal_twist(v_l, v_r, gauge)
        back = track_speeds_for(v_x, omega, ICR.ideal(gauge))
        np.testing.assert_allclose(back, (v_l, v_r), atol=1e-15)
        assert omega == pytest.approx((v_r - v_l) / gauge)


def _path_of(reference):
    positions = np.column_stack([reference.points, reference.z_m])
    orientations = np.column_stack([reference.theta_rad, reference.pitch_rad, reference.roll_rad])
    stamps = 1_000_000_000 + np.round(reference.t_s * 1e9).astype(np.int64)
    return positions, orientations, stamps


def test_timed_path_reproduces_the_published_reference():
    original = reference_from_shape(
        "orchard_rows", 0.4, n_rows=2, row_length_m=6.0, row_spacing_m=3.0
    )
    rebuilt = reference_from_poses(*_path_of(original), speed_mps=1.0)
    np.testing.assert_allclose(rebuilt.t_s, original.t_s, atol=1e-9)
    np.testing.assert_array_equal(rebuilt.s_m, original.s_m)  # cumulative chord both ways
    np.testing.assert_array_equal(rebuilt.curvature_per_m, original.curvature_per_m)  # Eq. 6
    np.testing.assert_allclose(rebuilt.theta_rad, original.theta_rad, atol=1e-12)
    # speed from the timing: the profile's, to the trapezoidal rule of its time stamps
    np.testing.assert_allclose(rebuilt.speed_mps, original.speed_mps, atol=0.02)
    assert rebuilt.duration_s == pytest.approx(original.duration_s, abs=1e-9)


def test_untimed_path_and_waypoint_file_use_the_speed(tmp_path):
    positions = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [10.0, 1.0, 0.0]])
    ref = reference_from_poses(positions, np.zeros((3, 3)), None, speed_mps=0.5)
    assert ref.speed_mps.max() == pytest.approx(0.5)
    assert ref.points[-1] == pytest.approx([10.0, 1.0])
    # unstamped poses (all zero stamps) and identity orientations: the same path
    same = reference_from_poses(positions, np.zeros((3, 3)), np.zeros(3, int), speed_mps=0.5)
    np.testing.assert_array_equal(same.t_s, ref.t_s)
    csv = tmp_path / "rows.csv"
    csv.write_text("# a row\nx,y\n0,0\n5,0\n10,1\n")
    np.testing.assert_array_equal(read_waypoints(csv), positions[:, :2])
    (tmp_path / "bad.csv").write_text("0,0\nfive,0\n")
    with pytest.raises(InvalidParameterError, match="reference_file"):
        read_waypoints(tmp_path / "bad.csv")
    with pytest.raises(InvalidReferenceError):
        reference_from_poses(np.zeros((3, 3)), np.zeros((3, 3)), None, speed_mps=0.5)
    with pytest.raises(InvalidReferenceError, match="finite"):
        reference_from_poses([[0, 0, 0], [1, math.nan, 0]], np.zeros((2, 3)), None, 0.5)
