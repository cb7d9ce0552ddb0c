"""What the ROS 2 nodes record and show: log rows and run metadata -- the in-process loop's, so
that the node's MCAP, the simulator node's MCAP and ``simulate --mcap`` have the same topics --
and the node's predicted path and reference window (``nav_msgs/Path`` dicts, one pose per
control period from the step's time).

The rows are :func:`trackmpc.sim.simulate.step_row`'s (every RunLog column).  The node has no
truth (NaN state, speeds and ICR; the MCAP then has no truth topics); the simulator node has no
controller internals (the command it received, status ``ok``).  The reference columns are the
reference at the same time since the first step, as in the in-process loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from trackmpc._version import __version__
from trackmpc.control.describe import describe
from trackmpc.interfaces import Command, Measurement
from trackmpc.io import ros_messages as msgs
from trackmpc.model.limits import InputLimits
from trackmpc.reference import Reference
from trackmpc.sim.base import PlantState
from trackmpc.sim.setup import SimulationSetup
from trackmpc.sim.simulate import metadata, step_row

__all__ = [
    "RemoteController",
    "node_metadata",
    "node_row",
    "predicted_path",
    "reference_window",
    "sim_metadata",
    "sim_row",
]

_NO_TRUTH = PlantState(**{f.name: math.nan for f in fields(PlantState)})
_NAN2, _NAN3 = np.full(2, math.nan), np.full(3, math.nan)


@dataclass(frozen=True)
class RemoteController:
    """Stands for the controller on the other side of the DDS in the simulator's metadata."""

    name: str
    limits: InputLimits


def node_row(
    t_s: float, measurement: Measurement, reference: Reference, command: Command
) -> dict[str, Any]:
    """The node's log row of one control step (no truth)."""
    ref = reference.sample(reference.start_time_s + t_s)
    return step_row(t_s, _NO_TRUTH, _NAN2, _NAN3, measurement, ref, command)


def sim_row(
    t_s: float,
    state: PlantState,
    speeds: np.ndarray,
    icr: np.ndarray,
    measurement: Measurement,
    reference: Reference,
    u: np.ndarray,
) -> dict[str, Any]:
    """The simulator node's log row: truth, what its sensors published, the command it got."""
    ref = reference.sample(reference.start_time_s + t_s)
    command = Command(v_sl_mps=float(u[0]), v_sr_mps=float(u[1]))
    return step_row(t_s, state, speeds, icr, measurement, ref, command)


def node_metadata(control: Any, controller: Any, end_reason: str, steps: int) -> dict[str, Any]:
    """Run metadata of the node's log (the scenario's, as ``simulate`` writes it, when the node
    was configured from one: replay needs its ``spec``)."""
    limits = control.limits
    if control.setup is not None and controller is not None:
        meta = metadata(control.setup, controller)
    else:
        meta = {
            "scenario": "",
            "variant": control.choice.name,
            "seed": "",
            "trackmpc_version": __version__,
            "max_speed_mps": limits.max_speed_mps,
            "max_increment_mps": limits.max_increment_mps,
            "period_s": control.period_s,
            "controller": describe(controller) if controller is not None else {},
        }
    meta.update(source="trackmpc ros-node", end_reason=end_reason, steps=int(steps))
    return meta


def sim_metadata(
    setup: SimulationSetup,
    controller_name: str,
    end_reason: str,
    steps: int,
    events: list[dict[str, Any]],
) -> dict[str, Any]:
    """Run metadata of the simulator node's log."""
    meta = metadata(setup, RemoteController(name=controller_name, limits=setup.limits))
    meta.update(
        source="trackmpc ros-sim", end_reason=end_reason, steps=int(steps), events=list(events)
    )
    return meta


def predicted_path(command: Command, now_ns: int, period_s: float, frame: str) -> dict[str, Any]:
    """The plan's predicted poses (``Command.predicted_poses``, planar: z = 0) as a Path."""
    period_ns = round(period_s * 1e9)
    poses = np.asarray(command.predicted_poses, dtype=float).reshape(-1, 3)
    return msgs.path(
        now_ns,
        [
            (now_ns + i * period_ns, msgs.pose(float(x), float(y), 0.0, float(theta)))
            for i, (x, y, theta) in enumerate(poses)
        ],
        frame=frame,
    )


def reference_window(
    reference: Reference, tau_s: float, steps: int, now_ns: int, period_s: float, frame: str
) -> dict[str, Any]:
    """The reference over ``steps`` control periods from the tracked time ``tau_s`` as a Path."""
    period_ns = round(period_s * 1e9)
    ref = reference.horizon(tau_s, steps, period_s)
    cols = [
        np.atleast_1d(c)
        for c in (ref.x_m, ref.y_m, ref.z_m, ref.theta_rad, ref.pitch_rad, ref.roll_rad)
    ]
    return msgs.path(
        now_ns,
        [
            (now_ns + i * period_ns, msgs.pose(*(float(c[i]) for c in cols)))
            for i in range(len(cols[0]))
        ],
        frame=frame,
    )
