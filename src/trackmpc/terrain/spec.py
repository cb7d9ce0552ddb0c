"""Terrains from a scenario's ``terrain`` mapping: ``kind`` plus that kind's parameters.

This is the user-input edge: besides numbers it takes numeric text (``"inf"``, ``"0.5"``), since
JSON has no infinity and the scenario schema writes it as text; the constructors themselves
take numbers only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from trackmpc.errors import InvalidTerrainError
from trackmpc.terrain.analytic import FlatTerrain, PlaneTerrain
from trackmpc.terrain.base import Terrain
from trackmpc.terrain.composite import CompositeTerrain
from trackmpc.terrain.grid import GridTerrain
from trackmpc.terrain.random_field import RandomTerrain
from trackmpc.terrain.roughness import Iso8608Terrain
from trackmpc.terrain.ruts import RutTerrain
from trackmpc.terrain.sinusoid import SinusoidTerrain

__all__ = ["terrain_from_spec"]

#: Spec keys whose values are text by nature (never read as numbers).
_TEXT_KEYS = frozenset({"kind", "path", "roughness_class"})


def _numbers_from_text(value: Any) -> Any:
    """``value`` with every string that reads as a number replaced by that float (recursively
    through lists, tuples and mappings; the values of ``_TEXT_KEYS`` are kept)."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    if isinstance(value, Mapping):
        return {k: v if k in _TEXT_KEYS else _numbers_from_text(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        items = [_numbers_from_text(v) for v in value]
        return items if isinstance(value, list) else tuple(items)
    return value


def _grid_from_spec(
    path: str | Path | None = None,
    heights: Any = None,
    origin_m: tuple[float, float] = (0.0, 0.0),
    spacing_m: float | tuple[float, float] | None = None,
) -> GridTerrain:
    if (path is None) == (heights is None):
        raise InvalidTerrainError(
            "terrain kind 'grid' needs exactly one of 'path' (a .csv/.txt/.npy file) or "
            "'heights' (a 2-D array)"
        )
    if spacing_m is None:
        raise InvalidTerrainError("terrain kind 'grid' needs 'spacing_m' (node spacing, m, > 0)")
    if path is not None:
        return GridTerrain.from_file(path, origin_m, spacing_m=spacing_m)
    return GridTerrain(heights, origin_m, spacing_m)


def _iso8608_from_spec(roughness_class: Any = "C", **params: Any) -> Iso8608Terrain:
    """ISO 8608 classes are letters: ``"d"`` reads as class D."""
    if isinstance(roughness_class, str):
        roughness_class = roughness_class.strip().upper()
    return Iso8608Terrain(roughness_class=roughness_class, **params)


def _composite_from_spec(parts: Sequence[Any] = ()) -> CompositeTerrain:
    if isinstance(parts, (str, Mapping)) or not isinstance(parts, Sequence) or not parts:
        raise InvalidTerrainError(
            f"terrain kind 'composite' parts = {parts!r} is not allowed: it must be a non-empty "
            "list of terrain specs (mappings with a 'kind' key) or Terrain objects"
        )
    built = []
    for part in parts:
        if isinstance(part, Terrain):
            built.append(part)
        elif isinstance(part, Mapping) and "kind" in part:
            params = dict(part)
            built.append(terrain_from_spec(params.pop("kind"), **params))
        else:
            raise InvalidTerrainError(
                f"terrain kind 'composite' part {part!r} is not allowed: each part must be a "
                "mapping with a 'kind' key or a Terrain"
            )
    return CompositeTerrain(tuple(built))


_BUILDERS: dict[str, tuple[Any, tuple[str, ...]]] = {
    "flat": (FlatTerrain, ()),
    "plane": (PlaneTerrain, ("slope_x", "slope_y", "height_m")),
    "sinusoid": (SinusoidTerrain, ("components",)),
    "random": (
        RandomTerrain,
        ("amplitude_m", "correlation_length_m", "seed", "extent_m", "centre_m", "resolution_m"),
    ),
    "grid": (_grid_from_spec, ("path", "heights", "origin_m", "spacing_m")),
    "iso8608": (
        _iso8608_from_spec,
        (
            "roughness_class",
            "psd_n0_m3",
            "waviness",
            "min_frequency_cpm",
            "max_frequency_cpm",
            "seed",
            "extent_m",
            "centre_m",
            "resolution_m",
        ),
    ),
    "ruts": (
        RutTerrain,
        (
            "lines",
            "depth_m",
            "width_m",
            "gauge_m",
            "depth_variation",
            "correlation_length_m",
            "taper_m",
            "seed",
            "resolution_m",
        ),
    ),
    "composite": (_composite_from_spec, ("parts",)),
}


def terrain_from_spec(kind: str, **params: Any) -> Terrain:
    """Build a terrain from a scenario specification.

    Parameters
    ----------
    kind : str
        One of ``flat``, ``plane``, ``sinusoid``, ``random``, ``grid``, ``iso8608``, ``ruts``,
        ``composite``.
    **params
        The constructor parameters of that kind: ``plane``: slope_x, slope_y, height_m;
        ``sinusoid``: components; ``random``: amplitude_m, correlation_length_m, seed, extent_m,
        centre_m, resolution_m; ``grid``: path *or* heights, origin_m, spacing_m (a relative path
        is used as given, i.e. relative to the working directory; the scenario loader resolves it);
        ``iso8608``: roughness_class, psd_n0_m3, waviness, min_frequency_cpm, max_frequency_cpm,
        seed, extent_m, centre_m, resolution_m; ``ruts``: lines, depth_m, width_m, gauge_m,
        depth_variation, correlation_length_m, taper_m, seed, resolution_m;
        ``composite``: parts, a list of specs (mappings with a ``kind`` key) or Terrain objects.
        Numbers may be given as text (module docstring).

    Raises
    ------
    InvalidTerrainError
        For an unknown kind or parameter (the message names the allowed ones) or a bad value.
    """
    key = str(kind).strip().lower()
    if key not in _BUILDERS:
        raise InvalidTerrainError(
            f"terrain kind = {kind!r} is not allowed: choose one of {', '.join(_BUILDERS)}"
        )
    builder, allowed = _BUILDERS[key]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise InvalidTerrainError(
            f"terrain kind {key!r} does not take parameter(s) {unknown}; allowed are "
            f"{list(allowed) or 'none'}"
        )
    try:
        return builder(**_numbers_from_text(params))
    except TypeError as exc:  # a required parameter is missing
        raise InvalidTerrainError(f"terrain kind {key!r}: {exc}") from exc
