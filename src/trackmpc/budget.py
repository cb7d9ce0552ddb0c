"""Error budget: what each disturbance of a scenario contributes to the tracking error.

A scenario with the field disturbances switched on (``field-noload``, ``field-50kg``,
``field-100kg``; any scenario works) is run ``seeds`` times as it is ("all on"), then once more
for each of its disturbances with that one switched off ("all but X"), and optionally with only
that one on ("X alone", everything else off), always with the same seeds: each disturbance has
its own random stream (:mod:`trackmpc.sim.gnss`), so a run differs from "all on" only by the
disturbance taken away.  For an indicator E (the mean measured lateral and heading deviation,
and the true ones)::

    share(X)  = (E_all - E_all_but_X) / E_all            how much of E goes away without X
    alone(X)  = E_X_alone - E_none                       what X does on its own

Shares do not add up to 100 %: the errors of several disturbances combine like random
variables (roughly in quadrature) and interact through the controller, so a share is "what
you would win by removing this one", the question a user of the budget asks.  ``E_none`` is the
scenario with every listed disturbance off.

The disturbances (:data:`DISTURBANCES`) are the scenario keys of :mod:`trackmpc.scenario_blocks`
and :mod:`trackmpc.scenario`; one is listed for a scenario only if it is on there.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.errors import InvalidParameterError

__all__ = [
    "DISTURBANCES",
    "BudgetResult",
    "BudgetRow",
    "Disturbance",
    "active_disturbances",
    "plot_budget",
    "run_budget",
    "switch_off",
]

_LOG = logging.getLogger(__name__)

#: Indicators of the budget: RunMetrics attribute -> label.
INDICATORS: dict[str, str] = {
    "measured_lateral_cm": "measured lateral (cm)",
    "measured_heading_rad": "measured heading (rad)",
    "lateral_cm": "true lateral (cm)",
    "heading_rad": "true heading (rad)",
}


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


@dataclass(frozen=True)
class BudgetRow:
    """One disturbance's effect: indicator means over the seeds (see :data:`INDICATORS`)."""

    name: str
    description: str
    without: dict[str, float]
    share: dict[str, float]
    alone: dict[str, float] | None = None


@dataclass(frozen=True)
class BudgetResult:
    """The error budget of one scenario and controller (module docstring)."""

    scenario: str
    controller: str
    seeds: tuple[int, ...]
    all_on: dict[str, float]
    none: dict[str, float] | None
    rows: list[BudgetRow] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (JSON-ready)."""
        return asdict(self)

    def markdown(self) -> str:
        """The budget as a Markdown table (shares of the measured and true lateral/heading)."""
        head = (
            "| disturbance | meas. lateral cm without | share | meas. heading rad without "
            "| share | true lateral share | true heading share |"
        )
        lines = [
            f"Error budget of {self.scenario} ({self.controller}, seeds "
            f"{', '.join(map(str, self.seeds))}): all on = measured lateral "
            f"{self.all_on['measured_lateral_cm']:.2f} cm, heading "
            f"{self.all_on['measured_heading_rad']:.4f} rad; true lateral "
            f"{self.all_on['lateral_cm']:.2f} cm, heading "
            f"{self.all_on['heading_rad']:.4f} rad.",
            "",
            head,
            "|" + "---|" * 7,
        ]
        for r in self.rows:
            lines.append(
                f"| {r.name} | {r.without['measured_lateral_cm']:.2f} | "
                f"{100 * r.share['measured_lateral_cm']:+.0f} % | "
                f"{r.without['measured_heading_rad']:.4f} | "
                f"{100 * r.share['measured_heading_rad']:+.0f} % | "
                f"{100 * r.share['lateral_cm']:+.0f} % | "
                f"{100 * r.share['heading_rad']:+.0f} % |"
            )
        if self.none is not None:
            lines += [
                "",
                f"All listed disturbances off: measured lateral "
                f"{self.none['measured_lateral_cm']:.2f} cm, heading "
                f"{self.none['measured_heading_rad']:.4f} rad.",
            ]
        if any(r.alone is not None for r in self.rows):
            lines += [
                "",
                "| disturbance alone | meas. lateral cm (+ over none) | "
                "meas. heading rad (+ over none) |",
                "|---|---|---|",
            ]
            for r in self.rows:
                if r.alone is not None:
                    lines.append(
                        f"| {r.name} | {r.alone['measured_lateral_cm']:+.2f} | "
                        f"{r.alone['measured_heading_rad']:+.4f} |"
                    )
        return "\n".join(lines) + "\n"


def _indicators(metrics: Sequence[Any]) -> dict[str, float]:
    return {k: float(np.mean([getattr(m, k).mean for m in metrics])) for k in INDICATORS}


def run_budget(
    scenario: str | Path,
    controller: str = "conventional",
    *,
    seeds: int = 3,
    alone: bool = False,
    duration_s: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> BudgetResult:
    """The error budget of ``scenario`` (module docstring).

    Parameters
    ----------
    scenario : str or Path
        A built-in name or a YAML path.
    controller : str
        Controller name (anything :func:`trackmpc.run.run` takes by name).
    seeds : int
        Number of seeds (1, 2, ..., seeds), >= 1; every configuration runs all of them.
    alone : bool
        Also run each disturbance alone (and once with all of them off).
    duration_s : float, optional
        Shorter runs than the scenario's (s).
    progress : callable, optional
        ``progress(label, fraction)`` after every run.

    Raises
    ------
    InvalidParameterError
        For ``seeds < 1`` or a scenario without any listed disturbance on.
    """
    from trackmpc.run import prepare, run

    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InvalidParameterError(
            f"run_budget.seeds = {seeds!r} is not allowed: it must be an integer >= 1"
        )
    sc, _ = prepare(scenario)
    spec = sc.model_dump(mode="json")
    found = active_disturbances(spec)
    if not found:
        raise InvalidParameterError(
            f"run_budget.scenario = {str(scenario)!r} is not allowed: "
            "none of its disturbances is on (choose a field scenario)"
        )
    seed_list = tuple(range(1, seeds + 1))
    configs: list[tuple[str, dict[str, Any]]] = [("all on", {})]
    configs += [(f"without {d.name}", d.off(spec)) for d in found]
    if alone:
        configs.append(("none", switch_off(spec, found)))
        configs += [
            (f"alone {d.name}", switch_off(spec, [o for o in found if o is not d])) for d in found
        ]
    means: dict[str, dict[str, float]] = {}
    total = len(configs) * len(seed_list)
    done = 0
    for label, overrides in configs:
        metrics = []
        for seed in seed_list:
            metrics.append(
                run(sc, controller, seed=seed, duration_s=duration_s, overrides=overrides).metrics
            )
            done += 1
            if progress is not None:
                progress(label, done / total)
        means[label] = _indicators(metrics)
        _LOG.info("budget %s %s: %s", sc.name, label, means[label])
    base = means["all on"]
    none = means.get("none")
    rows = []
    for d in found:
        without = means[f"without {d.name}"]
        share = {
            k: (base[k] - without[k]) / base[k] if base[k] else float("nan") for k in INDICATORS
        }
        single = None
        if alone and none is not None:
            single = {k: means[f"alone {d.name}"][k] - none[k] for k in INDICATORS}
        rows.append(BudgetRow(d.name, d.description, without, share, single))
    return BudgetResult(
        scenario=sc.name, controller=controller, seeds=seed_list, all_on=base, none=none, rows=rows
    )


def plot_budget(result: BudgetResult, path: str | Path) -> Path:
    """Horizontal bar chart of the shares (measured lateral and heading; true ones hatched),
    written atomically as PNG or SVG; returns the path."""
    from matplotlib.figure import Figure

    from trackmpc.plots.common import save_figure

    names = [r.name for r in result.rows]
    y = np.arange(len(names))
    fig = Figure(figsize=(8.0, 0.42 * len(names) + 1.8))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (meas, true, title) in zip(
        axes,
        (
            ("measured_lateral_cm", "lateral_cm", "lateral deviation"),
            ("measured_heading_rad", "heading_rad", "heading deviation"),
        ),
    ):
        ax.barh(
            y - 0.2,
            [100 * r.share[meas] for r in result.rows],
            height=0.4,
            color="#0072B2",
            label="measured (GNSS/INS)",
        )
        ax.barh(
            y + 0.2,
            [100 * r.share[true] for r in result.rows],
            height=0.4,
            color="#E69F00",
            hatch="//",
            label="true",
        )
        ax.axvline(0.0, color="black", linewidth=0.8)
        ax.set_title(title)
        ax.set_xlabel("share of the error removed without it (%)")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(
        f"Error budget: {result.scenario}, {result.controller} "
        f"({len(result.seeds)} seeds; all on: measured lateral "
        f"{result.all_on['measured_lateral_cm']:.1f} cm, heading "
        f"{result.all_on['measured_heading_rad']:.3f} rad)",
        fontsize=10,
    )
    fig.tight_layout()
    return save_figure(fig, path)
