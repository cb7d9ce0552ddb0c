"""Scenario sets: the built-in tune/validate/test sets, their coverage, seeds and the rule that
no test run ever informs a choice."""

from __future__ import annotations

import pytest
import yaml

from trackmpc.analysis.campaign import derive_seed
from trackmpc.analysis.tune import (
    SetRole,
    builtin_sets,
    check_disjoint,
    load_set,
    run_pairs,
    set_batch,
)
from trackmpc.errors import TuneError

PAPER = ("paper-sim", "field-noload", "field-50kg", "field-100kg")


@pytest.fixture(scope="module")
def sets():
    return {name: load_set(name) for name in ("tune", "validate", "test")}


def test_the_three_sets_are_built_in_with_their_roles(sets):
    assert {"tune", "validate", "test"} <= set(builtin_sets())
    assert {n: s.role for n, s in sets.items()} == {
        "tune": SetRole.TUNE,
        "validate": SetRole.VALIDATE,
        "test": SetRole.TEST,
    }


def test_no_test_run_appears_in_the_sets_choices_are_made_on(sets):
    check_disjoint(sets["test"], [sets["tune"], sets["validate"]])
    # a second way: the (experiment, seed) pairs of every declared seed do not intersect
    test = run_pairs(sets["test"])
    assert test and not test & run_pairs(sets["tune"])
    assert not test & run_pairs(sets["validate"])
    assert not run_pairs(sets["tune"]) & run_pairs(sets["validate"])


def test_the_test_set_has_the_papers_scenarios_unchanged_and_twenty_seeds(sets):
    test = sets["test"]
    plain = {e.scenario: e for e in test.entries if not e.overrides}
    assert set(PAPER) <= set(plain)
    assert all(test.seeds_of(e).count >= 20 for e in test.entries)
    for s in ("tune", "validate"):
        assert not {e.scenario for e in sets[s].entries} & set(PAPER)


def test_held_out_test_entries_differ_in_shape_load_or_soil(sets):
    seen = [e.info() for s in ("tune", "validate") for e in sets[s].entries]
    shapes = {i.shape for i in seen}
    loads = {i.payload_kg for i in seen}
    soils = {i.soil for i in seen}
    held_out = [e for e in sets["test"].entries if e.scenario not in PAPER or e.overrides]
    assert len(held_out) >= 3
    new_shapes, new_loads, new_soils = set(), set(), set()
    for entry in held_out:
        info = entry.info()
        assert info.shape not in shapes or info.payload_kg not in loads or info.soil not in soils, (
            entry.name
        )
        new_shapes |= {info.shape} - shapes
        new_loads |= {info.payload_kg} - loads
        new_soils |= {info.soil} - soils
    assert new_shapes and new_loads and new_soils


def test_the_tune_set_covers_loads_soils_shapes_slopes_and_both_plants(sets):
    infos = [e.info() for e in sets["tune"].entries]
    assert {0.0, 50.0, 100.0} <= {i.payload_kg for i in infos}
    assert {"orchard_rows", "slalom", "keyhole_rows"} <= {i.shape for i in infos}
    assert len({i.soil for i in infos if i.plant == "dynamic"}) >= 2
    assert {i.plant for i in infos} == {"kinematic", "dynamic"}
    slopes = set()
    for e in sets["tune"].entries:
        terrain = e.scenario_spec().terrain.model_dump()
        slopes |= {
            (p["slope_x"], p["slope_y"]) for p in terrain.get("parts", []) if p["kind"] == "plane"
        }
    assert len(slopes) >= 2


def test_seeds_are_the_campaigns_and_what_a_batch_runs(sets):
    tune = sets["tune"]
    entry = tune.entries[1]
    seeds = tune.entry_seeds(entry)
    assert seeds == [derive_seed(1000, entry.scenario, {}, i) for i in range(5)]
    assert tune.entry_seeds(entry, 2) == seeds[:2]
    batch = set_batch(tune, "conventional", {"horizon_steps": 9}, seeds=2)
    assert [t.seed for t in batch.tasks[1]] == seeds[:2]
    assert batch.tasks[1][0].overrides["controller"] == {
        "variant": "conventional",
        "params": {"horizon_steps": 9},
    }
    assert batch.tasks[1][0].overrides["payload"]["mass_kg"] == 100.0
    with pytest.raises(TuneError, match="declares 5 seeds"):
        tune.entry_seeds(entry, 6)


def test_a_batch_deadline_reaches_the_controller_of_every_run(sets):
    from trackmpc.scenario.run import controller_config, prepare

    batch = set_batch(sets["tune"], "improved", {"horizon_steps": 9}, seeds=1, deadline_s=1.0)
    for tasks in batch.tasks:
        _, setup = prepare(tasks[0].scenario_source, overrides=tasks[0].overrides)
        config = controller_config(setup)
        assert config.deadline_s == 1.0 and config.ocp.horizon_steps == 9


def test_a_test_entry_reached_again_is_refused(sets, tmp_path):
    # field-50kg with a no-op override is the same experiment; with the test set's seed base it
    # shares every seed with the test set
    clash = load_set(
        {
            "name": "sneaky",
            "role": "tune",
            "seeds": {"count": 2, "base": 3000},
            "entries": [
                {
                    "scenario": "field-50kg",
                    "label": "again",
                    "overrides": {"payload": {"mass_kg": 50.0}},
                }
            ],
        }
    )
    with pytest.raises(TuneError, match=r"sneaky/again = test/field-50kg \(2 seeds\)"):
        check_disjoint(sets["test"], [clash])
    other_seeds = load_set(
        {
            "name": "fine",
            "role": "tune",
            "seeds": {"count": 2, "base": 1},
            "entries": [{"scenario": "field-50kg"}],
        }
    )
    check_disjoint(sets["test"], [other_seeds])


def test_set_files_resolve_relative_scenarios_and_reject_bad_entries(tmp_path):
    (tmp_path / "mine.yaml").write_text(
        "name: mine\nextends: slalom-trees\npayload: {mass_kg: 20.0}\n"
    )
    path = tmp_path / "set.yaml"
    path.write_text(
        yaml.safe_dump(
            {"name": "mine", "role": "validate", "seeds": 3, "entries": [{"scenario": "mine.yaml"}]}
        )
    )
    s = load_set(path)
    assert s.entries[0].info().payload_kg == 20.0 and s.seeds_of(s.entries[0]).count == 3
    bad = {
        "name": "bad",
        "role": "tune",
        "entries": [{"scenario": "slalom-trees", "overrides": {"seed": 3}}],
    }
    with pytest.raises(TuneError, match="entry 'slalom-trees'.*seed"):
        load_set(bad)
    bad["entries"][0]["overrides"] = {"payload": {"mass_kg": -1}}
    with pytest.raises(TuneError, match="entry 'slalom-trees'.*payload.mass_kg"):
        load_set(bad)
    with pytest.raises(TuneError, match="role"):
        load_set({"name": "x", "role": "train", "entries": [{"scenario": "slalom-trees"}]})
    with pytest.raises(TuneError, match="more than once"):
        load_set({"name": "x", "role": "tune", "entries": [{"scenario": "slalom-trees"}] * 2})


def test_choices_are_made_with_the_fields_sourced_receiver_and_with_precise_gnss(sets):
    """Every tune and validate entry on the dynamic plant has the field's receiver
    (field-noload's canopy model, docs/gnss-model.md) or open sky: no receiver model that was
    fitted to the paper's tables; and the tune set has both noisy and precise GNSS."""
    from trackmpc.scenario.spec import load_scenario

    field = load_scenario("field-noload").sensors.canopy.model_dump()
    levels = {k: v for k, v in field.items() if k not in ("float_rate_per_m", "zones")}
    rates: dict[str, set[float]] = {"tune": set(), "validate": set()}
    for name, rate_set in rates.items():
        for entry in sets[name].entries:
            spec = entry.scenario_spec()
            if spec.plant.model != "dynamic":
                continue
            canopy = spec.sensors.canopy.model_dump()
            rate = canopy["float_rate_per_m"]
            assert rate in (0.0, field["float_rate_per_m"]), entry.name
            assert rate == 0.0 or {k: canopy[k] for k in levels} == levels, entry.name
            rate_set.add(rate)
    assert rates["tune"] == {0.0, field["float_rate_per_m"]}
