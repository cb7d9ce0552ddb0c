"""Everything one closed-loop run needs, built: :class:`SimulationSetup`.

A scenario file (:mod:`trackmpc.scenario.spec`) is validated and turned into a setup; the loop
(:mod:`trackmpc.sim.simulate`) runs a setup and never sees the YAML schema.  A setup is plain
data (frozen): the same setup can be run with any controller, any number of times.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from trackmpc.control.registry import ControllerChoice
from trackmpc.model.limits import InputLimits
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference
from trackmpc.sim.actuators import ActuatorConfig
from trackmpc.sim.base import Plant
from trackmpc.sim.sensors import SensorConfig
from trackmpc.terrain import Terrain

__all__ = ["SimulationSetup"]


@dataclass(frozen=True, kw_only=True)
class SimulationSetup:
    """A built scenario, ready for :func:`trackmpc.scenario.run.run_setup`.

    Attributes
    ----------
    name : str
        Scenario name (log file names, tables).
    seed : int
        Seed of every random draw of the run (sensor noise; NumPy ``SeedSequence``).
    vehicle : VehicleParams
        The true vehicle, payload included (the plant's and the actuators').
    controller_vehicle : VehicleParams
        What the controller knows of the vehicle (nominal geometry, no payload).
    terrain : Terrain
    reference : Reference
    plant : Plant
    actuators : ActuatorConfig
    sensors : SensorConfig
    duration_s : float
        Simulated time (s).
    start_pose : tuple of 3 float
        Initial ``[x, y, theta]`` of the vehicle (m, m, rad).
    limits : InputLimits
        Amplitude and increment limits in force (the controllers are built with them).
    controller : ControllerChoice
        The scenario's controller.
    controller_common : mapping
        The controller settings of the scenario that apply to any variant run on it (the
        supervisor's and, for the NMPC presets, the NMPC's); see :meth:`choice_for`.
    site_azimuth_deg : float
        Direction of the scenario's x axis in the global (east-north) frame, counter-clockwise
        from east (deg): only the ``global_*`` metrics depend on it
        (:mod:`trackmpc.sim.metrics`).
    spec : mapping
        The resolved scenario as JSON (run metadata).
    description : str
    warnings : tuple of str
        What the scenario asks that the vehicle cannot do as asked, found before the run
        (:func:`trackmpc.reference.feasibility.reference_findings`); every run's log carries
        them in its metadata's ``warnings``.
    """

    name: str
    seed: int
    vehicle: VehicleParams
    controller_vehicle: VehicleParams
    terrain: Terrain
    reference: Reference
    plant: Plant
    actuators: ActuatorConfig
    sensors: SensorConfig
    duration_s: float
    start_pose: tuple[float, float, float]
    limits: InputLimits = field(default_factory=InputLimits)
    controller: ControllerChoice = field(default_factory=lambda: ControllerChoice(name="improved"))
    controller_common: Mapping[str, Any] = field(default_factory=dict)
    site_azimuth_deg: float = 0.0
    spec: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    warnings: tuple[str, ...] = ()

    @property
    def period_s(self) -> float:
        """Control period (s): the controller vehicle's (Table 1: 100 ms)."""
        return self.controller_vehicle.control_period_s

    @property
    def payload_kg(self) -> float:
        """Payload mass of the true vehicle (kg)."""
        return self.vehicle.payload.mass_kg

    def choice_for(self, name: str) -> ControllerChoice:
        """The choice that runs controller ``name`` on this scenario.

        The scenario's own controller keeps its parameters; another one gets the scenario's
        common settings that its kind takes (:func:`trackmpc.control.registry.common_params`).
        """
        if name == self.controller.name:
            return self.controller
        from trackmpc.control.registry import common_params

        return ControllerChoice(name=name, params=common_params(name, self.controller_common))
