"""A runtime speed limit (Nav2's setSpeedLimit): the commands stay below it, the turn is kept,
it can be lifted, and it survives reset and a new path."""

from __future__ import annotations

import numpy as np
import pytest

from fakeclock import FakeClock
from trackmpc.control.registry import build_controller
from trackmpc.errors import InvalidParameterError
from trackmpc.scenario.run import run


def _limited(name: str, limit: float | None):
    def factory(context):
        controller = build_controller(name, context)
        controller.set_speed_limit(limit)
        return controller

    return factory


@pytest.mark.parametrize("name", ["adaptive", "kanayama"])
def test_commands_stay_below_the_limit_and_keep_the_turn(name):
    free = run("paper-sim", controller=name, duration_s=20.0, clock=FakeClock())
    slow = run("paper-sim", controller=_limited(name, 0.15), duration_s=20.0, clock=FakeClock())
    u_free = np.stack([free.log["cmd_v_sl_mps"], free.log["cmd_v_sr_mps"]], axis=1)
    u_slow = np.stack([slow.log["cmd_v_sl_mps"], slow.log["cmd_v_sr_mps"]], axis=1)
    assert np.abs(u_free).max() > 0.25  # the unlimited run is faster than the limit
    assert np.abs(u_slow).max() <= 0.15 + 1e-12
    assert slow.log.end_reason == "completed"
    assert set(slow.log["status"]) <= {"ok", "end_of_path", "stopping", "stopped"} | set(
        free.log["status"]
    )


def test_the_limit_is_validated_lifted_and_kept_across_reset():
    result = run("paper-sim", controller="adaptive", duration_s=0.2, clock=FakeClock())
    from trackmpc.scenario.run import make_controller, prepare

    setup = prepare("paper-sim")[1]
    controller = make_controller(setup, "adaptive", FakeClock())
    assert controller.speed_limit_mps is None
    controller.set_speed_limit(0.3)
    controller.reset()
    controller.set_reference(setup.reference)
    assert controller.speed_limit_mps == 0.3
    controller.set_speed_limit(None)
    assert controller.speed_limit_mps is None
    for bad in (0.0, -1.0, float("nan"), float("inf"), "fast"):
        with pytest.raises(InvalidParameterError, match="speed limit"):
            controller.set_speed_limit(bad)  # type: ignore[arg-type]
    assert result.log.end_reason == "completed"
