"""ISO 8608 roughness: a seeded, isotropic 2-D height field whose profiles have the ISO spectrum.

ISO 8608:2016 classifies a profile by its one-sided displacement PSD (m^3; n in cycles/m)::

    G_d(n) = G_d(n0) (n / n0)^(-w),    n0 = 0.1 cycles/m,  w = 2

with the class means ``G_d(n0)`` = 16, 64, 256, 1024, 4096, 16384, 65536, 262144 x 1e-6 m^3 for
classes A..H (A: new motorway, C-D: worn roads, E-H: unpaved tracks and rough off-road ground)
over 0.011-2.83 cycles/m.  A straight profile of an isotropic field with the two-sided 2-D PSD
``S(nu) = C nu^-(w+1)`` has ``G_d(n) = 2 C n^-w sqrt(pi) Gamma(w/2) / Gamma((w+1)/2)``, so
``C = G_d(n0) n0^w Gamma((w+1)/2) / (2 sqrt(pi) Gamma(w/2))`` (w = 2: ``C = G_d(n0) n0^2 / 4``).
The field is generated on a square grid (:mod:`trackmpc.terrain.spectral`, amplitude filter
``sqrt(S) / h``) for ``n_min <= |nu| <= n_max``; the cut at ``n_max`` lowers the profile PSD to
(w = 2, exact)::

    G_d(n) = G_d(n0) (n0 / n)^2 sqrt(1 - (n / n_max)^2),    n_min <= n <= n_max

``n_min`` is at least one cycle per extent (model a slope with a ``plane`` part instead).  Unlike
:class:`~trackmpc.terrain.RandomTerrain`, the field is not rescaled to an exact standard
deviation: each seed is one realisation of the class, its level right in expectation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from scipy.special import gamma

from trackmpc._validate import Choice, Integer, Maybe, Real, Validated, Vector, param
from trackmpc.errors import InvalidTerrainError
from trackmpc.terrain.spectral import (
    MAX_RANDOM_GRID_NODES,
    PeriodicGridTerrain,
    grid_nodes,
    wavenumbers,
)

__all__ = ["ISO8608_N0_CPM", "Iso8608Terrain", "RoughnessClass", "class_psd_m3"]

#: Reference spatial frequency n0 of ISO 8608 (cycles/m).
ISO8608_N0_CPM = 0.1


class RoughnessClass(str, Enum):
    """ISO 8608 road classes A (smoothest) to H."""

    A = "A"
    B = "B"
    C = "C"
    D = "D"
    E = "E"
    F = "F"
    G = "G"
    H = "H"


def class_psd_m3(roughness_class: RoughnessClass | str) -> float:
    """Geometric-mean ``G_d(n0)`` of an ISO 8608 class (m^3): 16e-6 x 4^i for A, B, ...
    (i = 0..7)."""
    member = (
        roughness_class
        if isinstance(roughness_class, RoughnessClass)
        else RoughnessClass(str(roughness_class).upper())
    )
    return 16e-6 * 4.0 ** list(RoughnessClass).index(member)


@dataclass(frozen=True, kw_only=True)
class Iso8608Terrain(PeriodicGridTerrain, Validated):
    """A seeded, zero-mean, isotropic ISO 8608 roughness field (module docstring).

    Parameters
    ----------
    roughness_class : RoughnessClass or str
        ISO 8608 class A..H; sets ``G_d(n0)`` to the class's geometric mean unless
        ``psd_n0_m3`` is given.
    psd_n0_m3 : float or None
        ``G_d(n0)`` (m^3), > 0, instead of the class value.
    waviness : float
        Exponent w of the PSD, in [1, 3]; ISO 8608 classifies with w = 2.
    min_frequency_cpm, max_frequency_cpm : float
        Band of spatial frequencies (cycles/m) of the field; defaults 0.011 and 2.83, the
        ISO 8608 range.  The lower bound is raised to 1 / extent_m, the upper one must stay
        below the grid's Nyquist frequency 1 / (2 resolution_m).
    seed : int
        Seed of the white noise, >= 0.
    extent_m : float
        Side of the square the field is generated on (m), > 0 (the field repeats beyond it).
    centre_m : (float, float)
        World position of the square's centre (m).
    resolution_m : float
        Grid spacing (m), > 0; default 0.1 m.
    """

    _error = InvalidTerrainError

    roughness_class: RoughnessClass = param(RoughnessClass.C, Choice(RoughnessClass))
    psd_n0_m3: float | None = param(None, Maybe(Real(0.0, low_open=True), "the class value"))
    waviness: float = param(2.0, Real(1.0, 3.0))  # ISO 8608: w = 2
    min_frequency_cpm: float = param(0.011, Real(0.0, low_open=True))  # ISO 8608 range
    max_frequency_cpm: float = param(2.83, Real(0.0, low_open=True))
    seed: int = param(0, Integer(0))
    extent_m: float = param(60.0, Real(0.0, low_open=True))
    centre_m: tuple[float, float] = param((0.0, 0.0), Vector(Real(), 2))
    resolution_m: float = param(0.1, Real(0.0, low_open=True))
    _coeffs: np.ndarray = field(init=False, repr=False, compare=False)
    _spacing_m: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        n = grid_nodes(self.extent_m, self.resolution_m)
        if n > MAX_RANDOM_GRID_NODES:
            self._reject(
                "extent_m",
                f"at most {MAX_RANDOM_GRID_NODES} nodes per side of "
                f"{self.resolution_m:g} m (it needs {n} nodes; raise resolution_m or "
                "lower extent_m)",
            )
        nyquist = n / (2.0 * self.extent_m)
        if self.max_frequency_cpm >= nyquist:
            self._reject(
                "max_frequency_cpm",
                f"< the grid's Nyquist frequency {nyquist:g} "
                "cycles/m (lower it or refine resolution_m)",
            )
        if self.min_frequency_cpm >= self.max_frequency_cpm:
            self._reject("min_frequency_cpm", f"< max_frequency_cpm = {self.max_frequency_cpm:g}")
        self._set_grid(n, self._build)

    @property
    def psd_at_n0_m3(self) -> float:
        """``G_d(n0)`` in use (m^3)."""
        return self.psd_n0_m3 if self.psd_n0_m3 is not None else class_psd_m3(self.roughness_class)

    @property
    def band_cpm(self) -> tuple[float, float]:
        """Band ``(n_min, n_max)`` actually generated (cycles/m)."""
        return max(self.min_frequency_cpm, 1.0 / self.extent_m), self.max_frequency_cpm

    def profile_psd(self, n_cpm: np.ndarray) -> np.ndarray:
        """Expected one-sided PSD (m^3) of a straight profile at ``n_cpm`` inside the band, the
        band cut included (module docstring; exact for w = 2, the ISO law otherwise)."""
        n = np.asarray(n_cpm, dtype=float)
        law = self.psd_at_n0_m3 * (n / ISO8608_N0_CPM) ** (-self.waviness)
        if self.waviness == 2.0:
            law = law * np.sqrt(np.clip(1.0 - (n / self.max_frequency_cpm) ** 2, 0.0, None))
        return law

    def _build(self, n: int) -> np.ndarray:
        w = self.waviness
        c = (
            self.psd_at_n0_m3
            * ISO8608_N0_CPM**w
            * gamma(0.5 * (w + 1.0))
            / (2.0 * math.sqrt(math.pi) * gamma(0.5 * w))
        )
        ky, kx = wavenumbers(n, self._spacing_m)
        nu = np.hypot(kx, ky) / (2.0 * np.pi)  # cycles/m
        lo, hi = self.band_cpm
        inside = (nu >= lo) & (nu <= hi)
        amplitude = np.zeros_like(nu)
        amplitude[inside] = np.sqrt(c * nu[inside] ** (-(w + 1.0))) / self._spacing_m
        rng = np.random.default_rng(self.seed)
        spectrum = np.fft.fft2(rng.standard_normal((n, n))) * amplitude
        return self._coefficients(spectrum, kx, ky, 1.0)
