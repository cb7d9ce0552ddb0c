"""MCAP logs: written with ROS 2 schemas, read back with the MCAP reader and by read_mcap."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mcap_ros2", reason="mcap-ros2-support is not installed (extra 'mcap')")

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from trackmpc.io.mcap import TOPICS, MeasurementSource, load_log, read_mcap, write_mcap
from trackmpc.io.msgdefs import embedded_definitions, installed_definition, message_definition
from trackmpc.io.ros_frames import euler_from_quaternion, quaternion_from_euler
from trackmpc.io.runlog import COLUMNS, RunLog

ANGLES = [
    c
    for c in COLUMNS
    if c.startswith(("true_", "ref_")) and c.endswith(("theta_rad", "pitch_rad", "roll_rad"))
]


def _decoded(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        msgs = [(s.name, c.topic, m.log_time, d) for s, c, m, d in reader.iter_decoded_messages()]
    return meta, msgs


TYPED_APPROX = ("t_s", "meas_t_s", "meas_theta_rad", "meas_pitch_rad", "meas_roll_rad")


def _assert_same(log: RunLog, back: RunLog, angle_tol=1e-12, approx=()):
    """Equal columns; angles through quaternions (and ``approx``) to within ``angle_tol``."""
    assert len(back) == len(log)
    for name in COLUMNS:
        a, b = log[name], back[name]
        if a.dtype.kind in "fc":
            assert np.array_equal(np.isnan(a), np.isnan(b)), name
            tol = angle_tol if name in ANGLES or name in approx else 0.0
            np.testing.assert_allclose(b, a, rtol=0, atol=tol, equal_nan=True, err_msg=name)
        else:
            assert list(b) == list(a), name


def test_written_file_reads_with_the_mcap_reader(paper_run, tmp_path):
    path = write_mcap(paper_run, tmp_path / "run.mcap")
    meta, msgs = _decoded(path)
    assert set(meta) == {"trackmpc.run"} and meta["trackmpc.run"]["scenario"] == "paper-sim"
    topics = {topic for _, topic, _, _ in msgs}
    assert topics == set(TOPICS)
    for schema, topic, _, _ in msgs:
        assert schema == TOPICS[topic]
    n = len(paper_run)
    by_topic = {t: [(ns, d) for _, tt, ns, d in msgs if tt == t] for t in topics}
    assert all(len(v) == n for v in by_topic.values())
    cmd = np.array([d.data for _, d in by_topic["/trackmpc/cmd"]])
    np.testing.assert_array_equal(cmd[:, 0], paper_run["cmd_v_sl_mps"])
    np.testing.assert_array_equal(cmd[:, 1], paper_run["cmd_v_sr_mps"])
    odom = [d for _, d in by_topic["/trackmpc/odom/true"]]
    assert odom[0].header.frame_id == "map" and odom[0].child_frame_id == "base_link"
    np.testing.assert_array_equal([o.pose.pose.position.x for o in odom], paper_run["true_x_m"])
    np.testing.assert_array_equal(
        [o.twist.twist.angular.z for o in odom], paper_run["true_omega_radps"]
    )
    # orientation: checked against SciPy's intrinsic Z-Y-X rotation (an independent oracle)
    q = np.array(
        [
            [
                o.pose.pose.orientation.x,
                o.pose.pose.orientation.y,
                o.pose.pose.orientation.z,
                o.pose.pose.orientation.w,
            ]
            for o in odom
        ]
    )
    euler = np.stack(
        [paper_run["true_theta_rad"], paper_run["true_pitch_rad"], paper_run["true_roll_rad"]],
        axis=1,
    )
    ref_q = Rotation.from_euler("ZYX", euler).as_quat()
    np.testing.assert_allclose(np.abs(np.sum(q * ref_q, axis=1)), 1.0, atol=1e-12)
    times = [ns for ns, _ in by_topic["/trackmpc/cmd"]]
    assert times == [round(t * 1e9) for t in paper_run["t_s"]]
    joints = by_topic["/trackmpc/track_speeds"][3][1]
    assert list(joints.name) == ["left_track", "right_track"]
    assert list(joints.velocity) == [paper_run["meas_v_sl_mps"][3], paper_run["meas_v_sr_mps"][3]]
    diag = by_topic["/trackmpc/diagnostics"][-1][1]
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert diag.status[0].message == paper_run["status"][-1]
    assert float(values["k3"]) == paper_run["k3"][-1]


def test_read_mcap_gives_back_the_run_log(paper_run, tmp_path):
    path = write_mcap(paper_run, tmp_path / "run.mcap")
    back = read_mcap(path)
    _assert_same(paper_run, back)
    assert back.metadata == paper_run.metadata
    _assert_same(paper_run, load_log(path))


def test_typed_topics_carry_the_measurements(paper_run, tmp_path):
    """Without the raw topic (a log from other ROS nodes), within float64 of an epoch clock."""
    path = write_mcap(paper_run, tmp_path / "run.mcap", start_time_ns=1_700_000_000 * 10**9)
    back = read_mcap(path, measurement_source=MeasurementSource.TYPED)
    for name in ("meas_x_m", "meas_y_m", "meas_v_sl_mps", "meas_v_sr_mps"):
        np.testing.assert_array_equal(back[name], paper_run[name])
    for name in ("meas_theta_rad", "meas_pitch_rad", "meas_roll_rad"):
        np.testing.assert_allclose(back[name], paper_run[name], rtol=0, atol=1e-12)
    np.testing.assert_allclose(back["meas_t_s"], paper_run["meas_t_s"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(back["t_s"], paper_run["t_s"], rtol=0, atol=1e-9)


def test_missing_sensor_values_stay_missing(paper_run, tmp_path):
    cols = {k: v.copy() for k, v in paper_run.columns.items()}
    for name in ("meas_x_m", "meas_y_m", "meas_theta_rad"):
        cols[name][10:15] = np.nan  # a GNSS dropout
    cols["meas_pitch_rad"][20] = cols["meas_roll_rad"][20] = np.nan  # an IMU dropout
    for name in [c for c in COLUMNS if c.startswith("true_")]:
        cols[name][:] = np.nan  # a field log: no truth
    log = RunLog(cols, paper_run.metadata)
    path = write_mcap(log, tmp_path / "field.mcap")
    topics = {topic for _, topic, _, _ in _decoded(path)[1]}
    assert "/trackmpc/odom/true" not in topics
    for source in MeasurementSource:
        back = read_mcap(path, measurement_source=source)
        _assert_same(log, back, approx=TYPED_APPROX if source is MeasurementSource.TYPED else ())


def test_not_a_trackmpc_file(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "other.mcap"
    with path.open("wb") as fh:
        writer = Writer(fh)
        writer.start()
        writer.finish()
    with pytest.raises(ValueError, match="/trackmpc/cmd"):
        read_mcap(path)
    with pytest.raises(ValueError, match="measurement_source"):
        read_mcap(path, measurement_source="guess")


def test_quaternions_match_scipy():
    rng = np.random.default_rng(3)
    euler = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], size=(200, 3))
    q = quaternion_from_euler(euler[:, 0], euler[:, 1], euler[:, 2])
    ref = Rotation.from_euler("ZYX", euler).as_quat()
    np.testing.assert_allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-12)
    yaw, pitch, roll = euler_from_quaternion(q)
    np.testing.assert_allclose(np.stack([yaw, pitch, roll], axis=1), euler, atol=1e-12)
    assert np.all(np.isnan(euler_from_quaternion(quaternion_from_euler(np.nan, 0.1, 0.2))))


@pytest.mark.parametrize("type_name", sorted(set(TOPICS.values())))
def test_definitions_include_their_dependencies(type_name):
    text = message_definition(type_name)
    from mcap_ros2._dynamic import generate_dynamic

    assert type_name in generate_dynamic(type_name, text)
    if type_name.endswith("Odometry"):
        for dep in (
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
        ):
            assert f"MSG: {dep}\n" in text


def test_embedded_definitions_equal_the_installed_ones():
    embedded = embedded_definitions()
    installed = {name: installed_definition(name) for name in embedded}
    if any(text is None for text in installed.values()):
        pytest.skip("the ROS 2 message packages are not installed (extra 'ros')")
    for name, text in embedded.items():
        assert text == installed[name].rstrip("\n") + "\n", name


def test_fix_quality_and_sigma_round_trip(tmp_path):
    """The receiver's flag and sigma ride on /trackmpc/diagnostics (``trackmpc: gnss``)."""
    from trackmpc.scenario.run import run

    log = run(
        "field-noload",
        "conventional",
        seed=2,
        duration_s=4.0,
        overrides={"sensors": {"canopy": {"float_rate_per_m": 5.0}}},
    ).log
    assert set(log["meas_fix_quality"]) == {"rtk_fixed", "rtk_float"}
    path = write_mcap(log, tmp_path / "float.mcap")
    for source in MeasurementSource:
        back = read_mcap(path, measurement_source=source)
        assert list(back["meas_fix_quality"]) == list(log["meas_fix_quality"])
        np.testing.assert_array_equal(back["meas_position_sigma_m"], log["meas_position_sigma_m"])
