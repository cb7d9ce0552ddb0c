"""The exceptions trackmpc raises on purpose: one family rooted in :class:`TrackmpcError`.

Every error about user input is an :class:`InvalidParameterError` (a ``ValueError``), whose
message names the field, the value and what is allowed; the more specific kinds below are its
subclasses, so ``except InvalidParameterError`` (or ``except ValueError``) catches them all::

    TrackmpcError
    ├── InvalidParameterError (ValueError)
    │   ├── InvalidReferenceError      waypoints, shapes, look-up arguments
    │   ├── InvalidTerrainError        terrain kinds and parameters
    │   ├── UnknownSoilError           soil preset names
    │   ├── UnknownControllerError     controller names, module:Class strings
    │   ├── ScenarioError              scenario files (YAML, schema, building)
    │   ├── CampaignError              campaign specs and output folders
    │   └── TuneError                  scenario sets, search spaces, objectives, studies, presets
    ├── ControllerCheckError          a controller broke the safety contract (check_controller)
    └── OutputExistsError (FileExistsError)   an output folder holds results already

``TrackingController.step()`` never raises any of them for sensor data (it degrades instead).
"""

from __future__ import annotations

__all__ = [
    "CampaignError",
    "ControllerCheckError",
    "InvalidParameterError",
    "InvalidReferenceError",
    "InvalidTerrainError",
    "OutputExistsError",
    "ScenarioError",
    "TrackmpcError",
    "TuneError",
    "UnknownControllerError",
    "UnknownSoilError",
]


class TrackmpcError(Exception):
    """Root of every exception trackmpc raises on purpose."""


class InvalidParameterError(TrackmpcError, ValueError):
    """A parameter value is outside the set the model is defined for."""


class InvalidReferenceError(InvalidParameterError):
    """Waypoints, shape parameters or look-up arguments outside the allowed set."""


class InvalidTerrainError(InvalidParameterError):
    """A terrain parameter or specification is outside the allowed set."""


class UnknownSoilError(InvalidParameterError):
    """A soil preset name that is not defined."""


class UnknownControllerError(InvalidParameterError):
    """A controller name that is not registered, or a ``module:Class`` that cannot be loaded."""


class ScenarioError(InvalidParameterError):
    """A scenario could not be loaded: the message names the field and what is allowed."""


class CampaignError(InvalidParameterError):
    """A campaign specification or output folder is not usable; the message says why."""


class TuneError(InvalidParameterError):
    """A scenario set, search space, objective, study or preset is not usable; the message says
    why and what is allowed."""


class ControllerCheckError(TrackmpcError):
    """A controller broke the safety contract of :func:`trackmpc.check_controller`.

    The message lists every violation; ``report`` is the
    :class:`~trackmpc.control.check.CheckReport`.
    """

    def __init__(self, report: object) -> None:
        self.report = report
        summary = getattr(report, "summary", None)
        super().__init__(summary() if callable(summary) else str(report))


class OutputExistsError(TrackmpcError, FileExistsError):
    """The output folder already holds results and ``overwrite`` was not given."""
