"""Vehicle parameters of the tracked platform (paper Table 1) and payload mass properties.

Frames (REP 103): body x forward, y left, z up, origin at the geometric centre of the
vehicle on the ground plane between the two contact patches.  The left track centre line lies at
y = +B/2, the right one at y = -B/2.

The bare vehicle is modelled as a homogeneous box of the overall dimensions (Table 1,
1.30 x 0.82 x 0.53 m) with its centre of gravity at the geometric centre, at height h = 0.25 m.
A payload is a point mass at ``position_m`` in the body frame.  The combined properties follow
from the first moment (centre of gravity) and the parallel-axis theorem (yaw inertia about the
combined centre of gravity)::

    m   = m_v + m_p
    r_G = (m_v r_v + m_p r_p) / m
    J_z = m_v (l^2 + w^2) / 12 + m_v |r_v - r_G|_xy^2 + m_p |r_p - r_G|_xy^2
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from trackmpc._validate import (
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
    InstanceOf,
    Real,
    Validated,
    Vector,
    param,
)
from trackmpc.errors import InvalidParameterError

__all__ = ["GRAVITY_MPS2", "InvalidParameterError", "MassProperties", "Payload", "VehicleParams"]

#: Gravitational acceleration used by every model in trackmpc (m/s^2).
GRAVITY_MPS2 = 9.81


@dataclass(frozen=True, kw_only=True)
class Payload(Validated):
    """A point-mass payload carried by the vehicle.

    Parameters
    ----------
    mass_kg : float
        Payload mass (kg), >= 0.  The paper's field tests use 0, 50 and 100 kg (Tables 4-6).
    position_m : tuple of 3 float
        Position of the payload's centre of gravity in the body frame (x forward, y left, z up),
        metres.  The default sits on the deck, centred, 0.45 m above the ground.
    """

    mass_kg: float = param(0.0, NON_NEGATIVE)
    position_m: tuple[float, float, float] = param((0.0, 0.0, 0.45), Vector(Real(), 3))


@dataclass(frozen=True, kw_only=True)
class MassProperties:
    """Mass properties of vehicle plus payload.

    Attributes
    ----------
    mass_kg : float
        Total mass (kg).
    yaw_inertia_kgm2 : float
        Yaw moment of inertia about the vertical axis through the combined CoG (kg m^2).
    cog_m : ndarray, shape (3,)
        Combined centre of gravity in the body frame (m); (c1-like x offset, c2-like y offset, h).
    """

    mass_kg: float
    yaw_inertia_kgm2: float
    cog_m: np.ndarray


@dataclass(frozen=True, kw_only=True)
class VehicleParams(Validated):
    """Geometry, drive and control parameters of the tracked vehicle (paper Table 1).

    All defaults are the values of Table 1 of Zeng et al. (2026).  Lengths in metres, mass in kg,
    power in W, torque in N m, electrical values in SI units.
    """

    mass_kg: float = param(220.0, POSITIVE)  # Table 1: weight 220 kg
    track_gauge_m: float = param(0.68, POSITIVE)  # Table 1: track centre distance B = 680 mm
    contact_length_m: float = param(0.95, POSITIVE)  # Table 1: contact length L = 950 mm
    track_width_m: float = param(0.15, POSITIVE)  # Table 1: track width b = 150 mm
    cog_height_m: float = param(0.25, POSITIVE)  # Table 1: centre-of-gravity height h = 250 mm
    sprocket_radius_m: float = param(0.11, POSITIVE)  # Table 1: drive wheel radius r = 110 mm
    max_power_w: float = param(1600.0, POSITIVE)  # Table 1: max. power 1600 W (wheel shaft)
    rated_torque_nm: float = param(60.0, POSITIVE)  # Table 1: rated torque 60 N m (wheel shaft)
    length_m: float = param(1.30, POSITIVE)  # Table 1: overall dimensions 1300 x 820 x 530 mm
    width_m: float = param(0.82, POSITIVE)
    height_m: float = param(0.53, POSITIVE)
    control_period_s: float = param(0.1, POSITIVE)  # Table 1: control cycle 100 ms
    motor_resistance_ohm: float = param(0.02, POSITIVE)  # Table 1: wire resistance
    motor_inductance_h: float = param(0.03e-3, POSITIVE)  # Table 1: line inductance 0.03 mH
    motor_inertia_kgm2: float = param(48e-4, POSITIVE)  # Table 1: motor moment of inertia
    motor_torque_constant_nm_per_a: float = param(0.25, POSITIVE)  # Table 1: torque constant
    motor_back_emf_v_per_krpm: float = param(23.5, POSITIVE)  # Table 1: back-EMF constant
    motor_rated_voltage_v: float = param(48.0, POSITIVE)  # Sec. 2.4.1: rated voltage 48 V
    # Body-frame position of the GNSS (position) antenna (m): Table 1 gives none; (0, 0, 0)
    # means the receiver reports the vehicle centre on the ground (an INS that did the lever-arm
    # correction).  A mast on a vehicle like Table 1's is about (0, 0, 1.0).
    gnss_antenna_m: tuple[float, float, float] = param((0.0, 0.0, 0.0), Vector(FINITE, 3))
    payload: Payload = param(constraint=InstanceOf(Payload), factory=Payload)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.track_width_m >= self.track_gauge_m:
            self._reject(
                "track_width_m",
                f"< track_gauge_m = {self.track_gauge_m} (the tracks would overlap)",
            )

    @property
    def half_gauge_m(self) -> float:
        """B/2, the lateral position of the left track centre line (m)."""
        return 0.5 * self.track_gauge_m

    def with_payload(
        self, mass_kg: float, position_m: tuple[float, float, float] | None = None
    ) -> VehicleParams:
        """Return a copy carrying the given payload (the bare vehicle is unchanged)."""
        payload = (
            Payload(mass_kg=mass_kg)
            if position_m is None
            else Payload(mass_kg=mass_kg, position_m=position_m)
        )
        return replace(self, payload=payload)

    def mass_properties(self) -> MassProperties:
        """Total mass, yaw inertia about the combined CoG and CoG position (see module
        docstring)."""
        m_v = self.mass_kg
        m_p = self.payload.mass_kg
        r_v = np.array([0.0, 0.0, self.cog_height_m])
        r_p = np.asarray(self.payload.position_m, dtype=float)
        m = m_v + m_p
        r_g = (m_v * r_v + m_p * r_p) / m
        j_box = m_v * (self.length_m**2 + self.width_m**2) / 12.0
        j_z = (
            j_box
            + m_v * float(np.sum((r_v - r_g)[:2] ** 2))
            + m_p * float(np.sum((r_p - r_g)[:2] ** 2))
        )
        return MassProperties(mass_kg=m, yaw_inertia_kgm2=j_z, cog_m=r_g)
