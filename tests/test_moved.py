"""Module paths of earlier releases still import, warn and give the module at its new home."""

from __future__ import annotations

import importlib
import sys
import warnings

import pytest

from trackmpc import _moved


def test_an_old_module_path_warns_and_is_the_new_module():
    with pytest.warns(DeprecationWarning, match="trackmpc.kinematics moved to"):
        old = importlib.import_module("trackmpc.kinematics")
    new = importlib.import_module("trackmpc.model.kinematics")
    assert old is new
    with pytest.warns(DeprecationWarning):
        from trackmpc.feedforward import curvature  # the public contract's names
    from trackmpc.model.feedforward import curvature as now

    assert curvature is now


@pytest.mark.parametrize("old", sorted(_moved.MOVED_MODULES))
def test_every_moved_module_resolves(old):
    new = _moved.new_name(f"trackmpc.{old}")
    assert new is not None and new != f"trackmpc.{old}"
    if new.startswith("trackmpc.integrations.ros."):
        pytest.importorskip("rclpy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        assert importlib.import_module(f"trackmpc.{old}") is importlib.import_module(new)


def test_a_moved_package_maps_its_submodules():
    assert _moved.new_name("trackmpc.tune.study") == "trackmpc.analysis.tune.study"
    assert _moved.new_name("trackmpc.tune.preset") == "trackmpc.scenario.preset"
    assert _moved.new_name("trackmpc.model.kinematics") is None  # not moved
    assert _moved.new_name("numpy") is None


def test_old_module_names_that_became_packages_forward_their_names():
    with pytest.warns(DeprecationWarning, match="trackmpc.scenario.spec.load_scenario"):
        from trackmpc.scenario import load_scenario
    from trackmpc.scenario.spec import load_scenario as now

    assert load_scenario is now
    with pytest.warns(DeprecationWarning):
        from trackmpc.control.supervisor import SupervisedController  # noqa: F401
    with pytest.raises(ImportError):
        from trackmpc.scenario import no_such_name  # noqa: F401


def test_a_removed_package_forwards_its_names_and_modules():
    with pytest.warns(DeprecationWarning):
        from trackmpc.logs import identify_slip
    from trackmpc.estimation.identify import identify_slip as now

    assert identify_slip is now
    sys.modules.pop("trackmpc.logs.prior", None)  # imported by an earlier test of this file
    with pytest.warns(DeprecationWarning):
        old = importlib.import_module("trackmpc.logs.prior")
    assert old is importlib.import_module("trackmpc.estimation.prior")


def test_import_trackmpc_is_lazy_about_casadi_and_the_controllers():
    import subprocess

    code = (
        "import sys, trackmpc, trackmpc.formatting, trackmpc.interfaces, trackmpc.errors\n"
        "assert 'casadi' not in sys.modules, 'casadi imported'\n"
        "assert 'trackmpc.control.nmpc.controller' not in sys.modules\n"
        "from trackmpc import TrackingController, Measurement\n"
        "assert 'casadi' in sys.modules and TrackingController.__name__ == 'TrackingController'\n"
        "assert {'TrackingController', 'run', 'register'} <= set(dir(trackmpc))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
