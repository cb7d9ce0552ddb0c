"""A vehicle's own ROS 2 bag (sqlite3 and MCAP storage, written with rosbags): NavSatFix, Imu and
JointState of the synthetic 1.4x-width skid-steer, identified with a topic map."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from eq5_plant import eq5_log
from trackmpc.cli import main
from trackmpc.errors import InvalidParameterError
from trackmpc.estimation.validation import width_multiplier_k
from trackmpc.io.ros_frames import quaternion_from_euler
from trackmpc.model.slip_map import SlipMap

rosbags = pytest.importorskip("rosbags")
pymap3d = pytest.importorskip("pymap3d")

LAT, LON, ALT = 45.0, 7.5, 250.0  # a field's datum (WGS-84)


def _write_bag(path, storage, seconds=150.0, receive_delay_ns=20_000_000):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    log = eq5_log(width_multiplier_k(1.4, SlipMap()), duration_s=seconds, seed=5)
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    t0 = 1_700_000_000_000_000_000
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        fix = writer.add_connection("/gps/fix", "sensor_msgs/msg/NavSatFix", typestore=ts)
        imu = writer.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
        joints = writer.add_connection("/joints", "sensor_msgs/msg/JointState", typestore=ts)
        for i in range(len(log)):
            ns = t0 + int(round(1e9 * float(log["meas_t_s"][i])))
            header = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                frame_id="base_link",
            )
            lat, lon, alt = pymap3d.enu2geodetic(
                float(log["meas_x_m"][i]), float(log["meas_y_m"][i]), 0.0, LAT, LON, ALT
            )
            status = T["sensor_msgs/msg/NavSatStatus"](status=2, service=1)
            cov = np.diag([1e-4, 1e-4, 4e-4]).ravel()
            msg = T["sensor_msgs/msg/NavSatFix"](
                header=header,
                status=status,
                latitude=lat,
                longitude=lon,
                altitude=alt,
                position_covariance=cov,
                position_covariance_type=2,
            )
            writer.write(fix, ns + receive_delay_ns, ts.serialize_cdr(msg, msg.__msgtype__))
            q = quaternion_from_euler(
                float(log["meas_theta_rad"][i]),
                float(log["meas_pitch_rad"][i]),
                float(log["meas_roll_rad"][i]),
            )
            vec = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
            msg = T["sensor_msgs/msg/Imu"](
                header=header,
                orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
                orientation_covariance=np.zeros(9),
                angular_velocity=vec,
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=vec,
                linear_acceleration_covariance=np.zeros(9),
            )
            writer.write(imu, ns + receive_delay_ns, ts.serialize_cdr(msg, msg.__msgtype__))
            msg = T["sensor_msgs/msg/JointState"](
                header=header,
                name=["track_l", "track_r"],
                position=np.zeros(2),
                velocity=np.array([log["meas_v_sl_mps"][i], log["meas_v_sr_mps"][i]]),
                effort=np.zeros(2),
            )
            writer.write(joints, ns + receive_delay_ns, ts.serialize_cdr(msg, msg.__msgtype__))
    return log


def _map(tmp_path):
    path = tmp_path / "topics.yaml"
    path.write_text(
        "pose_source: navsatfix\nheading_source: imu\nattitude_source: imu\n"
        "topics: {fix: /gps/fix, imu: /imu, joint_states: /joints, left_joint: track_l, "
        "right_joint: track_r}\n"
    )
    return path


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_bag_is_the_same_run_log_as_its_data(tmp_path, storage):
    from trackmpc.integrations.ros.bag_log import read_bag

    truth = _write_bag(tmp_path / "bag", storage, seconds=20.0)
    log = read_bag(tmp_path / "bag", _map(tmp_path))
    n = min(len(log), len(truth))
    assert n >= 199
    # header stamps, not the receive time: the samples line up with the plant's
    assert np.allclose(log["meas_t_s"][:n] - log["meas_t_s"][0], truth["meas_t_s"][:n])
    # ENU of the first fix's datum: positions relative to the first sample, to 1 mm
    dx = log["meas_x_m"][:n] - (truth["meas_x_m"][:n] - truth["meas_x_m"][0])
    dy = log["meas_y_m"][:n] - (truth["meas_y_m"][:n] - truth["meas_y_m"][0])
    assert np.max(np.hypot(dx, dy)) < 1e-3
    heading = np.angle(np.exp(1j * (log["meas_theta_rad"][:n] - truth["meas_theta_rad"][:n])))
    assert np.max(np.abs(heading)) < 1e-9
    # stamps are whole ns: the grid falls within 1 ns of a sample (speeds change < 1 m/s^2)
    assert np.allclose(log["meas_v_sl_mps"][:n], truth["meas_v_sl_mps"][:n], rtol=0, atol=1e-8)
    assert set(log["meas_fix_quality"]) == {"rtk_fixed"}
    assert any("ENU origin: the first fix" in note for note in log.metadata["notes"])


def test_identify_from_a_bag_finds_the_wide_track(tmp_path, capsys):
    _write_bag(tmp_path / "bag", "mcap")
    argv = ["identify", str(tmp_path / "bag"), "--topics", str(_map(tmp_path))]
    assert main([*argv, "--gauge-m", "0.68", "--bootstrap", "0", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["parameters"]}
    k = [rows[f"k{i}"]["value"] for i in range(1, 7)]
    assert abs((0.68 + k[1] - k[3]) / (1.4 * 0.68) - 1.0) < 0.05  # heading measured: closer
    assert math.isfinite(k[0])


def test_a_missing_topic_is_one_line(tmp_path, capsys):
    from trackmpc.integrations.ros.bag_log import read_bag, read_topic_map

    _write_bag(tmp_path / "bag", "sqlite3", seconds=2.0)
    with pytest.raises(
        InvalidParameterError, match="topic '/joint_states' \\(joints\\) is missing"
    ):
        read_bag(
            tmp_path / "bag",
            {"pose_source": "navsatfix", "topics": {"fix": "/gps/fix", "imu": "/imu"}},
        )
    with pytest.raises(InvalidParameterError, match="topic map key 'speed'"):
        read_topic_map({"speed": 1})
    with pytest.raises(InvalidParameterError, match="topics.gnss"):
        read_topic_map({"topics": {"gnss": "/x"}})
    assert main(["identify", str(tmp_path / "bag"), "--topics", str(tmp_path / "no.yaml")]) == 2
    assert "--topics" in capsys.readouterr().err
