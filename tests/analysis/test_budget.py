"""The error budget: which disturbances a scenario has, that switching one off switches only that
one off, and the shares (trackmpc.analysis.budget, ``trackmpc budget``)."""

from __future__ import annotations

import json

import pytest

from trackmpc.analysis.budget import run_budget
from trackmpc.analysis.budget_disturbances import DISTURBANCES, active_disturbances, switch_off
from trackmpc.cli import main
from trackmpc.errors import InvalidParameterError
from trackmpc.plots.budget import plot_budget
from trackmpc.scenario.spec import build, load_scenario


@pytest.mark.parametrize("name", ["field-noload", "field-50kg", "field-100kg"])
def test_switching_one_disturbance_off_leaves_the_others_on(name):
    spec = load_scenario(name).model_dump(mode="json")
    on = active_disturbances(spec)
    assert len(on) >= 15
    for d in on:
        merged = load_scenario(name, d.off(spec)).model_dump(mode="json")
        build(load_scenario(name, d.off(spec)))  # the overrides make a valid scenario
        still = {o.name for o in active_disturbances(merged)}
        assert d.name not in still
        assert still == {o.name for o in on} - {d.name}, d.name


def test_everything_off_is_clean_and_the_clean_scenarios_have_only_white_noise_and_terrain():
    spec = load_scenario("field-50kg").model_dump(mode="json")
    overrides = switch_off(spec, active_disturbances(spec))
    assert active_disturbances(load_scenario("field-50kg", overrides).model_dump(mode="json")) == []
    # two terrain parts off: both gone (the parts list is edited in turn, not replaced twice)
    both = switch_off(spec, [DISTURBANCES["ruts"], DISTURBANCES["roughness"]])
    assert [p["kind"] for p in both["terrain"]["parts"]] == ["plane"]
    clean = {
        d.name
        for d in active_disturbances(load_scenario("field-50kg-clean").model_dump(mode="json"))
    }
    assert clean == {
        "rtk_white",
        "heading_noise",
        "imu_noise",
        "slope",
        "undulation",
        "drive_delay",
    }


SMALL = """
name: small
reference: {shape: straight, params: {length_m: 3.0}, speed_mps: 0.4}
duration_s: 4.0
plant: {model: kinematic}
sensors: {position_sigma_m: 0.01, heading_sigma_deg: 0.2, latency_s: 0.1,
          imu_static_sigma_deg: 0, imu_dynamic_sigma_deg: 0}
actuators: {transport_delay_s: 0.0, gain_mismatch: [0.03, -0.03]}
"""


def test_budget_shares_are_the_relative_drops(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    result = run_budget(path, "conventional", seeds=2, alone=True)
    assert [r.name for r in result.rows] == [
        "rtk_white",
        "gnss_latency",
        "heading_noise",
        "drive_gain_mismatch",
    ]
    base = result.all_on["measured_lateral_cm"]
    base_y = result.all_on["measured_global_y_cm"]  # the paper's kind (azimuth 0 here)
    for r in result.rows:
        assert r.share["measured_lateral_cm"] == pytest.approx(
            (base - r.without["measured_lateral_cm"]) / base
        )
        assert r.share["measured_global_y_cm"] == pytest.approx(
            (base_y - r.without["measured_global_y_cm"]) / base_y
        )
        assert r.alone is not None
    # every disturbance here adds error, alone and together
    white = result.rows[0]
    assert white.share["measured_lateral_cm"] > 0.2 and white.alone["measured_lateral_cm"] > 0
    assert result.none is not None
    assert result.none["measured_lateral_cm"] < 0.5 * base
    text = result.markdown()
    assert "| rtk_white |" in text and "alone" in text
    figure = plot_budget(result, tmp_path / "budget.png")
    assert figure.stat().st_size > 10_000
    assert json.loads(json.dumps(result.to_dict()))["scenario"] == "small"


def test_budget_rejects_a_scenario_without_disturbances_and_bad_seeds(tmp_path):
    path = tmp_path / "quiet.yaml"
    path.write_text(
        "name: quiet\nreference: {shape: straight, params: {length_m: 3.0}}\n"
        "plant: {model: kinematic}\nsensors: {noise: false}\n"
        "actuators: {transport_delay_s: 0.0}\n"
    )
    with pytest.raises(InvalidParameterError, match="none of its disturbances"):
        run_budget(path)
    with pytest.raises(InvalidParameterError, match="seeds"):
        run_budget("field-noload", seeds=0)


def test_budget_command_writes_table_json_and_figure(tmp_path, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    assert (
        main(["budget", str(path), "--seeds", "1", "--duration", "2", "--json", "--out", str(out)])
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["controller"] == "conventional" and len(data["rows"]) == 4
    assert {p.name for p in out.iterdir()} == {
        "budget.md",
        "budget.json",
        "budget.png",
        ".trackmpc-manifest.json",
    }
    assert main(["budget", str(path), "--seeds", "0"]) == 2
    capsys.readouterr()
    args = ["budget", str(path), "--seeds", "1", "--duration", "2", "--quiet", "--out", str(out)]
    assert main([*args, "--overwrite"]) == 0
    assert f"written to {out}" in capsys.readouterr().out  # the folder, not an object's repr


def test_every_disturbance_has_a_description():
    assert all(d.description and d.name == key for key, d in DISTURBANCES.items())
