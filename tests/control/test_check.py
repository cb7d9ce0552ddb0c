"""check_controller: every shipped controller passes; each kind of broken controller is caught."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc import Command, Measurement, check_controller
from trackmpc.control.baselines import BASELINES
from trackmpc.control.check import default_reference
from trackmpc.control.check_report import ViolationKind
from trackmpc.control.nmpc.presets import PRESETS
from trackmpc.control.registry import resolve
from trackmpc.errors import ControllerCheckError, InvalidParameterError, TrackmpcError


@pytest.mark.parametrize("name", [*PRESETS, *BASELINES])
def test_every_registered_controller_passes(name):
    report = check_controller(name)
    assert report.passed, report.summary()
    assert report.name == name
    assert len(report.cases) > 40 and report.steps > 1000


def test_a_ready_controller_and_a_factory_pass_too():
    entry = resolve("kanayama")
    from trackmpc.control.registry import ControllerContext
    from trackmpc.model.vehicle import VehicleParams

    ticks = iter(range(1, 10**9))
    context = ControllerContext(
        vehicle=VehicleParams(), reference=default_reference(), clock=lambda: 1e-6 * next(ticks)
    )  # no wall-clock deadlines
    assert check_controller(entry.factory(context, {})).passed
    assert check_controller(lambda ctx: entry.factory(ctx, {"k_x_per_s": 2.0})).passed


# -- broken controllers, one defect each ------------------------------------------------------
class Still:
    """Commands rest, always: satisfies the contract (the base of the broken ones)."""

    name = "still"

    def reset(self, last_command=None):
        self.last = np.zeros(2) if last_command is None else np.asarray(last_command, float)

    def command(self, m):
        # decelerate towards rest within one increment
        return np.clip(np.zeros(2), self.last - 0.1, self.last + 0.1)

    def step(self, m):
        u = self.command(m)
        self.last = u
        return Command(v_sl_mps=float(u[0]), v_sr_mps=float(u[1]))


class RaisesOnNaN(Still):
    def command(self, m):
        if any(math.isnan(getattr(m, f)) for f in ("x_m", "y_m", "theta_rad")):
            raise ValueError("NaN in the measurement")
        return super().command(m)


class RaisesOnForeignObjects(Still):
    def command(self, m):
        _ = m.x_m + 0.0
        return super().command(m)


class ReturnsNaN(Still):
    def command(self, m):
        nan = isinstance(m, Measurement) and math.isnan(m.y_m)
        return np.full(2, np.nan) if nan else super().command(m)


class TooFast(Still):
    def command(self, m):
        return np.clip(self.last + 0.1, -1.0, 0.7)  # creeps up past the 0.6 m/s limit


class Jumps(Still):
    def command(self, m):
        return np.array([0.4, 0.4])  # from rest in one step


class NotACommand(Still):
    def step(self, m):
        return (0.0, 0.0)


class Nondeterministic(Still):
    rng = np.random.default_rng()  # unseeded and never reset

    def command(self, m):
        return np.clip(np.full(2, 0.05 * self.rng.random()), self.last - 0.1, self.last + 0.1)


class ResetRaises(Still):
    def __init__(self):
        self.last = np.zeros(2)

    def reset(self, last_command=None):
        raise RuntimeError("cannot reset")


class Nameless(Still):
    name = ""


def test_a_correct_controller_passes():
    assert check_controller(Still()).passed


@pytest.mark.parametrize(
    "cls, kind, case",
    [
        (RaisesOnNaN, ViolationKind.RAISED, "x_m=nan"),
        (RaisesOnForeignObjects, ViolationKind.RAISED, "not_a_measurement:None"),
        (ReturnsNaN, ViolationKind.LIMITS, "y_m=nan"),
        (TooFast, ViolationKind.LIMITS, "nominal"),
        (Jumps, ViolationKind.LIMITS, "nominal"),
        (NotACommand, ViolationKind.NOT_A_COMMAND, "nominal"),
        (Nondeterministic, ViolationKind.NONDETERMINISTIC, "nominal replay"),
        (ResetRaises, ViolationKind.RESET_RAISED, "nominal replay"),
        (Nameless, ViolationKind.NAME, "name"),
    ],
)
def test_each_kind_of_violation_is_caught(cls, kind, case):
    report = check_controller(cls(), raise_on_failure=False)
    assert not report.passed
    found = {(v.kind, v.case) for v in report.violations}
    assert (kind, case) in found, report.summary()
    # only the defect planted is reported
    assert {v.kind for v in report.violations} == {kind}
    with pytest.raises(ControllerCheckError) as err:
        check_controller(cls())
    assert isinstance(err.value, TrackmpcError)
    where = [(v.case, v.step, v.kind) for v in report.violations]
    assert [(v.case, v.step, v.kind) for v in err.value.report.violations] == where
    message = str(err.value)
    assert len(message.splitlines()) == 1 + len(report.violations)
    assert case in message


def test_limit_messages_say_which_limit():
    messages = {
        cls: str(check_controller(cls(), raise_on_failure=False).violations[0])
        for cls in (ReturnsNaN, TooFast, Jumps)
    }
    assert "not finite" in messages[ReturnsNaN]
    assert "amplitude" in messages[TooFast]
    assert "from the previous" in messages[Jumps]


def test_fuzz_is_seeded():
    """A controller that fails only on a value the fuzz case draws (a heading of 1e300) is
    caught there, at the same steps for the same seed and elsewhere for another."""

    class RaisesOnHugeHeading(Still):
        def command(self, m):
            if isinstance(m, Measurement) and m.theta_rad == 1e300:
                raise OverflowError("heading 1e300")
            return super().command(m)

    def fuzz_steps(seed):
        report = check_controller(RaisesOnHugeHeading(), raise_on_failure=False, seed=seed)
        assert {v.case for v in report.violations} <= {"fuzz", "fuzz replay"}
        return [v.step for v in report.violations if v.case == "fuzz"]

    assert fuzz_steps(3) == fuzz_steps(3) and fuzz_steps(3)
    assert fuzz_steps(4) != fuzz_steps(3)


def test_not_a_controller_is_rejected():
    with pytest.raises(InvalidParameterError, match="controller_or_factory"):
        check_controller(42)
