"""ROS 2 message definitions for recording without a ROS installation.

``schema_text("sensor_msgs/msg/PointCloud2")`` gives the concatenated definition MCAP's ``ros2msg``
schema encoding wants: the type's own ``.msg`` text, then each dependency after a line of 80 ``=``
and a ``MSG: pkg/msg/Type`` line (the layout rosbag2 writes, read by Foxglove, mcap-ros2 and
rosbags). The texts are embedded in ``definitions.py`` (generated from the ros-jazzy wheels) so the
``mcap`` extra alone can record.
"""

from __future__ import annotations

import re
from functools import cache

from app.ros_msgs.definitions import MSG_TEXT

ROOT_TYPES: tuple[str, ...] = (
    "builtin_interfaces/msg/Time",
    "std_msgs/msg/String",
    "std_msgs/msg/Float64",
    "sensor_msgs/msg/PointCloud2",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/Twist",
    "trajectory_msgs/msg/JointTrajectory",
    "nav_msgs/msg/Path",
    "visualization_msgs/msg/Marker",
    "visualization_msgs/msg/MarkerArray",
)

PRIMITIVES = frozenset(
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

SEPARATOR = "=" * 80

_ARRAY = re.compile(r"\[[^\]]*\]$")
_BOUND = re.compile(r"<=\d+$")


def dependencies(type_name: str, text: str) -> list[str]:
    """The message types the fields of ``text`` (the definition of ``type_name``) refer to."""
    pkg = type_name.split("/")[0]
    out: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        field_type, name = tokens[0], tokens[1] if len(tokens) > 1 else ""
        if "=" in name:
            continue  # a constant such as ``int32 ARROW=0``
        base = _BOUND.sub("", _ARRAY.sub("", field_type))
        if base in PRIMITIVES:
            continue
        dep = _full_name(pkg, base)
        if dep not in out:
            out.append(dep)
    return out


def _full_name(pkg: str, base: str) -> str:
    if base == "Header":
        return "std_msgs/msg/Header"
    if "/" in base:
        dep_pkg, name = base.split("/")[0], base.split("/")[-1]
        return f"{dep_pkg}/msg/{name}"
    return f"{pkg}/msg/{base}"


def msg_text(type_name: str) -> str:
    """The ``.msg`` text of one type, e.g. ``"std_msgs/msg/Header"``."""

    try:
        return MSG_TEXT[type_name]
    except KeyError:
        raise KeyError(
            f"no embedded definition for {type_name!r}; add it to "
            "app.ros_msgs.ROOT_TYPES and regenerate"
        ) from None


@cache
def schema_text(type_name: str) -> str:
    """The concatenated definition of ``type_name`` and all its dependencies (depth first)."""
    order: list[str] = []

    def visit(name: str) -> None:
        if name in order:
            return
        order.append(name)
        for dep in dependencies(name, msg_text(name)):
            visit(dep)

    visit(type_name)
    parts = [msg_text(type_name).rstrip("\n")]
    for dep in order[1:]:
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{msg_text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
