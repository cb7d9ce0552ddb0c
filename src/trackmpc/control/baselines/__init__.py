"""Baseline trackers beside the NMPC: pure pursuit, Stanley, Kanayama and MPPI.

Each is a :class:`~trackmpc.control.supervisor.controller.SupervisedController` (the same
measurement
screen, dead reckoning, reference clock, limits and stop rules as the NMPC) around its own
tracking law, with the one command shaping of :mod:`trackmpc.control.supervisor.shaping`
(turning-radius
limit, ideal or slip-corrected ICR inversion, curvature-preserving amplitude scaling), and
registered in :mod:`trackmpc.control.registry` by :func:`registry_entries`::

    trackmpc.run("paper-sim", controller="stanley")
    trackmpc.run("paper-sim", controller=ControllerChoice(name="mppi", params={"samples": 2000}))

=================  =========================================================================
``pure-pursuit``   :class:`PurePursuitController` -- Coulter 1992 + along-track speed loop
``stanley``        :class:`StanleyController` -- Hoffmann et al. 2007 as a yaw-rate command
``kanayama``       :class:`KanayamaController` -- Kanayama et al. 1990 with feed-forward
``mppi``           :class:`MppiController` -- MPPI (Williams et al. 2017) in Nav2's structure
=================  =========================================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from trackmpc.control.baselines.common import BaselineConfig, BaselineController
from trackmpc.control.baselines.kanayama import KanayamaConfig, KanayamaController
from trackmpc.control.baselines.mppi import MppiConfig, MppiController
from trackmpc.control.baselines.pure_pursuit import (
    Lookahead,
    PurePursuitConfig,
    PurePursuitController,
)
from trackmpc.control.baselines.stanley import StanleyConfig, StanleyController

__all__ = [
    "BASELINES",
    "BaselineConfig",
    "BaselineController",
    "KanayamaConfig",
    "KanayamaController",
    "Lookahead",
    "MppiConfig",
    "MppiController",
    "PurePursuitConfig",
    "PurePursuitController",
    "StanleyConfig",
    "StanleyController",
    "registry_entries",
]

#: Registered name -> controller class, in the order of ``trackmpc controllers``.
BASELINES: dict[str, type[BaselineController]] = {
    "pure-pursuit": PurePursuitController,
    "stanley": StanleyController,
    "kanayama": KanayamaController,
    "mppi": MppiController,
}


def _entry(name: str, cls: type[BaselineController]) -> Any:
    from trackmpc.control.registry import ControllerEntry

    def config(context: Any, params: Mapping[str, Any]) -> Any:
        return cls.configure({"name": name, **params})

    def factory(context: Any, params: Mapping[str, Any]) -> Any:
        return cls.from_context(context, **{"name": name, **params})

    doc = (cls.__doc__ or "").strip().split("\n\n")[0]
    return ControllerEntry(
        name=name,
        kind="baseline",
        description=" ".join(doc.split()).rstrip("."),
        factory=factory,
        config=config,
    )


def registry_entries() -> list[Any]:
    """The baselines' :class:`~trackmpc.control.registry.ControllerEntry` objects."""
    return [_entry(name, cls) for name, cls in BASELINES.items()]
