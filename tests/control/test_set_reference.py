"""A path update on a running controller, like Nav2's setPlan: every registered controller's
``set_reference`` keeps the slip estimate, the command being applied and the start-up state,
and the vehicle then drives the new path."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run_closed_loop
from fakeclock import FakeClock
from trackmpc.control.registry import ControllerContext, build_controller, controller_names
from trackmpc.errors import InvalidParameterError, InvalidReferenceError
from trackmpc.interfaces import Status
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference

VEH = VehicleParams()
K_PLANT = np.array([0.02, 0.01, 0.03, -0.01, 0.01, 0.0])  # a plant with some slip (Eq. 5)
LIMITS_INC = 0.1  # Table 2's increment limit (m/s per step)


def _build(name, reference):
    context = ControllerContext(vehicle=VEH, reference=reference, clock=FakeClock())
    return build_controller(name, context)


@pytest.mark.parametrize("name", sorted(controller_names()))
def test_a_new_path_keeps_the_estimate_the_command_and_the_start_up_state(name):
    first = Reference.from_shape("circle", 0.4, radius_m=3.0, laps=1.0)  # turning: k moves
    controller = _build(name, first)
    first_leg = run_closed_loop(controller, K_PLANT, steps=80)
    before, pose, u = first_leg["cmd"], first_leg["pose"][-1], first_leg["u"][-1]
    assert before[-1].status is Status.OK and np.max(np.abs(u)) > 0.2  # moving, tracking
    k = controller.slip_k.copy()
    if controller.estimator is not None:
        assert np.any(k != 0.0)  # an estimate worth keeping
    # the new path starts where the vehicle is, along its heading, and turns the other way: an
    # updated plan, not a restart
    c, s_ = np.cos(pose[2]), np.sin(pose[2])
    local = np.array([[0.0, 0.0], [2.0, 0.0], [3.5, -0.5], [4.5, -2.0], [4.5, -4.0]])
    world = pose[:2] + local @ np.array([[c, s_], [-s_, c]])
    second = Reference.from_waypoints(world, 0.4, start_at_rest=False)
    controller.set_reference(second)
    np.testing.assert_array_equal(controller.slip_k, k)  # the estimate is kept
    assert controller.reference is second
    steps = int(second.duration_s / 0.1) + 40
    second_leg = run_closed_loop(controller, K_PLANT, steps=steps, continue_from=first_leg)
    after, pose = second_leg["cmd"], second_leg["pose"][-1]
    # no second start-up: the next command goes on from the applied one, within the limits
    assert after[0].status is not Status.STOPPED
    assert np.max(np.abs(after[0].u - u)) <= LIMITS_INC + 1e-12
    increments = np.abs(np.diff(np.array([c.u for c in after]), axis=0))
    assert np.max(increments) <= LIMITS_INC + 1e-12
    assert "reference_replaced" in after[0].faults
    end = second.points[-1]
    assert np.hypot(pose[0] - end[0], pose[1] - end[1]) < 0.35  # it drove the new path


def test_a_path_that_starts_far_away_is_taken_like_a_new_start():
    first = Reference.from_shape("straight", 0.4, length_m=12.0)
    controller = _build("conventional", first)
    first_leg = run_closed_loop(controller, K_PLANT, steps=40)
    x = float(first_leg["pose"][-1][0])
    far = Reference.from_shape("straight", 0.4, length_m=6.0, origin_m=(x, 3.0))
    controller.set_reference(far)
    steps = int(far.duration_s / 0.1) + 200
    second_leg = run_closed_loop(controller, K_PLANT, steps=steps, continue_from=first_leg)
    after, pose = second_leg["cmd"], second_leg["pose"][-1]
    increments = np.abs(np.diff(np.array([c.u for c in after]), axis=0))
    assert np.max(increments) <= LIMITS_INC + 1e-12
    end = far.points[-1]
    assert np.hypot(pose[0] - end[0], pose[1] - end[1]) < 0.35


def test_a_bad_new_path_is_refused_and_the_old_one_kept():
    first = Reference.from_shape("straight", 0.4, length_m=12.0)
    controller = _build("improved", first)
    with pytest.raises(InvalidParameterError, match="reference = .* it must be a Reference"):
        controller.set_reference("straight")
    cusp = Reference.from_waypoints([[0.0, 0.0], [5.0, 0.0], [2.0, 0.0]], 0.4)
    with pytest.raises(InvalidReferenceError, match="cusp"):
        controller.set_reference(cusp)
    assert controller.reference is first
