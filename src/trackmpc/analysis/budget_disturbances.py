"""The disturbances of the error budget (:mod:`trackmpc.analysis.budget`): when each is on, and how
to switch it off.

A :class:`Disturbance` reads a resolved scenario spec (``Scenario.model_dump(mode="json")``, a
nested mapping addressed here by dotted paths such as ``sensors.position_sigma_m``) to tell
whether it is on, and gives the scenario overrides that switch it off (merged like ``extends``:
mappings merge key by key, any other value, a list included, replaces the spec's).
:data:`DISTURBANCES` lists every one the budget knows, in table order, by the scenario keys of
:mod:`trackmpc.scenario.simulator_blocks` and :mod:`trackmpc.scenario.spec`; a sensor noise source
counts as on only while ``sensors.noise`` is.  :func:`active_disturbances` picks the ones that are
on in a spec, :func:`switch_off` combines the overrides of several.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["DISTURBANCES", "Disturbance", "active_disturbances", "switch_off"]


def _get(spec: Mapping[str, Any], path: str, default: Any = None) -> Any:
    node: Any = spec
    for key in path.split("."):
        if not isinstance(node, Mapping) or key not in node:
            return default
        node = node[key]
    return node


def _nested(path: str, value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    node = out
    keys = path.split(".")
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value
    return out


def _merge(a: dict[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(a)
    for key, value in b.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


@dataclass(frozen=True)
class Disturbance:
    """One disturbance: how to tell it is on in a resolved scenario spec, and the overrides
    that switch it off.

    Attributes
    ----------
    name : str
    description : str
    is_on : callable
        ``is_on(spec) -> bool`` on the scenario's resolved spec (``Scenario.model_dump()``).
    off : callable
        ``off(spec) -> overrides`` (merged like ``extends``).
    """

    name: str
    description: str
    is_on: Callable[[Mapping[str, Any]], bool]
    off: Callable[[Mapping[str, Any]], dict[str, Any]]


def _value(
    path: str, off_value: Any, on: Callable[[Any], bool] | None = None
) -> tuple[Callable[[Mapping[str, Any]], bool], Callable[[Mapping[str, Any]], dict[str, Any]]]:
    """A disturbance that is one scenario value: on unless it equals ``off_value``."""
    test = on or (lambda v: v is not None and v != off_value)
    return (lambda spec: bool(test(_get(spec, path))), lambda spec: _nested(path, off_value))


def _terrain_kind(
    kind: str,
) -> tuple[Callable[[Mapping[str, Any]], bool], Callable[[Mapping[str, Any]], dict[str, Any]]]:
    """A terrain part of a composite terrain (``kind``): off = the composite without it."""

    def parts(spec: Mapping[str, Any]) -> list[Any]:
        terrain = spec.get("terrain", {})
        return list(terrain.get("parts", [])) if terrain.get("kind") == "composite" else []

    def is_on(spec: Mapping[str, Any]) -> bool:
        return spec.get("terrain", {}).get("kind") == kind or any(
            p.get("kind") == kind for p in parts(spec)
        )

    def off(spec: Mapping[str, Any]) -> dict[str, Any]:
        if spec.get("terrain", {}).get("kind") == kind:
            return {"terrain": {"kind": "flat"}}
        kept = [p for p in parts(spec) if p.get("kind") != kind] or [{"kind": "flat"}]
        return {"terrain": {"kind": "composite", "parts": kept}}

    return is_on, off


def _vehicle_mismatch() -> tuple[
    Callable[[Mapping[str, Any]], bool], Callable[[Mapping[str, Any]], dict[str, Any]]
]:
    """The true vehicle's geometry and mass differ from what the controller is told; off = the
    true vehicle is the controller's."""
    keys = (
        "mass_kg",
        "track_gauge_m",
        "contact_length_m",
        "track_width_m",
        "cog_height_m",
        "sprocket_radius_m",
    )

    def told(spec: Mapping[str, Any]) -> dict[str, Any]:
        true = spec.get("vehicle", {}) or {}
        known = spec.get("controller_vehicle", {}) or {}
        return {
            k: known[k]
            for k in keys
            if known.get(k) is not None and true.get(k) is not None and known[k] != true[k]
        }

    return (lambda spec: bool(told(spec)), lambda spec: {"vehicle": told(spec)})


def _payload_offset() -> tuple[
    Callable[[Mapping[str, Any]], bool], Callable[[Mapping[str, Any]], dict[str, Any]]
]:
    def offset(spec: Mapping[str, Any]) -> list[float]:
        return list(_get(spec, "payload.position_m", [0.0, 0.0, 0.45]))

    return (
        lambda spec: _get(spec, "payload.mass_kg", 0.0) > 0 and any(offset(spec)[:2]),
        lambda spec: {"payload": {"position_m": [0.0, 0.0, offset(spec)[2]]}},
    )


def _noise(
    check: tuple[
        Callable[[Mapping[str, Any]], bool], Callable[[Mapping[str, Any]], dict[str, Any]]
    ],
) -> tuple[Callable[[Mapping[str, Any]], bool], Callable[[Mapping[str, Any]], dict[str, Any]]]:
    """A sensor noise source: on only while ``sensors.noise`` is (it zeroes every one)."""
    is_on, off = check
    return (lambda spec: bool(_get(spec, "sensors.noise", True)) and is_on(spec), off)


#: Every disturbance the budget knows, in table order.
DISTURBANCES: dict[str, Disturbance] = {
    d.name: d
    for d in (
        Disturbance(
            "rtk_white",
            "white RTK position noise (sensors.position_sigma_m)",
            *_noise(_value("sensors.position_sigma_m", 0.0)),
        ),
        Disturbance(
            "rtk_correlated",
            "Gauss-Markov RTK error (sensors.correlated_sigma_m)",
            *_noise(_value("sensors.correlated_sigma_m", 0.0)),
        ),
        Disturbance(
            "rtk_float",
            "RTK-float episodes under canopy (sensors.canopy)",
            *_noise(_value("sensors.canopy.float_rate_per_m", 0.0)),
        ),
        Disturbance(
            "gnss_latency",
            "receiver latency and epoch offset (sensors.latency_s, epoch_offset_s)",
            lambda s: bool(
                _get(s, "sensors.latency_s", 0.0) or _get(s, "sensors.epoch_offset_s", 0.0)
            ),
            lambda s: {"sensors": {"latency_s": 0.0, "epoch_offset_s": 0.0}},
        ),
        Disturbance(
            "heading_noise",
            "dual-antenna heading noise (sensors.heading_sigma_deg, baseline_sigma_m)",
            *_noise(
                (
                    lambda s: bool(
                        _get(s, "sensors.heading_sigma_deg", 0.0)
                        if _get(s, "sensors.antenna_baseline_m") is None
                        else _get(s, "sensors.baseline_sigma_m", 0.0)
                    ),
                    lambda s: {
                        "sensors": {
                            "heading_sigma_deg": 0.0,
                            "baseline_sigma_m": 0.0,
                            "canopy": {"float_baseline_sigma_m": 0.0},
                        }
                    },
                )
            ),
        ),
        Disturbance(
            "imu_noise",
            "IMU roll/pitch noise (sensors.imu_*_sigma_deg)",
            *_noise(
                (
                    lambda s: bool(
                        _get(s, "sensors.imu_static_sigma_deg", 0.0)
                        or _get(s, "sensors.imu_dynamic_sigma_deg", 0.0)
                    ),
                    lambda s: {
                        "sensors": {"imu_static_sigma_deg": 0.0, "imu_dynamic_sigma_deg": 0.0}
                    },
                )
            ),
        ),
        Disturbance(
            "lever_arm",
            "GNSS antenna lever arm (vehicle.gnss_antenna_m)",
            lambda s: any(_get(s, "vehicle.gnss_antenna_m") or ()),
            lambda s: {"vehicle": {"gnss_antenna_m": [0.0, 0.0, 0.0]}},
        ),
        Disturbance("slope", "mild slopes (terrain part 'plane')", *_terrain_kind("plane")),
        Disturbance(
            "roughness", "ISO 8608 roughness (terrain part 'iso8608')", *_terrain_kind("iso8608")
        ),
        Disturbance(
            "undulation",
            "smooth random undulation (terrain part 'random')",
            *_terrain_kind("random"),
        ),
        Disturbance(
            "ruts", "rut grooves along the rows (terrain part 'ruts')", *_terrain_kind("ruts")
        ),
        Disturbance(
            "soil_patches",
            "soil heterogeneity (plant.soil_variation.sigma)",
            *_value("plant.soil_variation.sigma", 0.0),
        ),
        Disturbance(
            "drive_delay",
            "command bus latency (actuators.transport_delay_s)",
            *_value("actuators.transport_delay_s", 0.0),
        ),
        Disturbance(
            "drive_quantisation",
            "command quantisation (actuators.command_quantum_mps)",
            *_value("actuators.command_quantum_mps", 0.0),
        ),
        Disturbance(
            "drive_dead_band",
            "low-speed dead-band (actuators.dead_band_mps)",
            *_value("actuators.dead_band_mps", 0.0),
        ),
        Disturbance(
            "drive_gain_mismatch",
            "left/right drive gain mismatch (actuators.gain_mismatch)",
            *_value("actuators.gain_mismatch", [0.0, 0.0], lambda v: v is not None and any(v)),
        ),
        Disturbance(
            "drive_ripple",
            "sprocket speed ripple (actuators.ripple_amplitude)",
            *_value("actuators.ripple_amplitude", 0.0),
        ),
        Disturbance(
            "payload_offset",
            "payload centre of mass off-centre (payload.position_m)",
            *_payload_offset(),
        ),
        Disturbance(
            "vehicle_mismatch",
            "true vehicle vs the controller's (vehicle / controller_vehicle)",
            *_vehicle_mismatch(),
        ),
    )
}


def active_disturbances(spec: Mapping[str, Any]) -> list[Disturbance]:
    """The disturbances that are on in a resolved scenario spec, in table order."""
    return [d for d in DISTURBANCES.values() if d.is_on(spec)]


def switch_off(spec: Mapping[str, Any], disturbances: Sequence[Disturbance]) -> dict[str, Any]:
    """The overrides that switch all of ``disturbances`` off at once.

    Applied one after the other to the spec, because some edit the same list (the parts of a
    composite terrain) and a list in the overrides replaces the spec's.
    """
    current: dict[str, Any] = copy.deepcopy(dict(spec))
    total: dict[str, Any] = {}
    for d in disturbances:
        overrides = d.off(current)
        current = _merge(current, overrides)
        total = _merge(total, overrides)
    return total
