"""The nodes' parameters and what the node builds from them (no ROS needed)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from trackmpc.errors import InvalidParameterError, UnknownControllerError
from trackmpc.estimation.prior import load_prior
from trackmpc.integrations.ros.control import node_control
from trackmpc.integrations.ros.params import (
    NodeParams,
    SimParams,
    TopicParams,
    check_changes,
    field_descriptions,
)


@pytest.mark.parametrize("cls", [NodeParams, SimParams, TopicParams])
def test_every_parameter_has_a_description(cls):
    docs = field_descriptions(cls)
    assert set(docs) == {f.name for f in fields(cls)}
    assert all(len(text) > 10 for text in docs.values()), docs


def test_changes_are_checked_with_the_projects_messages():
    node, topics = NodeParams(), TopicParams()
    assert "NodeParams.input_timeout_s = -1.0 is not allowed" in check_changes(
        node, "", {"input_timeout_s": -1.0}
    )
    assert "one of odometry, navsatfix" in check_changes(node, "", {"pose_source": "gps"})
    assert check_changes(node, "", {"pose_source": "navsatfix", "use_sim_time": True}) is None
    assert "ROS topic name" in check_changes(topics, "topics.", {"topics.fix": "a b"})
    assert check_changes(topics, "topics.", {"topics.joint_states": ""}) is None  # off
    assert check_changes(node, "", {"topics.fix": "a b"}) is None  # not this group's
    with pytest.raises(InvalidParameterError, match="attitude_source"):
        NodeParams(pose_source="navsatfix", attitude_source="pose")
    with pytest.raises(InvalidParameterError, match="realtime_factor"):
        SimParams(lockstep=False, realtime_factor=0.0)


def test_node_control_from_a_scenario_with_another_controller_and_parameters():
    control = node_control(
        NodeParams(
            scenario="paper-sim", controller="conventional", controller_params="{deadline_s: 0.08}"
        )
    )
    assert control.choice.name == "conventional"
    assert control.choice.params["deadline_s"] == 0.08
    assert control.reference is control.setup.reference
    controller = control.build()
    assert controller.name == "conventional" and controller.config.deadline_s == 0.08
    with pytest.raises(UnknownControllerError):
        node_control(NodeParams(scenario="paper-sim", controller="no-such-controller"))
    with pytest.raises(InvalidParameterError, match="no_such_field"):
        node_control(NodeParams(controller_params="{no_such_field: 1}"))
    with pytest.raises(InvalidParameterError, match="mapping"):
        node_control(NodeParams(controller_params="[1, 2]"))


def test_reference_from_a_file_or_a_topic(tmp_path):
    csv = tmp_path / "row.csv"
    csv.write_text("0,0\n8,0\n12,2\n")
    control = node_control(NodeParams(reference_file=str(csv), reference_speed_mps=0.3))
    assert control.setup is None and control.choice.name == "improved"
    assert control.reference.speed_mps.max() == pytest.approx(0.3)
    waiting = node_control(NodeParams(scenario="paper-sim", reference_topic="/plan"))
    assert waiting.reference is None
    with pytest.raises(InvalidParameterError, match="reference"):
        waiting.build()
    assert waiting.build(control.reference).reference is control.reference


def test_slip_prior_starts_the_estimator(tmp_path):
    k = [0.05, 0.08, -0.04, -0.06, 0.02, 0.03]
    path = tmp_path / "prior.yaml"
    path.write_text(
        f"format: trackmpc-slip-prior/1\nk: {k}\nstd: [0.01, 0.01, 0.01, 0.01, "
        "0.01, 0.01]\nsegments:\n  heavy:\n    k: [0.1, 0.1, -0.1, -0.1, 0.0, 0.0]\n"
        "    std: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]\n"
    )
    control = node_control(NodeParams(scenario="paper-sim", slip_prior=str(path)))
    controller = control.build()
    np.testing.assert_array_equal(controller.slip_k, k)
    heavy = node_control(
        NodeParams(scenario="paper-sim", slip_prior=str(path), slip_prior_segment="heavy")
    ).build()
    np.testing.assert_array_equal(heavy.slip_k, load_prior(path).segments["heavy"][0])
    with pytest.raises(InvalidParameterError, match="segment"):
        node_control(
            NodeParams(scenario="paper-sim", slip_prior=str(path), slip_prior_segment="light")
        )
    # a controller without slip estimation runs with k = 0 whatever the prior says
    plain = node_control(
        NodeParams(scenario="paper-sim", controller="conventional", slip_prior=str(path))
    ).build()
    np.testing.assert_array_equal(plain.slip_k, np.zeros(6))


def test_the_example_parameter_file_is_valid():
    """Every key of the shipped example is a declared parameter and every value validates."""
    from importlib import resources

    import yaml

    text = resources.files("trackmpc.integrations.ros").joinpath("params.example.yaml").read_text()
    doc = yaml.safe_load(text)
    shared = doc["/**"]["ros__parameters"]
    own = doc["trackmpc_node"]["ros__parameters"]
    TopicParams(**shared["topics"])
    params = NodeParams(**{k: (v if v != "" else None) for k, v in own.items()})
    assert params.pose_source.value == "navsatfix"
    try:  # the ROS 2 parser of parameter files, where the extra is installed
        from rclpy.parameter import parameter_dict_from_yaml_file
    except ImportError:
        return
    path = resources.files("trackmpc.integrations.ros").joinpath("params.example.yaml")
    parsed = parameter_dict_from_yaml_file(
        str(path), use_wildcard=True, target_nodes=["trackmpc_node"]
    )
    assert parsed["topics.fix"].value.string_value == "/gnss/fix"
    assert parsed["watchdog_timeout_s"].value.double_value == 1.5


def test_the_user_guide_lists_every_parameter():
    from pathlib import Path

    guide = Path(__file__).resolve().parents[3] / "docs" / "ros.md"
    if not guide.is_file():
        pytest.skip("docs/ros.md is not part of this installation")
    text = guide.read_text()
    for cls, prefix in ((NodeParams, ""), (TopicParams, "topics."), (SimParams, "")):
        for f in fields(cls):
            assert f"`{prefix}{f.name}`" in text, f"{prefix}{f.name} is not in docs/ros.md"
