"""The NMPC trajectory-tracking controller of the paper: Measurement in, Command out.

:class:`TrackingController` is the NMPC law inside the safety supervisor of
:mod:`trackmpc.control.supervisor.controller` (measurement screen, dead reckoning, slip estimator,
reference clock, fallbacks, command shaping; the reliability rules are in its docstring, the
fault names in docs/controller-notes.md).  The law itself -- feed-forward, input reference and the
OCP of Eq. 11, one step of Fig. 3 of the paper -- is :class:`~trackmpc.control.nmpc.law.NmpcLaw`;
its configuration and the named variants are :mod:`~trackmpc.control.nmpc.presets`.
"""

from __future__ import annotations

from typing import cast

from trackmpc.control.law import Clock
from trackmpc.control.nmpc.law import NmpcLaw, SolveObserver
from trackmpc.control.nmpc.ocp import TrackingOcp
from trackmpc.control.nmpc.presets import ControllerConfig
from trackmpc.control.supervisor.controller import SupervisedController
from trackmpc.estimation.lm import SlipEstimator
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference

__all__ = ["TrackingController"]


class TrackingController(SupervisedController):
    """NMPC trajectory-tracking controller of a tracked vehicle (the vehicle-facing API).

    Parameters
    ----------
    vehicle : VehicleParams
        What the controller knows of the vehicle (Table 1 unless measured otherwise).
    config : ControllerConfig, optional
        Defaults to the ``improved`` preset.
    reference : Reference
        The trajectory to track.
    solve_observer : callable, optional
        Called after every OCP solve with (parameters, initial guess, solution); for benchmarks
        and solver studies (for example re-solving the same problems with IPOPT).
    ocp : TrackingOcp, optional
        The compiled OCP to use (default: built from ``config.ocp``).
    estimator : SlipEstimator, optional
        The slip estimator to use (default: built from ``config.estimator``, the LM window or
        the EKF).
    clock : callable, optional
        Monotonic clock in seconds for the deadline and step times (default
        ``time.perf_counter``).

    Examples
    --------
    >>> controller = TrackingController(VehicleParams(), ControllerConfig.improved(), reference)
    >>> command = controller.step(measurement)        # every 100 ms
    >>> drive.set_speeds(command.v_sl_mps, command.v_sr_mps)
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        config: ControllerConfig | None = None,
        reference: Reference | None = None,
        solve_observer: SolveObserver | None = None,
        *,
        ocp: TrackingOcp | None = None,
        estimator: SlipEstimator | None = None,
        clock: Clock | None = None,
    ) -> None:
        config = config if config is not None else ControllerConfig.improved()
        if not isinstance(config, ControllerConfig):
            from trackmpc.errors import InvalidParameterError

            raise InvalidParameterError(
                f"config = {config!r} is not allowed: it must be a ControllerConfig"
            )

        # the supervisor rejects a missing reference (InvalidParameterError)
        def nmpc_law(sup: SupervisedController) -> NmpcLaw:
            return NmpcLaw(
                vehicle, config, sup.reference, sup.slip_map, ocp, sup._clock, solve_observer
            )

        super().__init__(
            vehicle,
            config,
            cast(Reference, reference),
            nmpc_law,
            config.ocp.limits,
            config.period_s,
            estimator=estimator,
            clock=clock,
        )
        self.config: ControllerConfig = config

    @property
    def law(self) -> NmpcLaw:
        """The NMPC law this controller runs."""
        return cast(NmpcLaw, self._law)

    @property
    def ocp(self) -> TrackingOcp:
        """The compiled OCP (for diagnostics and benchmarks)."""
        return self.law.ocp
