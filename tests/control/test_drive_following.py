"""The NMPC law's drive-saturation flag (trackmpc.control.nmpc.drive_following)."""

import math

import numpy as np
import pytest

from trackmpc.control.nmpc.drive_following import DriveFollowing


def _feed(monitor, commands, encoders):
    return [monitor.update(np.asarray(u), np.asarray(v)) for u, v in zip(commands, encoders)]


def test_a_track_trailing_its_command_over_the_whole_window_is_saturated():
    """The flag rises on the step that fills the window and stays while the mean gap of a track
    (here the left one, 0.25 m/s behind) exceeds the threshold."""
    monitor = DriveFollowing(0.2, 4)
    u = [0.5, 0.3]
    flags = _feed(monitor, [u] * 6, [[0.25, 0.3]] * 6)
    assert flags == [False, False, False, True, True, True]


@pytest.mark.parametrize(
    ("encoder", "saturated"),
    [
        ([0.32, 0.3], False),  # 0.18 m/s behind: below the 0.2 m/s threshold
        ([0.5, 0.05], True),  # the right track 0.25 behind
        ([0.9, 0.3], False),  # faster than commanded (downhill, back-driven): following
        ([-0.5, 0.3], False),  # as fast the other way: only magnitudes are compared
    ],
)
def test_the_gap_is_the_mean_shortfall_of_the_speed_magnitude(encoder, saturated):
    monitor = DriveFollowing(0.2, 3)
    assert _feed(monitor, [[0.5, 0.3]] * 3, [encoder] * 3)[-1] is saturated


def test_the_flag_follows_the_window_mean_not_single_steps():
    """One step 0.6 m/s behind among four on command is a 0.15 m/s mean: not saturated; two are
    0.3: saturated; the flag falls once the window has moved past them."""
    monitor = DriveFollowing(0.2, 4)
    u = [0.6, 0.6]
    on, off = [0.6, 0.6], [0.0, 0.6]
    assert _feed(monitor, [u] * 4, [on, on, on, off])[-1] is False
    assert monitor.update(np.array(u), np.array(off)) is True
    assert _feed(monitor, [u] * 3, [on] * 3) == [True, True, False]


def test_unknown_encoder_speeds_leave_the_flag_and_the_window_as_they_were():
    monitor = DriveFollowing(0.2, 2)
    u = np.array([0.5, 0.5])
    _feed(monitor, [u] * 2, [[0.1, 0.5]] * 2)
    assert monitor.saturated
    assert monitor.update(u, np.array([math.nan, 0.5])) is True
    assert monitor.update(np.array([math.inf, 0.5]), np.array([0.5, 0.5])) is True
    monitor.reset()
    assert not monitor.saturated
    assert monitor.update(u, np.array([0.1, 0.5])) is False  # the window starts again
