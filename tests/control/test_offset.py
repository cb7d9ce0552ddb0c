"""The offset integral in its two frames (trackmpc.control.nmpc.offset), against hand
computation."""

from __future__ import annotations

import math

import pytest

from trackmpc.control.nmpc.offset import LateralOffsetIntegrator, OffsetFrame


@pytest.mark.parametrize("frame", list(OffsetFrame))
def test_a_steady_error_builds_the_offset_that_cancels_it(frame):
    # vehicle 2 cm right of an eastbound path for 10 s at k_i = 0.1/s: s = 0.1 * 10 * 0.02
    integ = LateralOffsetIntegrator(0.1, 0.15, 0.3, frame)
    for _ in range(100):
        s = integ.update(-0.02, True, 0.1, 0.0)
    assert s == pytest.approx(0.02, rel=1e-12)


def test_after_a_u_turn_the_world_frame_flips_and_the_path_frame_keeps_its_sign():
    path = LateralOffsetIntegrator(0.1, 0.15, 0.3, OffsetFrame.PATH)
    world = LateralOffsetIntegrator(0.1, 0.15, 0.3, OffsetFrame.WORLD)
    for integ in (path, world):
        for _ in range(100):
            integ.update(-0.02, True, 0.1, 0.0)  # eastbound, pushed south (a cross-slope)
    # westbound on the next row, nothing integrated (float fixes): the shift to the left
    # of the westbound path is northwards for the path frame, southwards for the world frame
    assert path.update(0.0, False, 0.1, math.pi) == pytest.approx(0.02)
    assert world.update(0.0, False, 0.1, math.pi) == pytest.approx(-0.02)


def test_the_world_offset_is_limited_in_norm_and_reset_clears_it():
    integ = LateralOffsetIntegrator(1.0, 0.05, 10.0, OffsetFrame.WORLD)
    for _ in range(100):
        integ.update(-0.5, True, 0.1, 0.3)
    assert integ.update(0.0, False, 0.1, 0.3) == pytest.approx(0.05)
    assert integ.update(0.0, False, 0.1, 0.3 + math.pi / 2) == pytest.approx(0.0, abs=1e-12)
    integ.reset()
    assert integ.update(0.0, False, 0.1, 0.3) == 0.0
