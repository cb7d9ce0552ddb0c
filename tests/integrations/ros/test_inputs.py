"""The node's input assembly (no ROS needed): latest values, staleness, times, readiness."""

from __future__ import annotations

import math

import pytest

from trackmpc.errors import InvalidParameterError
from trackmpc.integrations.ros.inputs import Channel, InputAssembler
from trackmpc.interfaces import FixQuality

S = 1_000_000_000  # ns per s
POSE = {
    "x_m": 1.5,
    "y_m": -2.0,
    "z_m": 0.1,
    "fix_quality": FixQuality.RTK_FLOAT,
    "position_sigma_m": 0.12,
}


def _assembler(timeout_s=0.3):
    return InputAssembler(
        [Channel.POSE, Channel.HEADING, Channel.ATTITUDE, Channel.ENCODERS], timeout_s
    )


def _put_all(a, t_ns, stamp_ns=None):
    a.put(Channel.POSE, POSE, t_ns, stamp_ns)
    a.put(Channel.HEADING, {"theta_rad": 0.7}, t_ns)
    a.put(Channel.ATTITUDE, {"pitch_rad": 0.02, "roll_rad": -0.03}, t_ns, stamp_ns)
    a.put(Channel.ENCODERS, {"v_sl_mps": 0.31, "v_sr_mps": 0.35}, t_ns, stamp_ns)


def test_fresh_inputs_give_their_values_and_the_pose_stamp_as_time():
    a = _assembler()
    assert not a.ready()
    with pytest.raises(InvalidParameterError):
        a.assemble(10 * S)
    _put_all(a, 10 * S, stamp_ns=10 * S - 5_000_000)  # stamped 5 ms before receipt
    assert a.ready() and a.fresh()
    m = a.assemble(10 * S + 50_000_000).measurement
    assert (m.x_m, m.y_m, m.z_m, m.theta_rad) == (1.5, -2.0, 0.1, 0.7)
    assert (m.pitch_rad, m.roll_rad, m.v_sl_mps, m.v_sr_mps) == (0.02, -0.03, 0.31, 0.35)
    assert m.fix_quality is FixQuality.RTK_FLOAT and m.position_sigma_m == 0.12
    assert m.t_s == 0.0  # the first pose is the epoch
    assert not a.fresh()
    _put_all(a, 10 * S + 100_000_000, stamp_ns=10 * S + 95_000_000)
    assert a.assemble(10 * S + 150_000_000).measurement.t_s == pytest.approx(0.1, abs=1e-15)


def test_stale_channels_are_missing_and_time_runs_on():
    a = _assembler(timeout_s=0.3)
    _put_all(a, 10 * S, stamp_ns=10 * S)
    a.assemble(10 * S)
    a.put(Channel.ENCODERS, {"v_sl_mps": 0.2, "v_sr_mps": 0.2}, 10 * S + 400_000_000)
    out = a.assemble(10 * S + 400_000_000)
    m = out.measurement
    assert out.stale == ("pose", "heading", "attitude")
    assert all(math.isnan(v) for v in (m.x_m, m.y_m, m.theta_rad, m.pitch_rad, m.roll_rad))
    assert m.fix_quality is FixQuality.NONE and m.v_sl_mps == 0.2
    assert m.t_s == pytest.approx(0.4)  # the last stamp plus the time since its receipt
    assert out.missing_for_s == pytest.approx(0.4)
    assert out.ages_s["encoders"] == 0.0


def test_inputs_received_before_the_clock_started_count_from_the_first_step():
    """Simulated time: before the first /clock message the node's clock reads 0."""
    a = _assembler()
    _put_all(a, 0, stamp_ns=1 * S)  # stamped by the simulator at T0 = 1 s
    out = a.assemble(1 * S)
    assert out.stale == () and out.measurement.t_s == 0.0 and out.missing_for_s == 0.0


def test_unknown_fields_and_missing_pose_are_rejected():
    with pytest.raises(InvalidParameterError, match="pose"):
        InputAssembler([Channel.HEADING], 0.3)
    with pytest.raises(InvalidParameterError, match="heading"):
        _assembler().put(Channel.HEADING, {"x_m": 1.0}, S)
