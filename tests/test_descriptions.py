"""The built-in scenarios' descriptions and the metrics' documentation say what the data show."""

from __future__ import annotations

import re

import numpy as np
import pytest

import trackmpc.sim.metrics
from trackmpc.analysis.experiments import compare
from trackmpc.io.runlog import RunLog
from trackmpc.scenario.run import run
from trackmpc.scenario.spec import builtin_scenarios, load_scenario
from trackmpc.sim.metrics import deviations

#: Terrain words of a description -> the terrain kinds that justify them.
TERRAIN_WORDS = {
    "rut": ("ruts",),
    "undulat": ("random", "sinusoid", "iso8608"),
    "slope": ("plane", "sinusoid"),
    "flat ground": ("flat",),
    "roughness": ("iso8608",),
}


def _kinds(terrain: dict) -> set[str]:
    kinds = {terrain.get("kind", "flat")}
    for part in terrain.get("parts", ()):
        kinds |= _kinds(part)
    return kinds


@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_terrain_words_match_the_terrain(name):
    scenario = load_scenario(name)
    text = scenario.description.lower()
    kinds = _kinds(scenario.model_dump()["terrain"])
    for word, justified_by in TERRAIN_WORDS.items():
        if word in text:
            assert kinds & set(justified_by), f"{name} says {word!r} but its terrain is {kinds}"


def test_figure_eight_description_matches_its_runs():
    comp = compare("figure-eight-nominal")
    text = " ".join(comp.scenario.description.split())
    conv, imp = (comp.results[v].metrics for v in ("conventional", "improved"))
    if "millimetre" in text:  # the old claim: every deviation below 1 cm
        assert all(m.longitudinal_cm.mean < 1.0 and m.tracking_cm.max < 1.0 for m in (conv, imp))
    within = float(re.search(r"within (\d+(?:\.\d+)?) cm of the path", text).group(1))
    assert conv.tracking_cm.max < within and imp.tracking_cm.max < within
    lag = float(re.search(r"lags its reference by about (\d+(?:\.\d+)?) cm", text).group(1))
    assert conv.longitudinal_cm.mean == pytest.approx(lag, abs=0.25)
    under = float(re.search(r"by under (\d+(?:\.\d+)?) cm on average", text).group(1))
    assert imp.longitudinal_cm.mean < under


def test_metrics_use_the_reference_at_the_same_simulated_time():
    doc = " ".join(trackmpc.sim.metrics.__doc__.split())
    assert "same simulated time" in doc and "ref_t_s = start + t_k" in doc
    assert "the time the step tracked" not in doc  # the old, wrong wording
    result = run("paper-sim", duration_s=5.0)
    log, reference = result.log, result.setup.reference
    # the ref_* columns are the reference sampled at ref_t_s = start + t (the simulator)
    sample = reference.sample(reference.start_time_s + log["t_s"])
    np.testing.assert_allclose(log["ref_x_m"], sample.x_m)
    np.testing.assert_allclose(log["ref_t_s"], reference.start_time_s + log["t_s"])
    # the metric depends on those columns, not on the controller's internal reference time
    base = deviations(log, reference)
    other = dict(log.columns, ctrl_ref_t_s=log["ctrl_ref_t_s"] + 7.0)
    same = deviations(RunLog(other, log.metadata), reference)
    np.testing.assert_array_equal(base.lateral_m, same.lateral_m)
    np.testing.assert_array_equal(base.longitudinal_m, same.longitudinal_m)
