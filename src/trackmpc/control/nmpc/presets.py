"""The NMPC variants: :class:`ControllerConfig` (everything that defines one) and the named
presets of the registry (:data:`PRESETS`, :data:`PRESET_DESCRIPTIONS`).

``conventional``: planar model (Eq. 3), ideal ICR, u_ref = 0, no estimator, warm start from the
shifted previous solution.  ``improved``: terrain-aware model (Eq. 4) with the measured
roll/pitch, the LM slip estimate, the curvature feed-forward as u_ref and as the initial guess.
Every feature can be switched on its own for ablations.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from trackmpc._validate import FLAG, NON_NEGATIVE, POSITIVE, Choice, InstanceOf, Text, param
from trackmpc.control.nmpc.config import ErrorFrame, OcpConfig
from trackmpc.control.nmpc.offset import OffsetFrame
from trackmpc.control.nmpc.options import (
    AttitudeSource,
    InitialGuess,
    InputReference,
    PredictionModel,
)
from trackmpc.control.supervisor.config import SupervisorConfig
from trackmpc.control.supervisor.delay import DelaySource
from trackmpc.errors import UnknownControllerError
from trackmpc.estimation.ekf import EkfConfig
from trackmpc.estimation.lm import LMConfig

__all__ = ["PRESETS", "PRESET_DESCRIPTIONS", "ControllerConfig", "adaptive_config"]


@dataclass(frozen=True, kw_only=True)
class ControllerConfig(SupervisorConfig):
    """Everything that defines an NMPC variant (the supervisor's settings are inherited from
    :class:`~trackmpc.control.supervisor.config.SupervisorConfig`).

    Parameters
    ----------
    name : str
        Label used in logs and result tables.
    model : PredictionModel
        Prediction model: planar (Eq. 3) or terrain-aware (Eq. 4).
    attitude : AttitudeSource
        Roll and pitch over the horizon: measured now, or previewed along the reference; only
        used with the terrain model.
    slip_estimation : bool
        Estimate k1..k6 online with the configured estimator (the paper's LM window or the
        EKF) and use them in the model (else the ideal ICR).
    input_reference : InputReference
        What R pulls the inputs towards: zero (the paper's conventional NMPC), straight, the
        curvature feed-forward (Eqs. 7-10) or its slip-aware form.
    initial_guess : InitialGuess
        OCP initial guess: the shifted previous plan or the feed-forward.
    ocp : OcpConfig
        The optimal-control problem (Table 2 defaults).
    sideslip_compensation : bool
        Beyond the paper: subtract the crab angle ``atan2(v_y, v_x)`` that the estimated ICR
        geometry (x_c != 0) gives at the feed-forward inputs from the reference heading.  The
        paper's cost asks the body heading to equal the path tangent, which a vehicle that
        side-slips cannot do while staying on the path; Q then trades a lateral offset against
        the heading error.
    offset_integral_gain_per_s : float
        Beyond the paper: offset-free tracking, the gain k_i (1/s) of the integral of the
        cross-track error that shifts the reference laterally (:mod:`trackmpc.control.nmpc.offset`:
        cross-slopes, ruts, drive mismatch leave a steady offset otherwise); 0 = off.
    offset_limit_m : float
        Largest lateral shift of the reference by the integral (m).
    offset_frame : OffsetFrame
        ``path`` (default) or ``world``: the frame the offset integral is kept in
        (:mod:`trackmpc.control.nmpc.offset`).
    saturation_gap_mps : float
        Beyond the paper: the mean gap between a track's command and its encoder speed (m/s)
        above which the drives count as saturated (:mod:`trackmpc.control.nmpc.drive_following`;
        what the law does then: ``OcpConfig.lag_weight_saturated``); 0.3 m/s, the plausibility
        monitor's "could not follow" (:mod:`trackmpc.sim.plausibility`).
    saturation_window_s : float
        The time the gap is averaged over (s; rounded to whole control periods, at least one).

    The estimator (``LMConfig`` or ``EkfConfig``), the measurement screen and the supervisor's
    limits and reactions are :class:`~trackmpc.control.supervisor.config.SupervisorConfig`'s.
    """

    name: str = param("improved", Text())
    model: PredictionModel = param(PredictionModel.TERRAIN, Choice(PredictionModel))
    attitude: AttitudeSource = param(AttitudeSource.MEASURED, Choice(AttitudeSource))
    slip_estimation: bool = param(True, FLAG)
    input_reference: InputReference = param(InputReference.CURVATURE, Choice(InputReference))
    initial_guess: InitialGuess = param(InitialGuess.FEEDFORWARD, Choice(InitialGuess))
    ocp: OcpConfig = param(constraint=InstanceOf(OcpConfig), factory=OcpConfig)
    sideslip_compensation: bool = param(False, FLAG)
    offset_integral_gain_per_s: float = param(0.0, NON_NEGATIVE)
    offset_limit_m: float = param(0.15, POSITIVE)
    offset_frame: OffsetFrame = param(OffsetFrame.PATH, Choice(OffsetFrame))
    saturation_gap_mps: float = param(0.3, POSITIVE)
    saturation_window_s: float = param(0.5, POSITIVE)

    @classmethod
    def conventional(cls, **overrides: Any) -> ControllerConfig:
        """The paper's conventional NMPC: planar, ideal ICR, u_ref = 0, shifted warm start."""
        base = dict(
            name="conventional",
            model=PredictionModel.PLANAR,
            slip_estimation=False,
            input_reference=InputReference.ZERO,
            initial_guess=InitialGuess.SHIFTED,
        )
        return cls(**{**base, **overrides})

    @classmethod
    def improved(cls, **overrides: Any) -> ControllerConfig:
        """The paper's improved NMPC: terrain model, LM slip estimate, curvature feed-forward."""
        return cls(**{"name": "improved", **overrides})

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> ControllerConfig:
        """A named preset (see :data:`PRESETS`) with field overrides."""
        try:
            base = PRESETS[name]
        except KeyError:
            raise UnknownControllerError(
                f"controller variant {name!r} is not known: choose one "
                f"of {', '.join(sorted(PRESETS))}"
            ) from None
        return replace(base, **overrides) if overrides else base

    @property
    def period_s(self) -> float:
        """Control period Ts of the OCP (s)."""
        return self.ocp.period_s


def _presets() -> dict[str, ControllerConfig]:
    conv = ControllerConfig.conventional()
    imp = ControllerConfig.improved()
    return {
        "conventional": conv,
        "improved": imp,
        # the paper's improved NMPC with the paper-exact estimator (no random-walk prior)
        "improved-paper-lm": replace(imp, name="improved-paper-lm", estimator=LMConfig()),
        # beyond the paper: slip-aware feed-forward and terrain preview
        "improved-plus": replace(
            imp,
            name="improved-plus",
            input_reference=InputReference.CURVATURE_SLIP_AWARE,
            attitude=AttitudeSource.PREVIEW,
            sideslip_compensation=True,
        ),
        "feedforward-only": replace(
            conv,
            name="feedforward-only",
            input_reference=InputReference.CURVATURE,
            initial_guess=InitialGuess.FEEDFORWARD,
        ),
        "adaptive": adaptive_config(),
    }


def adaptive_config(**overrides: Any) -> ControllerConfig:
    """The project's recommended preset (``adaptive``): the improved NMPC plus everything
    that measurably helps on the tune set (docs/tuning.md, "The recommended preset"):

    * the EKF slip estimator (:mod:`trackmpc.estimation.ekf`) instead of the 2 s LM window: it keeps
      the information of every past sample, does not over-fit RTK noise and reports the
      covariance of k (``Command.slip_k_std``); fed only with RTK-fixed samples;
    * slip-aware feed-forward (the input reference through the estimated ICR) and the terrain
      preview of roll/pitch over the horizon (the side-slip-compensated reference heading of
      ``improved-plus`` is off: it stopped earning its place once the weights were scheduled);
    * GNSS lever-arm compensation with the measured heading, roll and pitch;
    * the position error weighted along and across the reference heading apart (a light lag
      weight, the contour error weighted as the paper weighs x and y), the lag weight raised
      once the vehicle is more than 5 cm along the path from its reference point (held back by
      its drives, it must not give up progress for heading), and raised to the RTK-fixed
      contour weight while a drive cannot follow its command
      (:mod:`trackmpc.control.nmpc.drive_following`);
    * weights scheduled on the fix quality: contour and heading weights six times higher
      (relative to the input weights) while the receiver reports RTK fixed than under float and
      worse, where the heading-heavy weights that suit decimetre float errors hold the position
      loosely;
    * measured delay compensation: each fix is advanced over its own age (its epoch time)
      with the commands in force since (a Smith predictor), and the estimator is fed the fix
      with the encoder speeds of its epoch (:mod:`trackmpc.control.supervisor.delay`);
    * offset-free tracking: the integral of the RTK-fixed cross-track error shifts the
      reference laterally (:mod:`trackmpc.control.nmpc.offset`);
    * a Gauss-Newton stopping tolerance matched to what the drives can execute.

    The weights, the horizon and the estimator's noise levels are the tune-set study's
    (``trackmpc tune adaptive``; docs/tuning.md); the measured delay was chosen after it, on the
    tune set, by the rule every tuned controller was given, and the lag weights and the
    RTK-fixed weights and the saturated-drive lag weight on the tune set (docs/tuning.md).
    """
    # The study's best trial (docs/tuning/adaptive/preset.yaml, trial 21 of adaptive@tune:
    # 24 trials on the tune set, 2 seeds per entry, objective lateral + heading normalised by
    # the conventional NMPC, search space docs/tuning/adaptive/space.yaml); the test
    # tests/control/test_adaptive.py checks the two agree.
    ocp = OcpConfig(
        horizon_steps=8,
        # chosen after the study, on the tune set (docs/tuning.md, "Lag and contour"): the
        # position error along / across the reference heading, the lag weighted 2 against the
        # contour's 50 (the study's 50 / 50 in x, y is the same cost as 50 / 50 here)
        error_frame=ErrorFrame.PATH,
        q_weights=(2.0, 50.0, 56.78649116895186),
        r_weights=(0.1476518921019117, 0.1476518921019117),
        s_weights=(5.8921892712406345, 5.8921892712406345),
        # the weights while the fix is RTK fixed: the study searched only the heading weight
        # (4.2, with the float position weights); chosen after it, on the tune set
        # (docs/tuning.md, "RTK-fixed weights"): contour 300 and heading 60, a good fix trusted
        # six times as much as a float one
        q_weights_rtk_fixed=(2.0, 300.0, 60.0),
        # chosen after the study, on the tune set (docs/tuning.md, "Far behind"): the lag
        # weight ramped from 2 at 5 cm along the path to 20 at 10 cm and beyond
        lag_weight_far=20.0,
        lag_far_m=0.05,
        # chosen on the tune set (docs/tuning.md, "Saturated drives"): while a drive trails
        # its command by more than 0.3 m/s over 0.5 s, the far lag weighted as the RTK-fixed
        # contour, so that a vehicle held back in a turn keeps going instead of tightening it
        lag_weight_saturated=300.0,
        # Gauss-Newton stops once a step changes no track speed by more than
        # 0.1 mm/s, 15x below the drives' command quantum (1.45 mm/s,
        # docs/field-calibration.md): the paper's 1e-9 m/s buys nothing the drives
        # can execute and costs 3-4 extra iterations per step.
        step_tolerance=1e-4,
    )
    base = dict(
        name="adaptive",
        input_reference=InputReference.CURVATURE_SLIP_AWARE,
        attitude=AttitudeSource.PREVIEW,
        # off since the fix-quality schedule (docs/tuning.md, "Ablation")
        sideslip_compensation=False,
        lever_arm_compensation=True,
        estimator_fix_only=True,
        estimator=EkfConfig(
            k_random_walk_sigma=0.013120133374421548, pose_process_sigma=0.057767160788607656
        ),
        # the study's 63 ms assumed delay replaced by each fix's measured age and no further
        # drive delay (docs/tuning.md, "Measured delay"); 63 ms is the age used until a fix
        # with an epoch time arrives, so a vehicle without one gets the study's total
        delay_source=DelaySource.MEASURED,
        delay_compensation_s=0.0,
        assumed_fix_age_s=0.06295498906290321,
        offset_integral_gain_per_s=0.01939935318078031,
        ocp=ocp,
    )
    return ControllerConfig(**{**base, **overrides})


#: Named controller variants.
PRESETS: dict[str, ControllerConfig] = _presets()

#: One line per preset, for ``trackmpc controllers`` and the README.
PRESET_DESCRIPTIONS: dict[str, str] = {
    "conventional": "the paper's conventional NMPC: planar model, ideal ICR, input weight "
    "towards zero",
    "improved": "the paper's improved NMPC: terrain model, LM slip estimate (with a prior), "
    "curvature feed-forward",
    "improved-paper-lm": "improved NMPC with the estimator exactly as in the paper (no prior)",
    "improved-plus": "improved + slip-aware feed-forward, terrain preview, side-slip-compensated "
    "heading",
    "feedforward-only": "conventional + the curvature feed-forward (no estimator, planar)",
    "adaptive": "recommended: improved + slip-aware feed-forward and terrain preview, the EKF "
    "slip estimator (RTK-fixed samples only), weights scheduled on the fix quality, lag and "
    "contour weighted apart (more lag weight when behind), GNSS lever-arm and measured delay "
    "compensation, offset-free (integral) lateral tracking",
}
