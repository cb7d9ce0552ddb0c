"""The registry: names a user registers, "did you mean", one constructor order, a law that must
exist at construction, and preset files wherever a controller name is taken."""

from __future__ import annotations

import json
import warnings

import pytest

from fakeclock import FakeClock
from trackmpc import register
from trackmpc.cli import main
from trackmpc.control.baselines import KanayamaConfig, KanayamaController
from trackmpc.control.registry import (
    ControllerChoice,
    controller_names,
    resolve,
    unregister,
)
from trackmpc.control.supervisor.config import SupervisorConfig
from trackmpc.control.supervisor.controller import SupervisedController
from trackmpc.errors import InvalidParameterError, UnknownControllerError
from trackmpc.model.limits import InputLimits
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference
from trackmpc.scenario.run import run


def _line(v: float = 0.3) -> Reference:
    return Reference.from_waypoints([(0.0, 0.0), (5.0, 0.0)], speed_mps=v)


def _kanayama(context, **params):
    """A user's factory: Kanayama with its own label."""
    return KanayamaController.from_context(context, **{"name": "mine", **params})


@pytest.fixture
def registered():
    register("mine", _kanayama)
    yield "mine"
    unregister("mine")


def test_a_registered_name_runs_everywhere_a_name_is_taken(registered):
    assert controller_names()[registered] == "plugin"
    assert resolve(registered).description == "A user's factory: Kanayama with its own label."
    result = run("paper-sim", controller=registered, duration_s=1.0, clock=FakeClock())
    theirs = run("paper-sim", controller="kanayama", duration_s=1.0, clock=FakeClock())
    assert result.log.metadata["controller"]["name"] == "mine"
    assert result.log["cmd_v_sl_mps"].tolist() == theirs.log["cmd_v_sl_mps"].tolist()  # same law


def test_register_refuses_built_in_and_duplicate_names(registered):
    with pytest.raises(InvalidParameterError, match="built-in"):
        register("adaptive", _kanayama)
    with pytest.raises(InvalidParameterError, match="registered already"):
        register(registered, _kanayama)
    register(registered, _kanayama, description="again", replace_existing=True)
    assert resolve(registered).description == "again"
    with pytest.raises(InvalidParameterError, match="without ':'"):
        register("pkg:thing", _kanayama)


def test_an_unknown_name_suggests_the_closest_ones(capsys):
    with pytest.raises(UnknownControllerError, match="did you mean 'stanley'"):
        resolve("stanly")
    with pytest.raises(UnknownControllerError) as info:
        resolve("zzzz")
    assert "did you mean" not in str(info.value) and "adaptive" in str(info.value)
    assert main(["compare", "paper-sim", "--variants", "conventional,adaptve"]) == 2
    err = capsys.readouterr().err
    assert "unknown variant" in err and "did you mean 'adaptive'" in err
    assert err.count("\n") == 1


def test_every_controller_takes_vehicle_config_reference():
    ref, cfg = _line(), KanayamaConfig(k_x_per_s=0.9)
    new = KanayamaController(VehicleParams(), cfg, ref)
    with pytest.warns(DeprecationWarning, match="earlier argument order"):
        old = KanayamaController(VehicleParams(), ref, cfg)
    assert old.config == new.config and old.reference is new.reference is ref
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the keyword form is not the earlier order
        assert KanayamaController(VehicleParams(), reference=ref).config == KanayamaConfig()


def test_a_missing_law_is_an_error_at_construction():
    cfg = SupervisorConfig(name="lawless")
    with pytest.raises(InvalidParameterError, match="law = None is not allowed"):
        SupervisedController(VehicleParams(), cfg, _line(), None, InputLimits(), 0.1)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="TrackingLaw"):
        SupervisedController(VehicleParams(), cfg, _line(), object(), InputLimits(), 0.1)  # type: ignore[arg-type]


def _preset(tmp_path, params: str = "{horizon_steps: 12}"):
    path = tmp_path / "preset.yaml"
    path.write_text(
        "name: improved-short\ndescription: a shorter horizon\n"
        f"controller:\n  variant: improved\n  params: {params}\n"
    )
    return path


def test_a_preset_file_is_a_controller_wherever_a_name_is(tmp_path, capsys):
    path = _preset(tmp_path)
    by_file = run("paper-sim", controller=str(path), duration_s=1.0, clock=FakeClock())
    by_choice = run(
        "paper-sim",
        controller=ControllerChoice(name="improved", params={"horizon_steps": 12}),
        duration_s=1.0,
        clock=FakeClock(),
    )
    assert by_file.log["cmd_v_sl_mps"].tolist() == by_choice.log["cmd_v_sl_mps"].tolist()
    argv = ["compare", "paper-sim", "--variants", f"conventional,{path}", "--duration", "1"]
    assert main([*argv, "--json", "--quiet"]) == 0
    variants = json.loads(capsys.readouterr().out)["variants"]
    assert set(variants) == {"conventional", "improved-short"}  # labelled by the preset's name
    assert main(["compare", "paper-sim", "--variants", str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err
    assert "missing.yaml" in err and err.count("\n") == 1
