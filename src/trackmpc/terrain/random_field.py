"""A seeded, smooth, periodic Gaussian random height field (FFT-filtered white noise)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from trackmpc._validate import Integer, Maybe, Real, Validated, Vector, param
from trackmpc.errors import InvalidTerrainError
from trackmpc.terrain.spectral import (
    MAX_RANDOM_GRID_NODES,
    PeriodicGridTerrain,
    grid_nodes,
    squared_exponential_spectrum,
)

__all__ = ["MAX_RANDOM_GRID_NODES", "RandomTerrain"]


@dataclass(frozen=True, kw_only=True)
class RandomTerrain(PeriodicGridTerrain, Validated):
    """A seeded, smooth, zero-mean Gaussian random height field.

    White noise on a square grid is filtered in the Fourier domain so that the field has the
    squared-exponential correlation ``C(r) = exp(-r^2 / (2 l^2))`` (amplitude filter
    ``exp(-k^2 l^2 / 4)``), then shifted and scaled so that its nodes have mean 0 and standard
    deviation exactly ``amplitude_m``.  Heights and the spectrally differentiated slopes are
    interpolated with periodic cubic B-splines.

    Parameters
    ----------
    amplitude_m : float
        Standard deviation of the height (m), >= 0.
    correlation_length_m : float
        Correlation length l (m), > 0.
    seed : int
        Seed of the ``numpy.random.Generator``, >= 0; the same seed gives the identical field.
    extent_m : float
        Side of the square the field is generated on (m), > 0; at most
        ``MAX_RANDOM_GRID_NODES`` grid nodes per side.
    centre_m : (float, float)
        World position of the square's centre (m).
    resolution_m : float, optional
        Grid spacing (m); ``correlation_length_m / 4`` by default (finer gives no visible change).

    Notes
    -----
    The field is periodic with period ``extent_m`` in X and Y (a property of FFT filtering), so it
    stays smooth everywhere but repeats; choose ``extent_m`` larger than the area driven.
    """

    _error = InvalidTerrainError

    amplitude_m: float = param(constraint=Real(0.0))
    correlation_length_m: float = param(constraint=Real(0.0, low_open=True))
    seed: int = param(0, Integer(0))
    extent_m: float = param(100.0, Real(0.0, low_open=True))
    centre_m: tuple[float, float] = param((0.0, 0.0), Vector(Real(), 2))
    resolution_m: float | None = param(
        None, Maybe(Real(0.0, low_open=True), "correlation_length_m / 4")
    )
    _coeffs: np.ndarray = field(init=False, repr=False, compare=False)
    _spacing_m: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        res = self.correlation_length_m / 4.0 if self.resolution_m is None else self.resolution_m
        n = grid_nodes(self.extent_m, res)
        if n > MAX_RANDOM_GRID_NODES:
            self._reject(
                "extent_m",
                f"at most {MAX_RANDOM_GRID_NODES} nodes per side of "
                f"{res:g} m = {MAX_RANDOM_GRID_NODES * res:g} m (it needs {n} nodes; "
                "raise correlation_length_m or resolution_m, or lower extent_m)",
            )
        self._set_grid(n, self._build)

    def _build(self, n: int) -> np.ndarray:
        """Periodic spline coefficients of height, dz/dX and dz/dY, shape (3, n, n)."""
        spectrum, kx, ky = squared_exponential_spectrum(
            n, self._spacing_m, self.seed, self.correlation_length_m
        )
        std = float(np.std(np.fft.ifft2(spectrum).real))
        scale = self.amplitude_m / std if std > 0 else 0.0
        return self._coefficients(spectrum, kx, ky, scale)
