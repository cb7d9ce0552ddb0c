"""Writing MCAP logs: a :class:`~trackmpc.io.runlog.RunLog`, or a run step by step, to MCAP.

:func:`write_mcap` writes a whole log, :class:`McapLogWriter` one control step at a time (the
ROS 2 nodes stream their logs), :func:`step_diagnostics` is one step's
``/trackmpc/diagnostics`` message.  The topics and what each carries are described in
:mod:`trackmpc.io.mcap`, which re-exports these names.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.errors import InvalidParameterError
from trackmpc.io.files import to_json_text
from trackmpc.io.mcap_topics import (
    _CMD_FIELDS,
    _CONTROLLER_STATUS,
    _DIAGNOSTIC_KEYS,
    _TRUTH_STATUS,
    _TRUTH_TOPICS,
    MEASUREMENT_FIELDS,
    METADATA_NAME,
    TOPICS,
)
from trackmpc.io.msgdefs import message_definition
from trackmpc.io.ros_frames import ns_from_seconds
from trackmpc.io.ros_messages import (
    DIAGNOSTIC_OK,
    WORLD_FRAME,
    diagnostic_array,
    diagnostic_level,
    diagnostic_status,
    float64_array,
    header,
    imu,
    joint_state,
    odometry,
    pose,
)
from trackmpc.io.runlog import COLUMNS, RunLog

__all__ = ["McapLogWriter", "step_diagnostics", "write_mcap"]


def step_diagnostics(ns: int, row: dict[str, Any], with_truth: bool) -> dict[str, Any]:
    """The ``/trackmpc/diagnostics`` message (a dict) of one step's RunLog row."""
    statuses = []
    for name, keys in _DIAGNOSTIC_KEYS.items():
        if name == _TRUTH_STATUS and not with_truth:
            continue
        message = str(row["status"]) if name == _CONTROLLER_STATUS else ""
        level = diagnostic_level(message) if name == _CONTROLLER_STATUS else DIAGNOSTIC_OK
        statuses.append(diagnostic_status(name, level, message, {k: row[k] for k in keys}))
    return diagnostic_array(ns, statuses)


def _step_messages(
    row: dict[str, Any], start_ns: int, with_truth: bool
) -> list[tuple[str, dict[str, Any], int]]:
    """(topic, message, log time) of one control step."""
    t_ns = ns_from_seconds(row["t_s"], start_ns)
    m_ns = ns_from_seconds(row["meas_t_s"], start_ns) if math.isfinite(row["meas_t_s"]) else t_ns
    out = []
    if with_truth:
        true_pose = pose(
            row["true_x_m"],
            row["true_y_m"],
            row["true_z_m"],
            row["true_theta_rad"],
            row["true_pitch_rad"],
            row["true_roll_rad"],
        )
        out.append(
            (
                "/trackmpc/odom/true",
                odometry(
                    t_ns, true_pose, row["true_vx_mps"], row["true_vy_mps"], row["true_omega_radps"]
                ),
            )
        )
        out.append(
            (
                "/trackmpc/track_speeds/true",
                joint_state(t_ns, row["true_v_sl_mps"], row["true_v_sr_mps"]),
            )
        )
    measured = pose(row["meas_x_m"], row["meas_y_m"], 0.0, row["meas_theta_rad"])
    out += [
        ("/trackmpc/odom/measured", odometry(m_ns, measured, 0.0, 0.0, 0.0)),
        ("/trackmpc/imu", imu(m_ns, row["meas_pitch_rad"], row["meas_roll_rad"])),
        ("/trackmpc/track_speeds", joint_state(m_ns, row["meas_v_sl_mps"], row["meas_v_sr_mps"])),
        ("/trackmpc/cmd", float64_array(("v_sl_mps", "v_sr_mps"), [row[c] for c in _CMD_FIELDS])),
        (
            "/trackmpc/reference",
            {
                "header": header(t_ns, WORLD_FRAME),
                "pose": pose(
                    row["ref_x_m"],
                    row["ref_y_m"],
                    row["ref_z_m"],
                    row["ref_theta_rad"],
                    row["ref_pitch_rad"],
                    row["ref_roll_rad"],
                ),
            },
        ),
        ("/trackmpc/diagnostics", step_diagnostics(t_ns, row, with_truth)),
        (
            "/trackmpc/measurement",
            float64_array(MEASUREMENT_FIELDS, [float(row[c]) for c in MEASUREMENT_FIELDS]),
        ),
    ]
    return [(topic, msg, t_ns) for topic, msg in out]


class McapLogWriter:
    """An MCAP log written one control step at a time (the ROS 2 nodes stream their logs).

    Steps go to a temporary file beside ``path`` (``.<name>.part``) as they come; :meth:`close`
    adds the run metadata and renames it to ``path``, so a finished log appears whole, and a
    process that dies leaves only the partial file (which MCAP readers can still recover).

    Parameters
    ----------
    path : str or Path
        The log to write.
    with_truth : bool
        Write the simulation-truth topics (``/trackmpc/odom/true``, ``.../track_speeds/true``)
        and the ``trackmpc: simulator truth`` diagnostics.
    start_time_ns : int
        Time of ``t_s = 0`` on the file's clock (ns since the Unix epoch); 0 keeps simulation time.
    """

    def __init__(self, path: str | Path, *, with_truth: bool, start_time_ns: int = 0) -> None:
        from mcap_ros2.writer import Writer

        if (
            isinstance(start_time_ns, bool)
            or not isinstance(start_time_ns, (int, np.integer))
            or start_time_ns < 0
        ):
            raise InvalidParameterError(
                f"write_mcap.start_time_ns = {start_time_ns!r} is not "
                "allowed: it must be an integer >= 0"
            )
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.start_time_ns = int(start_time_ns)
        self.with_truth = bool(with_truth)
        self.steps = 0
        self._part = self.path.with_name(f".{self.path.name}.part")
        self._file = self._part.open("wb")
        self._writer = Writer(self._file)
        self._schemas: dict[str, Any] = {}
        for topic, type_name in TOPICS.items():
            if (self.with_truth or topic not in _TRUTH_TOPICS) and type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_msgdef(
                    type_name, message_definition(type_name)
                )

    def write_row(self, row: dict[str, Any]) -> None:
        """Write the messages of one control step (a RunLog row: every column, plain scalars)."""
        row = {name: _python(value) for name, value in row.items()}
        for topic, message, ns in _step_messages(row, self.start_time_ns, self.with_truth):
            self._writer.write_message(
                topic,
                self._schemas[TOPICS[topic]],
                message,
                log_time=ns,
                publish_time=ns,
                sequence=self.steps,
            )
        self.steps += 1

    def close(self, metadata: dict[str, Any]) -> Path:
        """Add the run metadata (the ``trackmpc.run`` record), finish the file, rename
        it."""
        self._writer.add_metadata(
            METADATA_NAME,
            {
                "json": to_json_text(metadata, indent=None),
                "start_time_ns": str(self.start_time_ns),
                **{
                    k: str(metadata.get(k, ""))
                    for k in ("scenario", "variant", "seed", "trackmpc_version")
                },
            },
        )
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self._part, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the partial file."""
        self._file.close()
        self._part.unlink(missing_ok=True)


def write_mcap(log: RunLog, path: str | Path, start_time_ns: int = 0) -> Path:
    """Write a run log as an MCAP file with ROS 2 schemas (topics: see the module docstring).

    Parameters
    ----------
    log : RunLog
    path : str or Path
        Output file; written atomically (temporary file, then rename).
    start_time_ns : int
        Time of ``t_s = 0`` on the file's clock (ns since the Unix epoch); 0 keeps simulation time.

    Returns
    -------
    Path
        ``path``.
    """
    writer = McapLogWriter(
        path, with_truth=bool(np.any(np.isfinite(log["true_x_m"]))), start_time_ns=start_time_ns
    )
    try:
        columns = {name: log[name] for name in COLUMNS}
        for i in range(len(log)):
            writer.write_row({name: values[i] for name, values in columns.items()})
    except BaseException:
        writer.abort()
        raise
    return writer.close(log.metadata)


def _python(value: Any) -> Any:
    """NumPy scalar -> Python scalar (the CDR encoder wants plain floats, ints, strings)."""
    return value.item() if isinstance(value, np.generic) else value
