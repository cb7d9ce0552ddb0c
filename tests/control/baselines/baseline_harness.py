"""Helpers of the baseline tests: a constant-speed reference and an ideal closed loop."""

from __future__ import annotations

import numpy as np

from trackmpc import Measurement
from trackmpc.control.supervisor.screen import ScreenConfig
from trackmpc.model.kinematics import ICR, Integrator, discrete_step, wrap_angle
from trackmpc.reference import Reference

#: The closed-form oracles assume the first fix is used at once (the screen's start-up gate waits
#: for ``ScreenConfig.initial_fix_samples`` agreeing fixes, holding the vehicle meanwhile).
IMMEDIATE = ScreenConfig(initial_fix_samples=1)


def straight_reference(
    speed_mps: float = 0.4, length_m: float = 30.0, spacing_m: float = 0.05
) -> Reference:
    """A straight path along +X at constant speed from t = 0 (no start-up ramp)."""
    s = np.arange(0.0, length_m + 1e-9, spacing_m)
    n = s.size
    return Reference(
        t_s=s / speed_mps,
        s_m=s,
        x_m=s,
        y_m=np.zeros(n),
        theta_rad=np.zeros(n),
        curvature_per_m=np.zeros(n),
        speed_mps=np.full(n, speed_mps),
    )


def run_ideal(controller, steps: int, start_pose, start_u=(0.0, 0.0), substeps: int = 10):
    """Closed loop against the ideal-ICR kinematic plant (RK4, ``substeps`` per period), clean
    measurements; returns the poses at the measurement times (steps + 1, 3) and the commands."""
    period = controller.period_s
    icr = ICR.ideal(controller.vehicle.track_gauge_m)
    pose = np.asarray(start_pose, dtype=float)
    u = np.asarray(start_u, dtype=float)
    controller.reset(last_command=u)
    poses, commands = [pose.copy()], []
    for k in range(steps):
        m = Measurement(
            t_s=k * period,
            x_m=pose[0],
            y_m=pose[1],
            theta_rad=float(wrap_angle(pose[2])),
            v_sl_mps=u[0],
            v_sr_mps=u[1],
        )
        cmd = controller.step(m)
        commands.append(cmd)
        u = cmd.u
        for _ in range(substeps):
            pose = discrete_step(pose, u, icr, period / substeps, integrator=Integrator.RK4)
        poses.append(pose.copy())
    return np.array(poses), commands


def sampled_lateral_loop(
    speed_mps: float, gain_d: float, gain_psi: float, d0: float, steps: int, period_s: float = 0.1
) -> np.ndarray:
    """Oracle: the lateral offset ``d`` of the linearised sampled-data loop on a straight path.

    States ``(d, psi)`` (offset left of the path, heading error), ``d' = v psi``,
    ``psi' = omega`` with ``omega_k = -(gain_d d_k + gain_psi psi_k)`` held over each period
    (zero-order hold, exact discretisation by the matrix exponential).  Returns d at
    ``k = 0 .. steps``.
    """
    from scipy.linalg import expm

    a = np.array([[0.0, speed_mps, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    phi = expm(a * period_s)  # augmented [A B; 0 0]: [Ad Bd] in the top rows
    ad, bd = phi[:2, :2], phi[:2, 2]
    closed = ad - np.outer(bd, [gain_d, gain_psi])
    z = np.array([d0, 0.0])
    out = [z[0]]
    for _ in range(steps):
        z = closed @ z
        out.append(z[0])
    return np.array(out)


class TickClock:
    """A fake monotonic clock (each reading 1 us after the last): deadlines and step times that
    do not depend on the machine's load."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        self.t += 1e-6
        return self.t
