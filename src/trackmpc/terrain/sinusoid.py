"""Sums of plane waves: ``z = sum_i A_i sin(2 pi (X / lx_i + Y / ly_i) + phi_i)``.

The gradient is analytic, ``dz/dX = sum_i A_i (2 pi / lx_i) cos(.)`` (likewise for Y), and the
scalar fast path folds the footprint rotation, the wave sum and the plane fit into two small
matrix products.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from trackmpc._validate import Constraint, InstanceOf, Real, Validated, Vector, param
from trackmpc.errors import InvalidTerrainError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.terrain.base import Terrain, as_result
from trackmpc.terrain.footprint import AttitudeMethod

__all__ = ["SinusoidComponent", "SinusoidTerrain"]

#: Field order of the ``(amplitude_m, wavelength_x_m, wavelength_y_m, phase_rad)`` form.
_COMPONENT_ORDER = ("amplitude_m", "wavelength_x_m", "wavelength_y_m", "phase_rad")


@dataclass(frozen=True, kw_only=True)
class SinusoidComponent(Validated):
    """One plane wave ``A sin(2 pi X / lambda_x + 2 pi Y / lambda_y + phi)`` of a SinusoidTerrain.

    Parameters
    ----------
    amplitude_m : float
        Amplitude A (m), finite.
    wavelength_x_m, wavelength_y_m : float
        Wavelengths lambda_x, lambda_y along world X and Y (m), > 0; ``inf`` means the wave does
        not vary in that direction.
    phase_rad : float
        Phase phi (rad).
    """

    _error = InvalidTerrainError

    amplitude_m: float = param(constraint=Real())
    wavelength_x_m: float = param(math.inf, Real(0.0, low_open=True, allow_inf=True))
    wavelength_y_m: float = param(math.inf, Real(0.0, low_open=True, allow_inf=True))
    phase_rad: float = param(0.0, Real())

    @classmethod
    def coerce(cls, item: Any) -> SinusoidComponent:
        """Accept a component, a mapping of its fields or an ``(A, lx, ly, phi)`` sequence."""
        if isinstance(item, cls):
            return item
        if isinstance(item, Mapping):
            names = {f.name for f in fields(cls)}
            unknown = sorted(set(item) - names)
            if unknown:
                raise InvalidTerrainError(
                    f"SinusoidTerrain.components entry {dict(item)!r} is not allowed: unknown "
                    f"key(s) {unknown}; allowed are {sorted(names)}"
                )
            return cls(**item)
        if isinstance(item, Sequence) and not isinstance(item, str) and 1 <= len(item) <= 4:
            return cls(**dict(zip(_COMPONENT_ORDER, item)))
        raise InvalidTerrainError(
            f"SinusoidTerrain.components entry {item!r} is not allowed: it must be "
            "(amplitude_m, wavelength_x_m, wavelength_y_m, phase_rad) or a mapping of those keys"
        )


class _Components(Constraint):
    """A non-empty sequence of components in any form :meth:`SinusoidComponent.coerce` takes;
    stored as a tuple of :class:`SinusoidComponent`."""

    _items = Vector(
        InstanceOf(
            SinusoidComponent,
            example=lambda: SinusoidComponent(amplitude_m=0.1, wavelength_x_m=2.0),
        ),
        min_length=1,
    )

    def coerce(self, value: Any) -> tuple[SinusoidComponent, ...]:
        if isinstance(value, Sequence) and not isinstance(value, str) and value:
            value = tuple(SinusoidComponent.coerce(c) for c in value)
        return self._items.coerce(value)  # rejects anything but a non-empty sequence

    def describe(self) -> str:
        return (
            "a non-empty sequence of (amplitude_m, wavelength_x_m, wavelength_y_m, "
            "phase_rad), mappings of those keys or SinusoidComponents"
        )

    def invalid_examples(self) -> tuple[Any, ...]:
        return ((), "abc", None, {"amplitude_m": 0.1})

    def valid_example(self) -> tuple[Any, ...]:
        return ((0.1, 2.0, math.inf, 0.0),)


@dataclass(frozen=True, kw_only=True)
class SinusoidTerrain(Terrain, Validated):
    """A sum of plane waves ``z = sum_i A_i sin(2 pi (X / lx_i + Y / ly_i) + phi_i)``.

    Parameters
    ----------
    components : sequence
        At least one :class:`SinusoidComponent`, mapping of its fields, or tuple
        ``(amplitude_m, wavelength_x_m, wavelength_y_m, phase_rad)``; wavelength ``inf`` = no
        dependence on that coordinate.
    """

    _error = InvalidTerrainError

    components: tuple[SinusoidComponent, ...] = param(constraint=_Components())
    if TYPE_CHECKING:  # set by __post_init__; not a dataclass field at run time
        _wave_arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] = field(
            init=False
        )

    def __post_init__(self) -> None:
        super().__post_init__()
        comps = self.components
        amp = np.array([k.amplitude_m for k in comps])
        kx = 2.0 * np.pi / np.array([k.wavelength_x_m for k in comps])  # 1/inf = 0: no dependence
        ky = 2.0 * np.pi / np.array([k.wavelength_y_m for k in comps])
        phase = np.array([k.phase_rad for k in comps])
        k_xy = np.ascontiguousarray(np.vstack((kx, ky)))  # (2, J): xy.T @ k_xy = kx X + ky Y
        for a in (amp, kx, ky, phase, k_xy):
            a.setflags(write=False)
        object.__setattr__(self, "_wave_arrays", (amp, kx, ky, phase, k_xy))

    def _waves(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Amplitudes, wavenumbers kx, ky (rad/m) with trailing axis per component, and phases."""
        amp, kx, ky, phase, _ = self._wave_arrays
        x = np.asarray(x, dtype=float)[..., None]
        y = np.asarray(y, dtype=float)[..., None]
        arg = kx * x + ky * y + phase
        return amp, kx, ky, arg

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        amp, _, _, phase, k_xy = self._wave_arrays
        arg = xy.T @ k_xy
        arg += phase
        return np.sin(arg, out=arg) @ amp

    def _build_kernel(
        self, rot: np.ndarray, op: np.ndarray, k: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wave phases of every (footprint point, component) as one product with the pose.

        ``arg = W @ (x, y, cos, sin) + phase`` (K J,) and ``(a, u, w) = sin(arg) @ Q`` with
        ``Q[(k, j)] = A_j op[:, k]``: the footprint rotation, the wave sum and the plane fit
        folded into two small products.
        """
        amp, _, _, phase, k_xy = self._wave_arrays
        n_waves = len(amp)
        # arg[k, j] = sum_r rot-row-block[r][k] . v * k_xy[r, j], rows r = X, Y
        w = np.einsum("rkc,rj->kjc", rot.reshape(2, k, 4), k_xy).reshape(k * n_waves, 4)
        q = (op.T[:, None, :] * amp[None, :, None]).reshape(k * n_waves, 3)
        phases = np.tile(phase, k)
        for a in (w, q, phases):
            a.setflags(write=False)
        return w, phases, q

    def _plane_scalar(
        self, x: float, y: float, theta: float, vehicle: VehicleParams, method: AttitudeMethod
    ) -> tuple[float, float, float]:
        w, phases, q = self._kernel(vehicle, method)
        arg = w @ np.array((x, y, math.cos(theta), math.sin(theta)))
        arg += phases
        return (np.sin(arg, out=arg) @ q).tolist()

    def height(self, x: Any, y: Any) -> np.ndarray:
        amp, _, _, arg = self._waves(x, y)
        return as_result(np.sum(amp * np.sin(arg), axis=-1))

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        amp, kx, ky, arg = self._waves(x, y)
        cos = amp * np.cos(arg)
        return as_result(np.sum(cos * kx, axis=-1)), as_result(np.sum(cos * ky, axis=-1))
