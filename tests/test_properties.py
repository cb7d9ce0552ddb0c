"""Property-based tests (hypothesis) of the safety contract and of the scenario loader.

* ``TrackingController.step`` never raises and always returns a finite command inside the
  amplitude and increment limits, for arbitrary measurement sequences (finite, NaN, +-inf, huge
  values, random timestamps) and arbitrary references (random waypoints and built-in shapes).
* The slip map gives physical ICR geometry for any finite k and any track speeds.
* The scenario loader either accepts a mutated scenario or raises ``ScenarioError`` naming the
  offending field -- never another exception type; broken YAML likewise.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from fakeclock import FakeClock
from trackmpc import Measurement, Reference, Status, TrackingController, VehicleParams
from trackmpc.control.nmpc.presets import ControllerConfig
from trackmpc.control.supervisor.screen import rate_limit, stop_command
from trackmpc.errors import ScenarioError
from trackmpc.model.limits import InputLimits
from trackmpc.model.slip_map import SlipMap
from trackmpc.reference import InvalidReferenceError
from trackmpc.scenario.spec import build, load_scenario

VEH = VehicleParams()
LIMITS = InputLimits()
VMAX, DVMAX = LIMITS.max_speed_mps, LIMITS.max_increment_mps
SLIP_MAP = SlipMap(track_gauge_m=VEH.track_gauge_m, contact_length_m=VEH.contact_length_m)
FIELDS = ("t_s", "x_m", "y_m", "theta_rad", "pitch_rad", "roll_rad", "v_sl_mps", "v_sr_mps", "z_m")
CONTROLLER_SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)

# ------------------------------------------------------------------ strategies: measurements

nonfinite = st.sampled_from([math.nan, math.inf, -math.inf])
huge = st.sampled_from([1e300, -1e300, 1e9, -1e9, 5e-324, 1.7976931348623157e308])
any_float = st.floats(allow_nan=True, allow_infinity=True)
garbage = st.one_of(nonfinite, huge, any_float)


@st.composite
def references(draw):
    """Built-in shapes or random waypoint paths (skipped when the reference is rejected)."""
    speed = draw(st.floats(0.05, 1.5))
    if draw(st.booleans()):
        shape = draw(st.sampled_from(["circle", "figure_eight", "s_curve", "straight", "rows"]))
        if shape == "circle":
            return Reference.from_shape("circle", speed, radius_m=draw(st.floats(0.5, 6.0)))
        if shape == "figure_eight":
            return Reference.from_shape("figure_eight", speed, radius_m=draw(st.floats(1.0, 5.0)))
        if shape == "s_curve":
            return Reference.from_shape(
                "s_curve",
                speed,
                amplitude_m=draw(st.floats(0.1, 3.0)),
                length_m=draw(st.floats(2.0, 15.0)),
            )
        if shape == "straight":
            return Reference.from_shape("straight", speed, length_m=draw(st.floats(0.2, 10.0)))
        return Reference.from_shape(
            "orchard_rows",
            speed,
            n_rows=2,
            row_length_m=3.0,
            row_spacing_m=draw(st.floats(1.0, 4.0)),
        )
    pts = draw(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=2, max_size=6))
    try:
        return Reference.from_waypoints(pts, speed)
    except InvalidReferenceError:
        assume(False)


@st.composite
def measurement_sequences(draw, reference):
    """Measurements near the reference, with any field possibly replaced by garbage."""
    n = draw(st.integers(1, 15))
    t0 = reference.start_time_s
    start = reference.sample(t0)
    offset = draw(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-math.pi, math.pi)))
    out = []
    for k in range(n):
        s = reference.sample(t0 + 0.1 * k)
        nominal = dict(
            t_s=0.1 * k,
            x_m=float(s.x_m) + offset[0],
            y_m=float(s.y_m) + offset[1],
            theta_rad=float(s.theta_rad) + offset[2],
            pitch_rad=0.0,
            roll_rad=0.0,
            v_sl_mps=float(s.speed_mps),
            v_sr_mps=float(s.speed_mps),
            z_m=float(start.z_m),
        )
        if draw(st.integers(0, 2)) == 0:  # about one sample in three is corrupted
            for name in draw(
                st.lists(st.sampled_from(FIELDS), min_size=1, max_size=4, unique=True)
            ):
                nominal[name] = draw(garbage)
        if draw(st.integers(0, 9)) == 0:
            nominal["t_s"] = draw(st.floats(-1e6, 1e6))  # a random timestamp
        out.append(Measurement(**nominal))
    return out


def check_command(cmd, previous):
    assert np.all(np.isfinite(cmd.u)), cmd
    assert np.all(np.abs(cmd.u) <= VMAX + 1e-12), cmd
    assert np.all(np.abs(cmd.u - previous) <= DVMAX + 1e-12), (cmd, previous)
    assert isinstance(cmd.status, Status)
    assert np.all(np.isfinite(cmd.slip_k))
    y_l, y_r, x_c = cmd.icr
    assert y_l > 0 > y_r and abs(x_c) < VEH.contact_length_m / 2


# ------------------------------------------------------------------ controller properties


@CONTROLLER_SETTINGS
@given(data=st.data(), variant=st.sampled_from(["improved", "conventional", "improved-plus"]))
def test_step_returns_finite_commands_inside_both_limits_for_any_input(data, variant):
    reference = data.draw(references())
    try:
        ctrl = TrackingController(
            VEH, ControllerConfig.preset(variant), reference, clock=FakeClock()
        )
    except InvalidReferenceError:
        assume(False)  # a cusp: rejected at construction, by design
    previous = np.zeros(2)
    for m in data.draw(measurement_sequences(reference)):
        cmd = ctrl.step(m)
        check_command(cmd, previous)
        previous = cmd.u
        event(f"status {cmd.status.value}")


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.none(),
            st.integers(),
            st.text(max_size=3),
            garbage,
            st.builds(
                Measurement,
                t_s=garbage,
                x_m=garbage,
                y_m=garbage,
                theta_rad=garbage,
                pitch_rad=garbage,
                roll_rad=garbage,
                v_sl_mps=garbage,
                v_sr_mps=garbage,
                z_m=garbage,
            ),
        ),
        min_size=1,
        max_size=12,
    )
)
def test_step_survives_garbage_objects_and_all_garbage_fields(items):
    ctrl = TrackingController(VEH, ControllerConfig.improved(), _CIRCLE, clock=FakeClock())
    previous = np.zeros(2)
    for item in items:
        cmd = ctrl.step(item)
        check_command(cmd, previous)
        previous = cmd.u


_CIRCLE = Reference.from_shape("circle", 0.4, radius_m=3.0)


@settings(max_examples=30, deadline=None)
@given(start=st.integers(0, 120), n_bad=st.integers(1, 60), seed=st.integers(0, 2**16))
def test_commands_stay_limited_through_a_fault_and_tracking_resumes(start, n_bad, seed):
    """Closed loop on an ideal plant: a burst of garbage at a random time, then clean data."""
    from trackmpc.model.kinematics import Integrator, discrete_step, wrap_angle

    rng = np.random.default_rng(seed)
    ctrl = TrackingController(VEH, ControllerConfig.improved(), _CIRCLE, clock=FakeClock())
    pose = np.array([0.0, 0.0, 0.0])
    previous = np.zeros(2)
    statuses = []
    for k in range(start + n_bad + 30):
        m = Measurement(
            t_s=0.1 * k,
            x_m=pose[0],
            y_m=pose[1],
            theta_rad=float(wrap_angle(pose[2])),
            v_sl_mps=previous[0],
            v_sr_mps=previous[1],
        )
        if start <= k < start + n_bad:
            values = {name: getattr(m, name) for name in FIELDS}
            for name in rng.choice(FIELDS, size=rng.integers(1, 5), replace=False):
                values[name] = [math.nan, math.inf, -math.inf, 1e300][rng.integers(0, 4)]
            m = Measurement(**values)
        cmd = ctrl.step(m)
        check_command(cmd, previous)
        previous = cmd.u
        statuses.append(cmd.status)
        icr = SLIP_MAP.icr(np.zeros(6), previous[0], previous[1])
        pose = discrete_step(pose, previous, icr, 0.1, integrator=Integrator.RK4)
    assert statuses[-1] in (Status.OK, Status.END_OF_PATH)  # recovered after the burst


@settings(max_examples=200, deadline=None)
@given(
    u=st.tuples(garbage, garbage), last=st.tuples(st.floats(-VMAX, VMAX), st.floats(-VMAX, VMAX))
)
def test_rate_limit_and_stop_stay_inside_both_limits(u, last):
    last = np.array(last)
    for out in (rate_limit(np.array(u, dtype=float), last, LIMITS), stop_command(last, LIMITS)):
        assert np.all(np.isfinite(out))
        assert np.all(np.abs(out) <= VMAX)
        assert np.all(np.abs(out - last) <= DVMAX + 1e-15)


# ------------------------------------------------------------------ slip map


@settings(max_examples=200, deadline=None)
@given(
    k=st.lists(st.floats(-1e6, 1e6), min_size=6, max_size=6),
    v=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    pivot=st.booleans(),
)
def test_slip_map_gives_physical_geometry_for_any_finite_k_and_speeds(k, v, pivot):
    v_l, v_r = (v[0], -v[0]) if pivot else v  # exact pivot turns: v_sl + v_sr = 0
    icr = SLIP_MAP.icr(np.array(k), v_l, v_r)
    assert math.isfinite(SLIP_MAP.turning_ratio(v_l, v_r))
    assert SLIP_MAP.y_min_m <= icr.y_l <= SLIP_MAP.y_max_m
    assert -SLIP_MAP.y_max_m <= icr.y_r <= -SLIP_MAP.y_min_m
    assert abs(icr.x_c) <= SLIP_MAP.x_c_max_m < VEH.contact_length_m / 2


# ------------------------------------------------------------------ scenario loader fuzzing

BASE = {
    "name": "fuzz",
    "description": "mutated",
    "duration_s": 20.0,
    "seed": 3,
    "reference": {
        "shape": "orchard_rows",
        "params": {"n_rows": 2, "row_length_m": 6.0, "row_spacing_m": 3.0},
        "speed_mps": 0.4,
        "smoothing": 0.0,
        "max_lateral_accel_mps2": 0.5,
        "origin_m": [0.0, 0.0],
        "heading_rad": 0.0,
    },
    "terrain": {"kind": "sinusoid", "components": [[0.1, 8.0, math.inf, 0.0]]},
    "payload": {"mass_kg": 50.0, "position_m": [0.0, 0.0, 0.45]},
    "plant": {
        "model": "kinematic",
        "soil": "compacted_orchard",
        "slip": {"turning_shift_m": 0.12},
        "patches": [
            {"x_min_m": 0.0, "x_max_m": 3.0, "y_min_m": -1.0, "y_max_m": 1.0, "scale": 1.5}
        ],
    },
    "sensors": {
        "noise": True,
        "position_sigma_m": 0.01,
        "heading_sigma_deg": 0.2,
        "encoder_ppr": 1024,
        "faults": [{"kind": "gnss_dropout", "t_start_s": 5.0, "duration_s": 1.0}],
    },
    "actuators": {"model": "first_order", "time_constant_s": 0.15, "transport_delay_s": 0.005},
    "controller": {
        "variant": "improved",
        "limits": "table2",
        "max_speed_mps": 0.6,
        "horizon_steps": 12,
        "q_weights": [50.0, 50.0, 10.0],
        "dead_reckoning_limit_s": 1.0,
        "deadline_s": 0.1,
    },
    "start": {"offset_m": [0.0, 0.5], "heading_offset_rad": 0.1},
}
WAYPOINT_BASE = dict(
    copy.deepcopy(BASE),
    reference={
        "waypoints": [[0.0, 0.0], [3.0, 0.5], [6.0, 0.0], [9.0, 1.0]],
        "speed_mps": 0.4,
        "smoothing": 0.1,
    },
)


def _paths(node, prefix=()):
    """Every key / index path of a nested dict/list."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield prefix + (key,)
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield prefix + (i,)
            yield from _paths(value, prefix + (i,))


def _parent(spec, path):
    node = spec
    for key in path[:-1]:
        node = node[key]
    return node


WRONG_VALUES = st.one_of(
    st.sampled_from(
        [
            "abc",
            "",
            [1, 2],
            [],
            {"a": 1},
            {},
            None,
            True,
            False,
            -1,
            0,
            1e12,
            -1e-3,
            math.nan,
            math.inf,
            -math.inf,
            [[1, 2], "x"],
            10**30,
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.text(max_size=8),
)


@st.composite
def mutated_scenarios(draw):
    spec = copy.deepcopy(draw(st.sampled_from([BASE, WAYPOINT_BASE])))
    mutated = []
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(spec))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(spec, path)
        key = path[-1]
        op = draw(st.sampled_from(["delete", "rename", "replace", "scale"]))
        if op == "delete":
            del parent[key]
            mutated.append(path[:-1] or path)
        elif op == "rename" and isinstance(parent, dict):
            parent[f"{key}_typo"] = parent.pop(key)
            mutated.append(path[:-1] + (f"{key}_typo",))
        elif (
            op == "scale"
            and isinstance(parent[key], (int, float))
            and not isinstance(parent[key], bool)
        ):
            parent[key] = parent[key] * draw(st.sampled_from([-1, -1e6, 1e6, 0, 1.5, math.nan]))
            mutated.append(path)
        else:
            parent[key] = draw(WRONG_VALUES)
            mutated.append(path)
    return spec, mutated


def _dotted(path):
    return ".".join(str(p) for p in path)


def _numbers(node):
    if isinstance(node, bool):
        return
    if isinstance(node, (int, float)):
        yield node
    elif isinstance(node, dict):
        for value in node.values():
            yield from _numbers(value)
    elif isinstance(node, list):
        for value in node:
            yield from _numbers(value)


def _oversized(spec):
    """A reference of kilometres (or a million rows): allowed up to 100 km, but too slow to build
    (5 cm samples) inside a fuzz loop, so kept out of it."""
    ref = spec.get("reference")
    if not isinstance(ref, dict):
        return False
    sizes = [v for key in ("waypoints", "params") for v in _numbers(ref.get(key))]
    return any(not math.isfinite(v) or abs(v) > 100.0 for v in sizes)


def _load(tmp_dir: Path, text: str):
    path = tmp_dir / "scenario.yaml"
    path.write_text(text)
    scenario = load_scenario(path)
    return build(scenario)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def test_fuzz_bases_are_valid(scratch):
    for spec in (BASE, WAYPOINT_BASE):
        setup = _load(scratch, yaml.safe_dump(spec))
        assert setup.name == "fuzz"


@settings(
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(case=mutated_scenarios())
def test_loader_accepts_or_raises_scenario_error_naming_the_field(scratch, case):
    spec, mutated = case
    assume(not _oversized(spec))
    try:
        _load(scratch, yaml.safe_dump(spec))
        event("accepted")
    except ScenarioError as exc:
        message = str(exc)
        event(
            "rejected: full path named"
            if any(_dotted(p) in message for p in mutated)
            else "rejected: section named"
        )
        # the message names the section of a mutated key, and -- unless the error is about the
        # section as a whole (e.g. a required key deleted) -- a path down to the key itself
        assert any(f"{p[0]}" in message for p in mutated), (message, mutated)
        assert any(_dotted(p[:i]) in message for p in mutated for i in range(1, len(p) + 1)), (
            message,
            mutated,
        )


YAML_TEXT = yaml.safe_dump(BASE, sort_keys=False)


@settings(
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    pos=st.integers(0, len(YAML_TEXT)),
    junk=st.sampled_from(
        [
            ":",
            "{",
            "[",
            "]",
            "}",
            "\t",
            '"',
            "'",
            "- ",
            "&a",
            "*b",
            "!!x",
            ": :",
            "\n  - [",
            "%",
            "@",
            "`",
            "\x00",
            "\n\t",
        ]
    ),
    truncate=st.booleans(),
)
def test_broken_yaml_is_a_scenario_error(scratch, pos, junk, truncate):
    text = YAML_TEXT[:pos] + junk + ("" if truncate else YAML_TEXT[pos:])
    try:
        _load(scratch, text)
        event("accepted")
    except ScenarioError as exc:
        event("rejected")
        assert str(exc)


# Gaps found by the fuzzing above, now closed in the schema.


def test_huge_waypoints_are_a_scenario_error(scratch):
    spec = dict(copy.deepcopy(WAYPOINT_BASE), terrain={"kind": "flat"})
    spec["reference"]["waypoints"] = [[0.0, 0.0], [1e12, 0.0]]
    with pytest.raises(ScenarioError, match="reference"):
        _load(scratch, yaml.safe_dump(spec))


def test_nonfinite_payload_position_is_a_scenario_error(scratch):
    spec = copy.deepcopy(BASE)
    spec["payload"]["position_m"] = [0.0, math.inf, 0.45]
    with pytest.raises(ScenarioError, match="payload"):
        _load(scratch, yaml.safe_dump(spec))
