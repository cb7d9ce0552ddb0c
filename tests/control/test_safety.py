"""The measurement screen's helpers (trackmpc.control.supervisor.screen)."""

import math

import numpy as np
import pytest


def test_the_screens_mean_speed_of_two_floats_is_numpys_mean():
    from trackmpc.control.supervisor.screen import _mean_speed

    rng = np.random.default_rng(9)
    pairs = [rng.normal(0.0, 0.4, 2) for _ in range(2000)]
    pairs += [np.array([-0.0, -0.0]), np.array([0.0, -0.0]), np.array([1e300, -1e300])]
    for p in pairs:
        got, want = _mean_speed(p, None), float(np.mean(p))
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)
    assert _mean_speed(np.array([np.nan, 0.1]), np.array([0.2, 0.4])) == pytest.approx(0.3)
    assert math.isnan(_mean_speed(None, None))
