import math

import pytest
import yaml

from trackmpc.errors import ScenarioError
from trackmpc.scenario.run import make_controller
from trackmpc.scenario.spec import build, builtin_scenarios, load_scenario, merge_specs

BUILTINS = (
    "paper-sim",
    "field-noload",
    "field-50kg",
    "field-100kg",
    "field-noload-clean",
    "field-50kg-clean",
    "field-100kg-clean",
)
CALIBRATED = ("field-noload", "field-50kg", "field-100kg")


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("name", BUILTINS)
def test_builtins_load_and_build(name):
    sc = load_scenario(name)
    setup = build(sc)
    assert setup.reference.length_m > 10
    assert setup.duration_s == pytest.approx(setup.reference.duration_s + 3.0)
    assert name in builtin_scenarios() and builtin_scenarios()[name]


def test_field_scenarios_use_the_dynamic_plant_and_the_paper_payloads():
    payloads = {n: load_scenario(n).payload.mass_kg for n in BUILTINS[1:]}
    assert payloads == {
        "field-noload": 0.0,
        "field-50kg": 50.0,
        "field-100kg": 100.0,
        "field-noload-clean": 0.0,
        "field-50kg-clean": 50.0,
        "field-100kg-clean": 100.0,
    }
    assert all(load_scenario(n).plant.model == "dynamic" for n in BUILTINS[1:])
    assert load_scenario("paper-sim").plant.model == "kinematic"


@pytest.mark.parametrize("name", CALIBRATED)
def test_calibrated_field_scenarios_switch_the_disturbances_on(name):
    """Each calibrated scenario is its clean one (same path, payload, seed) plus the field
    disturbances; the clean one has none of them."""
    from trackmpc.analysis.budget_disturbances import active_disturbances

    spec = load_scenario(name).model_dump(mode="json")
    clean = load_scenario(f"{name}-clean").model_dump(mode="json")
    assert spec["reference"] == clean["reference"] and spec["seed"] == clean["seed"]
    assert spec["site_azimuth_deg"] == clean["site_azimuth_deg"]  # the same rows
    assert spec["payload"]["mass_kg"] == clean["payload"]["mass_kg"]
    on = {d.name for d in active_disturbances(spec)}
    assert {
        "rtk_correlated",
        "rtk_float",
        "gnss_latency",
        "lever_arm",
        "roughness",
        "ruts",
        "soil_patches",
        "drive_dead_band",
        "drive_gain_mismatch",
        "drive_quantisation",
        "drive_ripple",
        "vehicle_mismatch",
    } <= on
    assert not {
        "rtk_correlated",
        "rtk_float",
        "gnss_latency",
        "lever_arm",
        "roughness",
        "ruts",
        "soil_patches",
    } & {d.name for d in active_disturbances(clean)}
    setup = build(load_scenario(name))
    assert setup.vehicle.gnss_antenna_m == (0.0, 0.0, 1.0)
    assert setup.controller_vehicle.gnss_antenna_m == (0.0, 0.0, 1.0)  # the controller is told
    assert setup.controller_vehicle.track_gauge_m == 0.68 != setup.vehicle.track_gauge_m
    assert setup.sensors.canopy.active and setup.plant.soil_field is not None


def test_extends_merges_mappings_and_replaces_lists(tmp_path):
    p = write(
        tmp_path,
        "name: child\nextends: field-50kg-clean\npayload: {mass_kg: 75}\nterrain: {kind: flat}\n",
    )
    sc = load_scenario(p)
    assert sc.payload.mass_kg == 75 and sc.payload.position_m == (0.0, 0.0, 0.45)
    # a terrain of another kind replaces the parent's block: the composite's parts do not carry
    assert sc.terrain.kind == "flat" and "parts" not in (sc.terrain.model_extra or {})
    base = load_scenario("field-50kg-clean")
    assert sc.reference == base.reference and sc.plant == base.plant


def test_changing_the_kind_of_a_tagged_block_replaces_it(tmp_path):
    # the README example: a sinusoid terrain over field-50kg's composite one
    p = write(
        tmp_path,
        "name: c\nextends: field-50kg\n"
        "terrain: {kind: sinusoid, components: [[0.1, 8.0, .inf, 0.0]]}\n"
        "plant: {model: kinematic}\nactuators: {model: dc_motor}\n",
    )
    sc = load_scenario(p)
    assert sc.terrain.kind == "sinusoid" and set(sc.terrain.model_extra) == {"components"}
    assert sc.plant.model == "kinematic" and sc.plant.soil == "compacted_orchard"  # the default
    assert build(sc).terrain is not None
    # same kind: merged key by key
    q = write(
        tmp_path, "name: d\nextends: paper-sim\nactuators: {time_constant_s: 0.3}\n", "q.yaml"
    )
    assert load_scenario(q).actuators.transport_delay_s == 0.005
    # another controller keeps the common settings, not the old controller's params
    r = write(
        tmp_path,
        "name: e\nextends: paper-sim\ncontroller: {variant: improved, "
        "horizon_steps: 10, params: {sideslip_compensation: true}}\n",
        "r.yaml",
    )
    child = merge_specs(
        load_scenario(r).model_dump(exclude_none=True), {"controller": {"variant": "conventional"}}
    )
    assert child["controller"]["horizon_steps"] == 10 and not child["controller"].get("params")


def test_waypoints_replace_a_base_shape_and_vice_versa(tmp_path):
    p = write(
        tmp_path, "name: c\nextends: paper-sim\nreference: {waypoints: [[0, 0], [5, 0], [10, 2]]}\n"
    )
    sc = load_scenario(p)
    assert sc.reference.shape is None and sc.reference.waypoints[-1] == [10.0, 2.0]
    assert sc.reference.speed_mps == 0.4  # other keys of the base stay
    q = write(
        tmp_path,
        f"name: d\nextends: {p}\nreference: {{shape: circle, params: {{radius_m: 2}}}}\n",
        "d.yaml",
    )
    sc2 = load_scenario(q)
    assert sc2.reference.waypoints is None and sc2.reference.params == {"radius_m": 2}


def test_merge_specs_rules():
    base = {"a": {"x": 1, "y": [1, 2]}, "b": 1}
    out = merge_specs(base, {"a": {"y": [3]}, "c": 2})
    assert out == {"a": {"x": 1, "y": [3]}, "b": 1, "c": 2} and base["a"]["y"] == [1, 2]


@pytest.mark.parametrize(
    "text,field",
    [
        (
            "name: x\nreference: {shape: circle, params: {radius_m: 2}, speed_mps: -1}\n",
            "reference.speed_mps",
        ),
        ("name: x\nreference: {shape: circle, params: {radius_m: 2}}\nbogus: 1\n", "bogus"),
        (
            "name: x\nreference: {shape: circle, params: {radius_m: 2}}\npayload: {mass_kg: abc}\n",
            "payload.mass_kg",
        ),
        ("name: x\nreference: {shape: hexagon}\n", "reference.shape"),
        (
            "name: x\nreference: {shape: circle, params: {radius_m: 2}}\nplant: {soil: mud}\n",
            "plant.soil",
        ),
        (
            "name: x\nreference: {shape: circle, params: {radius_m: 2}}\n"
            "controller: {variant: fancy}\n",
            "controller.variant",
        ),
        ("name: x\nreference: {shape: circle, waypoints: [[0, 0], [1, 1]]}\n", "reference"),
        (
            "name: x\nreference: {shape: circle, params: {radius_m: 2}}\nsite_azimuth_deg: 200\n",
            "site_azimuth_deg",
        ),
        (
            "name: x\nreference: {shape: circle, params: {radius_m: 2}}\nsite_azimuth_deg: .nan\n",
            "site_azimuth_deg",
        ),
    ],
)
def test_bad_fields_are_named(tmp_path, text, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        load_scenario(write(tmp_path, text))


def test_broken_yaml_and_unknown_names(tmp_path):
    with pytest.raises(ScenarioError, match="not valid YAML at line"):
        load_scenario(write(tmp_path, "name: x\nreference: {shape: circle\n"))
    with pytest.raises(ScenarioError, match="not a built-in"):
        load_scenario("no-such-scenario")
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.yaml")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(write(tmp_path, "- 1\n- 2\n"))


def test_extends_cycle_is_detected(tmp_path):
    write(
        tmp_path,
        "name: a\nextends: b.yaml\nreference: {shape: circle, params: {radius_m: 2}}\n",
        "a.yaml",
    )
    write(tmp_path, "name: b\nextends: a.yaml\n", "b.yaml")
    with pytest.raises(ScenarioError, match="cycle"):
        load_scenario(tmp_path / "a.yaml")


def test_build_errors_name_the_block(tmp_path):
    bad_terrain = write(
        tmp_path,
        "name: x\nreference: {shape: circle, params: {radius_m: 2}}\n"
        "terrain: {kind: plane, tilt: 3}\n",
    )
    with pytest.raises(ScenarioError, match="terrain"):
        build(load_scenario(bad_terrain))
    bad_ref = write(
        tmp_path, "name: x\nreference: {shape: circle, params: {radius_m: -2}}\n", "r.yaml"
    )
    with pytest.raises(ScenarioError, match="reference"):
        build(load_scenario(bad_ref))
    bad_slip = write(
        tmp_path,
        "name: x\nreference: {shape: circle, params: {radius_m: 2}}\nplant: {slip: {wobble: 1}}\n",
        "p.yaml",
    )
    with pytest.raises(ScenarioError, match="plant"):
        build(load_scenario(bad_slip))


def test_grid_terrain_path_is_relative_to_the_file(tmp_path):
    import numpy as np

    np.save(tmp_path / "h.npy", np.zeros((4, 4)))
    p = write(
        tmp_path,
        "name: g\nreference: {shape: straight, params: {length_m: 2}}\n"
        "terrain: {kind: grid, path: h.npy, spacing_m: 1.0}\n",
    )
    assert float(build(load_scenario(p)).terrain.height(1.0, 1.0)) == 0.0


def test_derived_limits_and_overrides(tmp_path):
    p = write(tmp_path, "name: x\nextends: field-100kg\ncontroller: {limits: derived}\n")
    lim = build(load_scenario(p)).limits
    assert lim.max_speed_mps > 0.6 and lim.max_increment_mps > 0.1  # Table 1 allows more
    q = write(
        tmp_path,
        "name: y\nextends: paper-sim\ncontroller: {variant: conventional, "
        "max_speed_mps: 0.5, q_weights: [10, 10, 1]}\n",
        "q.yaml",
    )
    setup = build(load_scenario(q))
    c = make_controller(setup)
    assert c.name == "conventional" and c.config.ocp.limits.max_speed_mps == 0.5
    assert c.config.ocp.q_weights == (10, 10, 1)
    # the scenario's NMPC settings also reach another NMPC preset run on it (compare, campaign)
    other = make_controller(setup, "improved")
    assert other.config.ocp.q_weights == (10, 10, 1) and other.limits.max_speed_mps == 0.5


def test_with_overrides_round_trip_keeps_infinite_wavelengths():
    sc = load_scenario("paper-sim").with_overrides({"seed": 9})
    assert sc.seed == 9
    comps = sc.terrain.model_extra["components"]
    assert any(math.isinf(c[2]) for c in comps)
    assert yaml.safe_dump(sc.model_dump(mode="json"))  # serialisable for the run metadata


# -- issue 10: messages that help -------------------------------------------------------------
@pytest.mark.parametrize(
    "text,words",
    [
        (
            "controller: {Np: 5}\n",
            ["field controller.Np = 5: unknown field", "did you mean 'horizon_steps'?"],
        ),  # the paper's symbol
        ("controller: {horizon_step: 5}\n", ["did you mean 'horizon_steps'?"]),  # a typo
        ("controler: {}\n", ["field controler", "did you mean 'controller'?"]),
        (
            "payload: {mass: 50}\n",
            ["field payload.mass", "did you mean 'mass_kg'?", "allowed: mass_kg, position_m"],
        ),
        (
            "sensors: {faults: [{kind: gnss_dropout, t_start: 1, duration_s: 1}]}\n",
            ["field sensors.faults.0.t_start", "did you mean 't_start_s'?"],
        ),
        (
            "plant: {slip: {turning_shift: 0.1}}\n",
            ["field plant.slip.turning_shift", "did you mean 'turning_shift_m'?"],
        ),
    ],
)
def test_an_unknown_key_gets_the_closest_allowed_one(tmp_path, text, words):
    with pytest.raises(ScenarioError) as info:
        load_scenario_and_build(write(tmp_path, "name: x\nextends: paper-sim\n" + text))
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message


def load_scenario_and_build(path):
    return build(load_scenario(path))


def test_a_missing_key_is_named_not_its_parent_mapping(tmp_path):
    path = write(
        tmp_path,
        "name: x\nextends: paper-sim\nsensors: {faults: [{kind: gnss_dropout, duration_s: 3}]}\n",
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == (
        "scenario 'x': field sensors.faults.0.t_start_s: required, but not given"
    )


def test_a_scenario_file_without_a_name_is_named_after_itself(tmp_path):
    child = load_scenario(write(tmp_path, "extends: paper-sim\nseed: 3\n", "my-variant.yaml"))
    assert child.name == "my-variant" and child.extends == "paper-sim" and child.seed == 3
    (tmp_path / "base.yaml").write_text("extends: field-50kg\nseed: 4\n")
    grandchild = load_scenario(write(tmp_path, "extends: base.yaml\n", "leaf.yaml"))
    assert grandchild.name == "leaf" and grandchild.seed == 4  # not 'base', not 'field-50kg'
    named = load_scenario(write(tmp_path, "name: explicit\nextends: paper-sim\n", "f.yaml"))
    assert named.name == "explicit"
    standalone = load_scenario(
        write(tmp_path, "reference: {shape: circle, params: {radius_m: 2}}\n", "plain.yaml")
    )
    assert standalone.name == "plain"


def test_changing_a_tagged_block_kind_replaces_the_parents_block(tmp_path):
    # the README's example: field-50kg's composite terrain has 'parts'; a sinusoid does not
    sc = load_scenario(
        write(
            tmp_path,
            "name: x\nextends: field-50kg\n"
            "terrain: {kind: sinusoid, "
            "components: [[0.1, 8, .inf, 0]]}\n"
            "plant: {model: kinematic}\n",
        )
    )
    assert sc.terrain.model_extra == {"components": [[0.1, 8, float("inf"), 0]]}
    assert sc.plant.soil == "compacted_orchard" and sc.plant.model == "kinematic"
    build(sc)


@pytest.mark.parametrize(
    "text,field",
    [
        ("sensors: {latency_s: 2.0}", "sensors.latency_s = 2.0: .*less than or equal to 1"),
        ("sensors: {canopy: {float_rate_per_m: -1}}", "sensors.canopy.float_rate_per_m = -1"),
        (
            "sensors: {canopy: {zones: [{x_min_m: 1, x_max_m: 0, y_min_m: 0, y_max_m: 1}]}}",
            "CanopyZone.x_max_m",
        ),
        ("sensors: {canopy: {rate: 1}}", "rate"),
        ("actuators: {gain_mismatch: [0.5, 0]}", "ActuatorConfig.gain_mismatch"),
        ("actuators: {dead_band: 0.1}", "dead_band"),
        ("plant: {model: dynamic, soil_variation: {sigma: 3}}", "SoilVariation.sigma"),
        ("plant: {model: kinematic, soil_variation: {sigma: 0.2}}", "soil_variation"),
        ("vehicle: {gnss_antenna_m: [0, 0]}", "gnss_antenna_m"),
        ("terrain: {kind: iso8608, roughness_class: Z}", "roughness_class"),
        ("terrain: {kind: ruts, lines: [[[0, 0], [0, 0]]]}", "RutTerrain.lines"),
    ],
)
def test_disturbance_keys_are_validated_with_the_field_named(tmp_path, text, field):
    p = write(
        tmp_path, "name: x\nreference: {shape: straight, params: {length_m: 5}}\n" + text + "\n"
    )
    with pytest.raises(ScenarioError, match=field):
        build(load_scenario(p))


def test_noise_false_switches_every_noise_source_off_but_not_the_latency():
    sc = load_scenario("field-noload", {"sensors": {"noise": False}})
    s = build(sc).sensors
    assert s.position_sigma_m == s.correlated_sigma_m == s.baseline_sigma_m == 0.0
    assert not s.canopy.active and s.latency_s == 0.05
