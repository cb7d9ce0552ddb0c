"""How a study searches and runs: :class:`StudySettings`, the arguments of
:func:`~trackmpc.analysis.tune.study.tune` and :func:`~trackmpc.analysis.tune.study.validate`
besides what they tune or evaluate (trials, seeds, the sampler's entropy, pruning, shorter runs, the
step deadline, the backend the runs execute on).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from trackmpc.errors import TuneError

__all__ = ["StudySettings"]


@dataclass(frozen=True, kw_only=True)
class StudySettings:
    """How a study searches and runs (the arguments of :func:`~trackmpc.analysis.tune.study.tune`
    besides what it tunes).

    Attributes
    ----------
    trials : int
        Trials to add in this call (>= 0; 0 only rewrites the outputs).
    seeds : int or None
        Seeds per entry (the first K each entry declares; None: all).
    seed : int
        Entropy of the sampler (:mod:`trackmpc.analysis.tune.study` docstring).
    startup_trials : int
        Trials sampled at random before TPE models the results.
    prune : bool
        Stop hopeless trials early (MedianPruner over the entries done).
    default_trial : bool
        The first trial of a new study is the controller's default parameters.
    duration_s : float or None
        Shorter runs than the scenarios' (development; recorded with the study).
    deadline_s : float or None
        The controllers' step deadline instead of the scenarios' (recorded with the study).  A
        deadline the solver meets on a loaded machine only sometimes makes results depend on
        the load (a missed deadline changes the command); a generous one (1 s) keeps them exact.
    backend, workers, scheduler
        Where the runs execute (:func:`trackmpc.analysis.campaign.execute`).
    """

    trials: int = 20
    seeds: int | None = None
    seed: int = 0
    startup_trials: int = 10
    prune: bool = True
    default_trial: bool = True
    duration_s: float | None = None
    deadline_s: float | None = None
    backend: str = "local"
    workers: int = 1
    scheduler: Any = None

    def __post_init__(self) -> None:
        for name, low in (("trials", 0), ("seed", 0), ("startup_trials", 1), ("workers", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise TuneError(
                    f"StudySettings.{name} = {value!r} is not allowed: it must be an "
                    f"integer >= {low}"
                )
        for name in ("duration_s", "deadline_s"):
            value = getattr(self, name)
            if value is not None and not (
                isinstance(value, (int, float)) and math.isfinite(value) and value > 0
            ):
                raise TuneError(
                    f"StudySettings.{name} = {value!r} is not allowed: it must be a "
                    "number of seconds > 0"
                )
