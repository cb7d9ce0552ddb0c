"""Soil shear-strength parameters for the track-terrain contact of the dynamic plant.

:mod:`trackmpc.sim.plant_dynamic` computes the shear stress under each track element with the
Mohr-Coulomb failure criterion and the Janosi-Hanamoto shear stress-displacement relation (Wong,
*Theory of Ground Vehicles*, 4th ed., 2008, Sec. 2.4; Janosi & Hanamoto 1961)::

    tau = (c + p tan(phi)) (1 - exp(-j / K))

with normal pressure ``p`` (Pa), shear displacement ``j`` (m), cohesion ``c`` (Pa), internal
friction angle ``phi`` (rad) and shear deformation modulus ``K`` (m); a track carrying the normal
load ``N`` has the motion resistance ``f_r N``.  Presets (:data:`SOIL_PRESETS`,
:func:`soil_preset`): ``lete_sand``, ``heavy_clay`` and ``sandy_loam`` (c and phi from Wong,
Table 2.3) and ``compacted_orchard``, the dynamic plant's default: assumed effective track-soil
interface values (c = 1.5 kPa, phi = 20 deg, K = 1.2 cm), not measured, chosen to match the
adhesion coefficient 0.55 the paper measured at its site (Sec. 2.4.1).

Heterogeneity (:class:`SoilVariation`): a seeded, smooth, lognormal scale field, with ``g`` a
unit-variance Gaussian random field of squared-exponential correlation over
``correlation_length_m`` (:mod:`trackmpc.terrain.spectral`), scales the soil under every contact
element of the dynamic plant::

    f(X, Y) = exp(sigma g(X, Y) - sigma^2 / 2),    E[f] = 1
    c_i = c f^a_c,    tan(phi_i) = tan(phi) f^a_phi,    K_i = K f^a_K

with a_c = a_phi = 1 and a_K = -1 by default: a weaker patch has less cohesion and friction and
needs more slip to develop its thrust.  ``sigma = 0`` (the default) is the homogeneous soil.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from trackmpc._validate import (
    FINITE,
    NON_NEGATIVE,
    POSITIVE,
    Integer,
    Maybe,
    Real,
    Text,
    Validated,
    Vector,
    param,
)
from trackmpc.errors import InvalidParameterError, UnknownSoilError
from trackmpc.terrain.spectral import (
    MAX_RANDOM_GRID_NODES,
    PeriodicField,
    grid_nodes,
    squared_exponential_spectrum,
)

__all__ = [
    "SOIL_PRESETS",
    "SoilField",
    "SoilParams",
    "SoilVariation",
    "soil_preset",
]


@dataclass(frozen=True, kw_only=True)
class SoilParams(Validated):
    """Mohr-Coulomb / Janosi-Hanamoto soil parameters (SI units).

    Parameters
    ----------
    cohesion_pa : float
        Cohesion c (Pa), >= 0.
    friction_angle_rad : float
        Internal friction angle phi (rad), in [0, pi/2).
    shear_deformation_modulus_m : float
        Janosi-Hanamoto shear deformation modulus K (m), > 0.
    rolling_resistance_coefficient : float
        Motion resistance coefficient f_r (-), in [0, 1).
    name : str
        Label used in logs and reports.
    """

    cohesion_pa: float = param(constraint=NON_NEGATIVE)
    friction_angle_rad: float = param(constraint=Real(0.0, math.pi / 2, high_open=True))
    shear_deformation_modulus_m: float = param(constraint=POSITIVE)
    rolling_resistance_coefficient: float = param(0.06, Real(0.0, 1.0, high_open=True))
    name: str = param("custom", Text())

    @property
    def friction_coefficient(self) -> float:
        """tan(phi), the frictional part of the Mohr-Coulomb shear strength (-)."""
        return math.tan(self.friction_angle_rad)

    def scaled(self, factor: float) -> SoilParams:
        """The soil ``factor`` times as strong, by the rule of :class:`SoilVariation`'s default
        exponents: ``c f``, ``tan(phi) f``, ``K / f`` (a wetter or tilled soil: ``f < 1``)."""
        if not (math.isfinite(factor) and factor > 0.0):
            raise InvalidParameterError(
                f"SoilParams.scaled factor = {factor!r} is not allowed: it must be a finite "
                "number > 0"
            )
        return SoilParams(
            cohesion_pa=self.cohesion_pa * factor,
            friction_angle_rad=math.atan(self.friction_coefficient * factor),
            shear_deformation_modulus_m=self.shear_deformation_modulus_m / factor,
            rolling_resistance_coefficient=self.rolling_resistance_coefficient,
            name=f"{self.name} x{factor:g}",
        )


_PRESETS: dict[str, SoilParams] = {
    name: SoilParams(
        cohesion_pa=c_pa,
        friction_angle_rad=math.radians(phi_deg),
        shear_deformation_modulus_m=k_m,
        rolling_resistance_coefficient=f_r,
        name=name,
    )
    for name, c_pa, phi_deg, k_m, f_r in (
        # c (Pa), phi (deg): Wong, Theory of Ground Vehicles, Table 2.3; K (m) as noted
        ("lete_sand", 1.3e3, 31.1, 0.012, 0.08),  # K from the project issue
        ("heavy_clay", 68.95e3, 34.0, 0.006, 0.05),  # WES, 25 % moisture; K: Wong Sec. 2.4
        ("sandy_loam", 3.3e3, 33.7, 0.010, 0.07),  # Upland (Wong) 51 %; K: firm sandy terrain
        # assumed representative compacted orchard-alley loam (module docstring)
        ("compacted_orchard", 1.5e3, 20.0, 0.012, 0.06),
    )
}

#: Read-only mapping of preset name -> :class:`SoilParams`.
SOIL_PRESETS: Mapping[str, SoilParams] = MappingProxyType(_PRESETS)


def soil_preset(name: str) -> SoilParams:
    """The :class:`SoilParams` preset called ``name`` (see :data:`SOIL_PRESETS`).

    Raises
    ------
    UnknownSoilError
        If ``name`` is not a preset; the message lists the allowed names.
    """
    try:
        return SOIL_PRESETS[name]
    except (KeyError, TypeError):
        allowed = ", ".join(sorted(SOIL_PRESETS))
        raise UnknownSoilError(
            f"soil preset {name!r} is not defined; allowed presets: {allowed}"
        ) from None


@dataclass(frozen=True, kw_only=True)
class SoilVariation(Validated):
    """Spatial heterogeneity of the soil: a lognormal scale field (module docstring).

    Parameters
    ----------
    sigma : float
        Standard deviation of ``ln f``, in [0, 1.5]; 0 = homogeneous (default).  0.25 makes
        patches of +-25 % strength (one sigma).
    correlation_length_m : float
        Correlation length of the patches (m), > 0.
    seed : int
        Seed of the field, >= 0.
    cohesion_exponent, friction_exponent, shear_modulus_exponent : float
        a_c, a_phi, a_K of ``c f^a_c``, ``tan(phi) f^a_phi``, ``K f^a_K``, each in [-3, 3]
        (defaults 1, 1, -1).
    extent_m : float
        Side of the square the field is generated on (m), > 0; it repeats beyond.
    centre_m : (float, float)
        World position of the square's centre (m).
    resolution_m : float or None
        Grid spacing (m); ``correlation_length_m / 4`` by default.
    """

    sigma: float = param(0.0, Real(0.0, 1.5))
    correlation_length_m: float = param(3.0, POSITIVE)
    seed: int = param(0, Integer(0))
    cohesion_exponent: float = param(1.0, Real(-3.0, 3.0))
    friction_exponent: float = param(1.0, Real(-3.0, 3.0))
    shear_modulus_exponent: float = param(-1.0, Real(-3.0, 3.0))
    extent_m: float = param(60.0, POSITIVE)
    centre_m: tuple[float, float] = param((0.0, 0.0), Vector(FINITE, 2))
    resolution_m: float | None = param(None, Maybe(POSITIVE, "correlation_length_m / 4"))

    def __post_init__(self) -> None:
        super().__post_init__()
        if grid_nodes(self.extent_m, self._resolution) > MAX_RANDOM_GRID_NODES:
            self._reject(
                "extent_m",
                f"at most {MAX_RANDOM_GRID_NODES} grid nodes per side (of {self._resolution:g} m)",
            )

    @property
    def _resolution(self) -> float:
        return self.correlation_length_m / 4.0 if self.resolution_m is None else self.resolution_m

    @property
    def active(self) -> bool:
        """True when the soil varies (sigma > 0)."""
        return self.sigma > 0.0

    def field(self) -> SoilField:
        """The seeded scale field (built on each call: keep the result)."""
        n = grid_nodes(self.extent_m, self._resolution)
        spectrum, _, _ = squared_exponential_spectrum(
            n, self.extent_m / n, self.seed, self.correlation_length_m
        )
        g = np.fft.ifft2(spectrum).real
        std = float(np.std(g))
        unit = g / std if std > 0 else g
        return SoilField(
            self,
            PeriodicField(self.sigma * unit - 0.5 * self.sigma**2, self.extent_m, self.centre_m),
        )


class SoilField:
    """The scale factors of :class:`SoilVariation` at world points (built by
    :meth:`SoilVariation.field`)."""

    def __init__(self, variation: SoilVariation, log_scale: PeriodicField) -> None:
        self.variation = variation
        self._log_scale = log_scale

    def log_scale(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``ln f`` at K world points (m), ``x`` and ``y`` float arrays of shape (K,)."""
        return self._log_scale.at(x, y)

    def scale(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``f`` at world points (m), same shape as ``x``."""
        return np.exp(self._log_scale(x, y))

    def factors(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f^a_c, f^a_phi, f^a_K)`` at world points: the multipliers of c, tan(phi), K."""
        v = self.variation
        log_f = self._log_scale(x, y)
        return (
            np.exp(v.cohesion_exponent * log_f),
            np.exp(v.friction_exponent * log_f),
            np.exp(v.shear_modulus_exponent * log_f),
        )
