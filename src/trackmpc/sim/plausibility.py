"""Plausibility of a simulated run: refuse set-ups the simulator cannot represent, watch runs.

A closed-loop run can fail silently, so two guards watch it.  Before the run,
:func:`check_setup` refuses a plant with track-soil forces whose drives cannot skid-steer on its
soil.  A pivot turn needs the yaw moment of the lateral shear resistance of both tracks (Wong,
*Theory of Ground Vehicles*, 4th ed., Sec. 7.2, uniform pressure)::

    M_turn  = 2 (c b L + (W / 2) tan(phi)) L / 4          W = m g (payload included)
    M_drive = 2 (T_rated / r) (B / 2)                    both drives at their rated torque

with cohesion c, friction angle phi, track width b, contact length L, gauge B and sprocket
radius r; a set-up with ``M_turn > MAX_TURNING_RATIO * M_drive`` is refused.  During the run,
:class:`PlausibilityMonitor`, fed every control period with the true state, the track speeds and
the command, checks means over the last ``window_s`` (1 s) and writes each finding as one line of
the log's ``metadata["warnings"]``:

* *moving against both commands*: both tracks commanded the same way (|mean| > 0.05 m/s) while
  the body moves the other way faster than 0.02 m/s;
* *track against its command*: a track commanded faster than 0.1 m/s one way runs faster than
  0.05 m/s the other way (a drive back-driven at its torque limit);
* *track far from its command*: a mean gap of more than ``far_from_command_mps`` (0.3 m/s);
* *energy blow-up*: the body's kinetic energy exceeds four times the larger of its energies at
  the top speed and the top pivot rate the speed limits allow (twice those speeds); the run is
  ended, ``end_reason = "implausible: ..."``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from trackmpc.errors import InvalidParameterError
from trackmpc.sim.base import PlantState
from trackmpc.sim.setup import SimulationSetup
from trackmpc.sim.soil import SoilParams

__all__ = ["MAX_TURNING_RATIO", "PlausibilityMonitor", "check_setup", "turning_ratio"]

#: Largest M_turn / M_drive a set-up may have (module docstring; measured limit 2.6-2.8).
MAX_TURNING_RATIO = 2.5
_GRAVITY_MPS2 = 9.81
#: Command magnitudes below these count as "no command" for the direction checks (m/s).
_MOVING_COMMAND_MPS = 0.05
_TRACK_COMMAND_MPS = 0.1
#: Speeds the other way that count as moving against a command (m/s).
_AGAINST_BODY_MPS = 0.02
_AGAINST_TRACK_MPS = 0.05
#: Kinetic energy beyond this multiple of the speed limits' ends the run.
_ENERGY_FACTOR = 4.0
_SIDES = ("left", "right")


def turning_ratio(setup: SimulationSetup) -> float | None:
    """M_turn / M_drive of the set-up (module docstring), or None for a plant without soil."""
    soil = getattr(setup.plant, "soil", None)
    if not isinstance(soil, SoilParams) or not getattr(setup.plant, "models_inertia", False):
        return None
    v = setup.vehicle
    weight = v.mass_properties().mass_kg * _GRAVITY_MPS2
    length = v.contact_length_m
    shear = soil.cohesion_pa * v.track_width_m * length + 0.5 * weight * soil.friction_coefficient
    m_turn = 2.0 * shear * length / 4.0
    torque = setup.actuators.rated_torque_nm or v.rated_torque_nm
    m_drive = 2.0 * (torque / v.sprocket_radius_m) * v.half_gauge_m
    return m_turn / m_drive


def check_setup(setup: SimulationSetup) -> None:
    """Refuse a set-up whose drives cannot skid-steer on its soil (module docstring).

    Raises
    ------
    InvalidParameterError
        Naming the soil, the two moments and what to change.
    """
    ratio = turning_ratio(setup)
    if ratio is None or ratio <= MAX_TURNING_RATIO:
        return
    # a ratio is only given for a plant with soil (turning_ratio)
    soil = cast(SoilParams, getattr(setup.plant, "soil", None))
    raise InvalidParameterError(
        f"SimulationSetup.plant = {setup.plant.kind} plant on soil {soil.name!r} is not allowed: "
        f"turning on it needs {ratio:.1f}x the yaw moment the drives give (c = "
        f"{soil.cohesion_pa / 1e3:g} kPa, {setup.payload_kg:g} kg payload), so the vehicle cannot "
        f"skid-steer and the simulator's drive-soil coupling gives implausible motion there; it "
        f"must be at most {MAX_TURNING_RATIO:g}x: choose a softer soil (compacted_orchard, "
        f"lete_sand, sandy_loam), a lighter payload or stronger drives"
    )


@dataclass
class _Episodes:
    """Runs of consecutive checks in which one condition held."""

    start_s: float | None = None
    peak: float = 0.0
    longest: tuple[float, float, float] = (-1.0, 0.0, 0.0)  # (duration, start, peak)
    count: int = 0

    def update(self, t_s: float, holds: bool, size: float) -> None:
        if holds:
            if self.start_s is None:
                self.start_s, self.peak = t_s, 0.0
            self.peak = max(self.peak, size)
            return
        self.close(t_s)

    def close(self, t_s: float) -> None:
        if self.start_s is None:
            return
        self.count += 1
        duration = t_s - self.start_s
        if duration > self.longest[0]:
            self.longest = (duration, self.start_s, self.peak)
        self.start_s = None


@dataclass
class PlausibilityMonitor:
    """Watches one run (module docstring); :meth:`observe` every control period.

    Parameters
    ----------
    setup : SimulationSetup
        Vehicle (mass, inertia, gauge), limits and control period of the run.
    window_s : float
        The checks use means over this window (s): a condition must last this long to count.
    far_from_command_mps : float
        Mean |track speed - command| that counts as "far" (m/s).
    """

    setup: SimulationSetup
    window_s: float = 1.0
    far_from_command_mps: float = 0.3
    _episodes: dict[str, _Episodes] = field(default_factory=dict, init=False, repr=False)
    _t_s: float = field(default=0.0, init=False, repr=False)

    def __post_init__(self) -> None:
        mass = self.setup.vehicle.mass_properties()
        top = self.setup.limits.max_speed_mps
        self._mass_kg, self._inertia = mass.mass_kg, mass.yaw_inertia_kgm2
        pivot_radps = top / self.setup.vehicle.half_gauge_m
        self._energy_limit_j = _ENERGY_FACTOR * max(
            self._kinetic(top, 0.0, 0.0), self._kinetic(0.0, 0.0, pivot_radps)
        )
        n = max(1, round(self.window_s / self.setup.period_s))
        # columns: u_l, u_r, v_l, v_r, v_x, |v_l - u_l|, |v_r - u_r|
        self._window: deque[np.ndarray] = deque(maxlen=n)

    def _kinetic(self, v_x: float, v_y: float, omega: float) -> float:
        return 0.5 * self._mass_kg * (v_x * v_x + v_y * v_y) + 0.5 * self._inertia * omega * omega

    def _episode(self, key: str) -> _Episodes:
        return self._episodes.setdefault(key, _Episodes())

    def observe(
        self, t_s: float, state: PlantState, track_speeds_mps: np.ndarray, command_mps: np.ndarray
    ) -> str | None:
        """Check the state at ``t_s`` reached under ``command_mps`` (m/s, shape (2,)) with the
        actual ``track_speeds_mps`` (shape (2,)); returns why the run must end, or None."""
        self._t_s = t_s
        energy = self._kinetic(state.v_x_mps, state.v_y_mps, state.omega_radps)
        if energy > self._energy_limit_j:
            return (
                f"energy blow-up at t = {t_s:.1f} s: kinetic energy {energy:.3g} J, more than "
                f"{_ENERGY_FACTOR:g}x the {self._energy_limit_j / _ENERGY_FACTOR:.3g} J the "
                "speed limits allow (the simulation diverged)"
            )
        u = np.asarray(command_mps, dtype=float)
        v = np.asarray(track_speeds_mps, dtype=float)
        self._window.append(np.concatenate([u, v, [state.v_x_mps], np.abs(v - u)]))
        if len(self._window) < (self._window.maxlen or 1):
            return None
        m = np.mean(self._window, axis=0)
        u, v, v_x, gap = m[0:2], m[2:4], m[4], m[5:7]
        same = np.sign(u[0]) == np.sign(u[1]) and min(abs(u[0]), abs(u[1])) > _MOVING_COMMAND_MPS
        backwards = float(-np.sign(u[0]) * v_x)
        self._episode("body").update(t_s, bool(same and backwards > _AGAINST_BODY_MPS), backwards)
        for i, side in enumerate(_SIDES):
            against = (
                abs(u[i]) > _TRACK_COMMAND_MPS
                and np.sign(v[i]) == -np.sign(u[i])
                and abs(v[i]) > _AGAINST_TRACK_MPS
            )
            self._episode(f"against-{side}").update(t_s, bool(against), float(abs(v[i])))
            self._episode(f"far-{side}").update(
                t_s, bool(gap[i] > self.far_from_command_mps), float(gap[i])
            )
        return None

    def warnings(self) -> list[str]:
        """The findings so far, one sentence each (episodes still open are closed now).

        Times name the whole episode: from the start of the first window in which the
        condition held to the end of the last.
        """
        for episodes in self._episodes.values():
            episodes.close(self._t_s)
        texts = []
        for key, episodes in self._episodes.items():
            if not episodes.count:
                continue
            duration, start, peak = episodes.longest
            when = (
                f"for {duration + self.window_s:.1f} s from t = "
                f"{max(start - self.window_s, 0.0):.1f} s"
                + (f" ({episodes.count} such episodes)" if episodes.count > 1 else "")
            )
            kind, _, side = key.partition("-")
            if kind == "body":
                texts.append(
                    f"moving against both track commands: the vehicle moved the other "
                    f"way at {peak:.2f} m/s (1-s mean) {when} (implausible unless on a "
                    "steep slope)"
                )
            elif kind == "against":
                texts.append(
                    f"{side} track ran against its command at {peak:.2f} m/s (1-s mean) "
                    f"{when} (a drive pushing forwards was driven backwards: "
                    "implausible)"
                )
            else:
                texts.append(
                    f"{side} track speed {peak:.2f} m/s (1-s mean) from its command "
                    f"{when} (the drive could not follow: torque or power limit, or "
                    "slip)"
                )
        return texts
