"""``trackmpc.run(...)``: the one function from scenario to result, callable as the package
attribute the docs use, with the module's other names still reachable."""

from __future__ import annotations

import subprocess
import sys

import pytest

import trackmpc
from trackmpc.scenario.run import Run, prepare, run


def test_the_package_attribute_is_the_run_function():
    result = trackmpc.run("paper-sim", controller="kanayama", duration_s=2.0, seed=3)
    same = run("paper-sim", controller="kanayama", duration_s=2.0, seed=3)
    assert isinstance(result, Run)
    assert result.metrics.lateral_cm.mean == same.metrics.lateral_cm.mean
    assert trackmpc.scenario.run.prepare is prepare and trackmpc.scenario.run.run is run


def test_a_fresh_interpreter_gets_it_without_importing_the_module_first():
    code = (
        "import trackmpc, sys; assert 'trackmpc.scenario.run' not in sys.modules; "
        "r = trackmpc.run('paper-sim', controller='stanley', duration_s=1.0); "
        "print(r.log.end_reason)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "completed"


def test_other_missing_attributes_still_raise():
    with pytest.raises(AttributeError, match="no_such_name"):
        trackmpc.no_such_name  # noqa: B018
