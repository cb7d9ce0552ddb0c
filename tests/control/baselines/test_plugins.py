"""Issue 12's acceptance test: a user writes their own controller class, registers it (module:Class
or an entry point) and gets it into the same tables -- without touching trackmpc's code."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from trackmpc.analysis.experiments import compare, table_rows
from trackmpc.control.check import check_controller
from trackmpc.control.registry import ENTRY_POINT_GROUP, controller_names, resolve
from trackmpc.scenario.run import run

#: A user's module: only trackmpc's public names (Command, Measurement, limits.enforce,
#: the ControllerContext it is given).  A proportional heading/offset law on the time-indexed
#: reference, holding its speed when a measurement is unusable.
USER_MODULE = textwrap.dedent('''
    """My own tracker (a user's module, outside trackmpc)."""
    import math

    import numpy as np

    from trackmpc import Command, Measurement, Status
    from trackmpc.model.limits import enforce


    class MyTracker:
        """A user's proportional tracker."""

        def __init__(self, context, gain=1.0, label="my-tracker"):
            self.context = context
            self.gain = float(gain)
            self.label = label
            self.reset()

        @classmethod
        def from_context(cls, context, **params):
            return cls(context, **params)

        @property
        def name(self):
            return self.label

        def reset(self, last_command=None):
            self.k = 0
            last = np.zeros(2) if last_command is None else np.asarray(last_command, float)
            self.last = np.where(np.isfinite(last), last, 0.0)

        def step(self, m):
            ref = self.context.reference.sample(self.context.period_s * self.k)
            self.k += 1
            usable = isinstance(m, Measurement) and all(
                math.isfinite(v) and abs(v) < 1e6 for v in (m.x_m, m.y_m, m.theta_rad))
            if usable:
                dx, dy = float(ref.x_m) - m.x_m, float(ref.y_m) - m.y_m
                c, s = math.cos(m.theta_rad), math.sin(m.theta_rad)
                e_x, e_y = c * dx + s * dy, -s * dx + c * dy
                e_th = math.atan2(math.sin(float(ref.theta_rad) - m.theta_rad),
                                  math.cos(float(ref.theta_rad) - m.theta_rad))
                v = float(ref.speed_mps) + self.gain * e_x
                w = float(ref.speed_mps * ref.curvature_per_m) + 4.0 * e_y + 1.5 * e_th
                b = self.context.vehicle.track_gauge_m
                target = np.array([v - 0.5 * b * w, v + 0.5 * b * w])
            else:
                target = self.last
            u = enforce(target, self.last, self.context.limits)
            self.last = u
            return Command(v_sl_mps=float(u[0]), v_sr_mps=float(u[1]),
                           status=Status.OK if usable else Status.DEAD_RECKONING,
                           reference_time_s=float(ref.t_s))
''')


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_tracker_mod.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    return "my_tracker_mod:MyTracker"


def test_module_class_runs_through_run(user_module):
    result = run("paper-sim", controller=user_module, duration_s=20.0)
    assert result.controller_name == "my-tracker"
    assert result.metrics.constraint_violations == 0
    assert result.metrics.lateral_cm.mean < 5.0
    meta = result.log.metadata["controller"]
    assert meta["class"] == "my_tracker_mod.MyTracker"


def test_module_class_lands_in_the_same_tables_as_the_nmpc(user_module):
    comp = compare("paper-sim", variants=("improved", "kanayama", user_module), duration_s=15.0)
    assert list(comp.results) == ["improved", "kanayama", "my-tracker"]
    table = comp.to_json()
    json.dumps(table)  # the compare --json object, standard JSON
    assert set(table["variants"]) == {"improved", "kanayama", "my-tracker"}
    row = table["variants"]["my-tracker"]
    assert row["constraint_violations"] == 0 and np.isfinite(row["lateral_cm"]["mean"])
    assert {r["variant"] for r in table_rows(comp)} >= {"improved", "kanayama", "my-tracker"}


def test_module_class_with_params_from_a_scenario_file(user_module, tmp_path):
    scenario = tmp_path / "mine.yaml"
    scenario.write_text(
        textwrap.dedent(f"""
        name: mine
        extends: paper-sim
        duration_s: 10
        controller: {{variant: "{user_module}", params: {{gain: 0.5, label: mine-0.5}}}}
    """)
    )
    result = run(str(scenario))
    assert result.controller_name == "mine-0.5"


def test_module_class_passes_check_controller(user_module):
    report = check_controller(user_module)
    assert report.passed and report.name == "my-tracker"


def test_an_entry_point_registers_a_controller(user_module, tmp_path, monkeypatch):
    site = tmp_path / "site"
    dist = site / "my_tracker_dist-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-tracker-dist\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\nmy-entry-tracker = my_tracker_mod:MyTracker\n"
    )
    monkeypatch.syspath_prepend(str(site))
    assert controller_names()["my-entry-tracker"] == "plugin"
    entry = resolve("my-entry-tracker")
    assert entry.kind == "plugin" and entry.description == "A user's proportional tracker."
    result = run("paper-sim", controller="my-entry-tracker", duration_s=8.0)
    assert result.controller_name == "my-tracker"
