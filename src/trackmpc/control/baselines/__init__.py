"""Baseline trackers beside the NMPC: pure pursuit, Stanley, Kanayama and MPPI.

Each is a :class:`~trackmpc.control.supervisor.controller.SupervisedController` (the same
measurement screen, dead reckoning, reference clock, limits and stop rules as the NMPC) around its
own tracking law, with the one command shaping of :mod:`trackmpc.control.supervisor.shaping`
(turning-radius limit, ideal or slip-corrected ICR inversion, curvature-preserving amplitude
scaling), and
registered by name in :mod:`trackmpc.control.registry` (:data:`BASELINES`)::

    trackmpc.run("paper-sim", controller="stanley")
    trackmpc.run("paper-sim", controller=ControllerChoice(name="mppi", params={"samples": 2000}))

=================  =========================================================================
``pure-pursuit``   :class:`PurePursuitController` -- Coulter 1992 + along-track speed loop
``stanley``        :class:`StanleyController` -- Hoffmann et al. 2007 as a yaw-rate command
``kanayama``       :class:`KanayamaController` -- Kanayama et al. 1990 with feed-forward
``mppi``           :class:`MppiController` -- MPPI (Williams et al. 2017) in Nav2's structure
=================  =========================================================================

Default gains of pure pursuit, Stanley and Kanayama: the grid search of
``benchmarks/tune_baselines_grid.py`` on ``paper-sim`` with the noise seeds 101-103 only (never
the scenario's own seed, 1, on which comparisons are reported): score = mean over the seeds of
``lateral_cm.mean + longitudinal_cm.mean + 100 heading_rad.mean``, a run with a constraint
violation or without reaching the end of the path disqualifying; rounds extend a grid past an
edge on which the best lay.  Each config's docstring gives its grid.
"""

from __future__ import annotations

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
]

#: Registered name -> controller class, in the order of ``trackmpc controllers``.
BASELINES: dict[str, type[BaselineController]] = {
    "pure-pursuit": PurePursuitController,
    "stanley": StanleyController,
    "kanayama": KanayamaController,
    "mppi": MppiController,
}
