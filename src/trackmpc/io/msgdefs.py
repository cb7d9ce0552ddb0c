"""ROS 2 message definitions (``.msg`` text) for MCAP schemas, with their dependencies.

An MCAP channel with the ``ros2msg`` schema encoding carries the full definition of its message
type: the type's own ``.msg`` text followed by every type it uses, recursively, each introduced
by a line of 80 ``=`` and ``MSG: package/Type`` (the layout rosbag2 writes and Foxglove and
``mcap_ros2`` parse)::

    std_msgs/Header header
    ...
    ================================================================================
    MSG: std_msgs/Header
    builtin_interfaces/Time stamp
    string frame_id
    ================================================================================
    MSG: builtin_interfaces/Time
    ...

Source of the ``.msg`` texts: the installed ROS 2 message packages (``<prefix>/share/<pkg>/msg/``,
searched in ``AMENT_PREFIX_PATH`` and the Python prefix, where the ``ros-jazzy-*`` PyPI wheels put
them); where they are not installed, the copy embedded in ``ros2_jazzy_msgs.txt`` beside this
module: the ROS 2 Jazzy definitions of ros2/common_interfaces 5.3.6 (std_msgs, geometry_msgs,
nav_msgs, sensor_msgs, diagnostic_msgs) and ros2/rcl_interfaces 2.0.3 (builtin_interfaces),
Apache License 2.0, as installed by those wheels.  A test checks the copy against the installed
packages.
"""

from __future__ import annotations

import functools
import os
import sys
from importlib import resources
from pathlib import Path

from trackmpc.errors import InvalidParameterError

__all__ = [
    "EMBEDDED_FILE",
    "SEPARATOR",
    "embedded_definitions",
    "installed_definition",
    "message_definition",
    "message_dependencies",
]

#: Line between the sections of a concatenated definition.
SEPARATOR = "=" * 80

#: File name of the embedded definitions inside this package.
EMBEDDED_FILE = "ros2_jazzy_msgs.txt"

_PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)


def _split_type(name: str) -> tuple[str, str]:
    """``"nav_msgs/msg/Odometry"`` or ``"nav_msgs/Odometry"`` -> ``("nav_msgs", "Odometry")``."""
    parts = name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise InvalidParameterError(
        f"message type = {name!r} is not allowed: it must be 'package/Type' or 'package/msg/Type'"
    )


def _field_types(text: str, package: str) -> list[str]:
    """Complex field types (``package/Type``) used by a ``.msg`` text, in order of appearance."""
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_token = line.split()[0]  # constants ("int8 A = 1") are primitive: skipped below
        base = type_token.split("[", 1)[0].split("<=", 1)[0]
        if base in _PRIMITIVES:
            continue
        out.append(base if "/" in base else f"{package}/{base}")
    return out


def _search_roots() -> list[Path]:
    roots = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots.append(Path(sys.prefix))
    return roots


def installed_definition(type_name: str) -> str | None:
    """The ``.msg`` text of one type from the installed ROS 2 packages, or None."""
    package, name = _split_type(type_name)
    for root in _search_roots():
        path = root / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    return None


@functools.lru_cache(maxsize=1)
def embedded_definitions() -> dict[str, str]:
    """``{"package/Type": msg text}`` from the embedded file (see the module docstring)."""
    text = resources.files("trackmpc.io").joinpath(EMBEDDED_FILE).read_text(encoding="utf-8")
    sections = text.split(SEPARATOR + "\n")
    out = {}
    for section in sections[1:]:  # sections[0] is the file's citation header
        header, _, body = section.partition("\n")
        if not header.startswith("MSG: "):
            raise ValueError(f"{EMBEDDED_FILE}: a section starts with {header!r}, not 'MSG: '")
        out[header[5:].strip()] = body.rstrip("\n") + "\n"
    return out


def _definition_text(type_name: str) -> str:
    package, name = _split_type(type_name)
    text = installed_definition(type_name)
    if text is None:
        text = embedded_definitions().get(f"{package}/{name}")
    if text is None:
        raise InvalidParameterError(
            f"message type = {type_name!r} is not allowed: its definition is neither installed "
            f"nor in {EMBEDDED_FILE}"
        )
    return text


def message_dependencies(type_name: str) -> list[str]:
    """Every type ``type_name`` uses, recursively, depth first, each once (``package/Type``)."""
    package, name = _split_type(type_name)
    seen: list[str] = []

    def visit(pkg: str, text: str) -> None:
        for dep in _field_types(text, pkg):
            if dep not in seen and dep != f"{package}/{name}":
                seen.append(dep)
                visit(dep.split("/")[0], _definition_text(dep))

    visit(package, _definition_text(type_name))
    return seen


def message_definition(type_name: str) -> str:
    """The concatenated definition of a type for an MCAP ``ros2msg`` schema.

    Parameters
    ----------
    type_name : str
        ``"package/msg/Type"`` or ``"package/Type"``, e.g. ``"nav_msgs/msg/Odometry"``.

    Returns
    -------
    str
        The type's ``.msg`` text, then each dependency as ``SEPARATOR``, ``MSG: pkg/Type``, text.
    """
    parts = [_definition_text(type_name).rstrip("\n")]
    for dep in message_dependencies(type_name):
        parts += [SEPARATOR, f"MSG: {dep}", _definition_text(dep).rstrip("\n")]
    return "\n".join(parts) + "\n"
