"""The calibration ledger: every level of the simulated field, what it rests on, and the targets
no level was fitted to.

Each :class:`LedgerLevel` names a scenario key of the field scenarios (its value is read from the
scenario, never restated here) and says whether the level is

``sourced``
    a data sheet, a standard or a measurement paper fixes it (the basis says which);
``chosen``
    a source gives a range and the level was set inside it once, without looking at the paper's
    tables;
``fitted``
    the level was moved to bring the simulation towards the paper's tables (the basis says
    towards what).

:func:`ledger` puts those levels beside the held-out checks of a calibration run: the paper's
std / mean spread, its maxima, its lateral per radian of heading and its longitudinal mean
(the no-load run's is the telling one), none of which any level was fitted to.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

__all__ = ["FIELD_LEVELS", "HeldOutCheck", "Ledger", "LedgerLevel", "ledger"]

LevelKind = Literal["sourced", "chosen", "fitted"]


@dataclass(frozen=True, kw_only=True)
class LedgerLevel:
    """One level of the field model.

    Parameters
    ----------
    key : str
        The dotted scenario key (``sensors.canopy.float_rate_per_m``).
    kind : {"sourced", "chosen", "fitted"}
    basis : str
        The source; the source of the range it was chosen in; or what it was fitted to.
    scenario : str
        The scenario whose value is shown (the base of the field scenarios by default).
    """

    key: str
    kind: LevelKind
    basis: str
    scenario: str = "field-noload"


def _gnss(key: str, kind: LevelKind, basis: str) -> LedgerLevel:
    return LedgerLevel(key=f"sensors.{key}", kind=kind, basis=basis)


#: The levels of the field scenarios (docs/gnss-model.md has the receiver's with full
#: citations; docs/field-calibration.md the rest).
FIELD_LEVELS: tuple[LedgerLevel, ...] = (
    _gnss(
        "position_sigma_m",
        "sourced",
        "Unicore UM982 data sheet: RTK 0.8 cm + 1 ppm horizontal (split white / correlated)",
    ),
    _gnss("correlated_sigma_m", "sourced", "UM982 data sheet, the same 0.8 cm"),
    _gnss(
        "correlated_tau_s",
        "chosen",
        "range 10-900 s of carrier-phase multipath Gauss-Markov models (Joerger & Pervan, "
        "NAVIGATION)",
    ),
    _gnss(
        "latency_s",
        "chosen",
        "range 10-110 ms: UM982 data latency < 10 ms, Trimble 5700 < 20 ms low-latency / > 100 "
        "ms synchronised, PX4 EKF2_GPS_DELAY 110 ms; plus serial transfer",
    ),
    _gnss("epoch_offset_s", "chosen", "range 0-100 ms: a 10 Hz receiver not synchronised"),
    _gnss(
        "baseline_sigma_m",
        "sourced",
        "UM982 data sheet: heading 0.1 deg at a 1 m baseline (NovAtel ALIGN: 0.2 deg)",
    ),
    _gnss(
        "canopy.float_rate_per_m",
        "sourced",
        "86 % of epochs at fixed precision under mature canopy (Forests 2023 14(4):689), "
        "with 10 s episodes at 0.4 m/s: 0.14 / (0.86 x 0.4 x 10)",
    ),
    _gnss("canopy.mean_float_s", "sourced", "RTK convergence < 10 s (u-blox ZED-F9P data sheet)"),
    _gnss(
        "canopy.float_sigma_m",
        "sourced",
        "RTK-float STD 0.091 / 0.119 m north / east, open sky (Earth Planets Space 2020, "
        "Table 3): under canopy a lower bound",
    ),
    _gnss(
        "canopy.float_tau_s",
        "chosen",
        "the low end of the 10-900 s of multipath models; no canopy measurement found",
    ),
    _gnss(
        "canopy.float_baseline_sigma_m",
        "chosen",
        "no source found (u-blox F9H: the heading is valid only when RTK fixed)",
    ),
    LedgerLevel(
        key="vehicle.gnss_antenna_m",
        kind="chosen",
        basis="a mast about 1 m above the contact plane (no measurement of the paper's vehicle)",
    ),
    LedgerLevel(
        key="vehicle.mass_kg",
        kind="chosen",
        basis="Table 1's 220 kg + 10 kg (battery, tools); the controller is told 220 kg",
    ),
    LedgerLevel(
        key="terrain.parts",
        kind="chosen",
        basis="slopes 2-3 % and 3 cm ruts read from Sec. 2.4.2 ('mild slopes', 'shallow ruts'); "
        "ISO 8608 class C, the low end of measured unpaved surfaces: an unpaved road is class C "
        "(Barbosa, ASCE J. Transp. Eng. 2011), a paddy field class D (Hue Univ. J. Sci. ARD, "
        "art. 3072; robustness set: D); first set by the earlier calibration's fit (D to C)",
    ),
    LedgerLevel(
        key="plant.soil",
        kind="chosen",
        basis="an assumed compacted orchard loam inside Wong's Table 2.3 loams",
    ),
    LedgerLevel(
        key="plant.soil_variation.sigma",
        kind="chosen",
        basis="Wong Table 2.3: loam cohesion 1.7-9.7 kPa",
    ),
    LedgerLevel(
        key="actuators.transport_delay_s",
        kind="sourced",
        basis="paper Sec. 2.4.1: RS232 <= 5 ms; Table 3: NMPC solve 32 ms mean",
    ),
    LedgerLevel(
        key="actuators.command_quantum_mps",
        kind="sourced",
        basis="one motor rpm through the 7.92 gear ratio (Table 1)",
    ),
    LedgerLevel(
        key="actuators.dead_band_mps",
        kind="chosen",
        basis="a 1:100 speed range of the 3000 rpm motor, finer than a Hall-sensor 48 V BLDC "
        "driver's 1:67 (AKT BLSD-D-02-H: 150-10000 rpm), as an encoder-fed servo drive should be",
    ),
    LedgerLevel(
        key="actuators.gain_mismatch",
        kind="chosen",
        basis="effective track radius +-2 % (tension, wear); no measurement",
    ),
    LedgerLevel(
        key="actuators.ripple_amplitude",
        kind="sourced",
        basis="chordal action of a 10-tooth sprocket (Shigley: 4.9 % peak to peak)",
    ),
    LedgerLevel(
        key="actuators.rated_torque_nm",
        kind="chosen",
        basis="2x the 60 N m rated, the low end of the 2-5x peak of servo data sheets (Yaskawa "
        "SGMAH 3.0x; '2x to 5x' of a 48 V motor sheet; no Keya sheet found); first set so that "
        "the loaded U-turns complete; the field scenarios never reach it (3x, 5x: the same means)",
    ),
)


@dataclass(frozen=True)
class HeldOutCheck:
    """A quantity of the paper's tables that no level was fitted to, simulated beside it."""

    scenario: str
    quantity: str
    simulated: float
    paper: float

    @property
    def ratio(self) -> float:
        """simulated / paper."""
        return self.simulated / self.paper if self.paper else math.nan


@dataclass(frozen=True)
class LedgerRow:
    """A level with its value as the scenario has it."""

    key: str
    value: str
    kind: LevelKind
    basis: str
    scenario: str


@dataclass(frozen=True)
class Ledger:
    """:func:`ledger`'s answer."""

    levels: list[LedgerRow]
    checks: list[HeldOutCheck]

    @property
    def fitted(self) -> list[LedgerRow]:
        """The levels that were fitted to the paper's tables."""
        return [lv for lv in self.levels if lv.kind == "fitted"]

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (JSON-ready)."""
        return {
            "levels": [asdict(lv) for lv in self.levels],
            "checks": [{**asdict(c), "ratio": c.ratio} for c in self.checks],
        }

    def markdown(self) -> str:
        """The ledger as two Markdown tables."""
        lines = [
            "Held-out targets (no level was fitted to them): simulated against the paper.",
            "",
            "| scenario | quantity | simulated | paper | ratio |",
            "|---|---|---|---|---|",
        ]
        for c in self.checks:
            lines.append(
                f"| {c.scenario} | {c.quantity} | {c.simulated:.3f} | {c.paper:.3f} "
                f"| {c.ratio:.2f}x |"
            )
        lines += [
            "",
            f"The field's levels ({len(self.fitted)} fitted to the paper's tables).",
            "",
            "| key | value | kind | basis |",
            "|---|---|---|---|",
        ]
        for lv in self.levels:
            lines.append(f"| `{lv.key}` ({lv.scenario}) | {lv.value} | {lv.kind} | {lv.basis} |")
        return "\n".join(lines) + "\n"


def _value(spec: dict[str, Any], key: str) -> str:
    node: Any = spec
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return "(off)"
        node = node[part]
    if isinstance(node, list) and all(isinstance(v, dict) and "kind" in v for v in node):
        # a composite terrain: its parts by kind (the class of an ISO 8608 part)
        return ", ".join(
            f"{v['kind']} {v['roughness_class']}" if "roughness_class" in v else str(v["kind"])
            for v in node
        )
    return str(node)


def _specs(names: set[str]) -> dict[str, dict[str, Any]]:
    from trackmpc.scenario.run import prepare

    return {name: prepare(name)[0].model_dump(mode="json") for name in sorted(names)}


def ledger(result: Any, levels: tuple[LedgerLevel, ...] | None = None) -> Ledger:
    """The ledger of a calibration run (a
    :class:`~trackmpc.analysis.calibration.CalibrationResult`, which imports this module):
    ``levels`` (default :data:`FIELD_LEVELS`) with their values from the scenarios, and the
    held-out checks of every row of ``result``."""
    chosen = FIELD_LEVELS if levels is None else levels
    specs = _specs({lv.scenario for lv in chosen})
    rows = [
        LedgerRow(lv.key, _value(specs[lv.scenario], lv.key), lv.kind, lv.basis, lv.scenario)
        for lv in chosen
    ]
    checks: list[HeldOutCheck] = []
    for r in result.rows:
        t = r.target
        candidates = (
            ("lateral std / mean", float(np.nanmean(r.spread)), r.target_spread),
            ("lateral max cm", float(np.mean(r.path_lateral_max_cm)), t.lateral_max_cm),
            (
                "lateral per heading m",
                r.lateral_over_heading_m,
                r.target_lateral_over_heading_m,
            ),
            ("longitudinal cm", float(np.mean(r.path_longitudinal_cm)), t.longitudinal_cm),
        )
        for quantity, simulated, paper in candidates:
            if math.isfinite(paper) and math.isfinite(simulated):
                checks.append(HeldOutCheck(r.scenario, quantity, simulated, paper))
    return Ledger(rows, checks)
