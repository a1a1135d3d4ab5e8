"""Names, message types and QoS of digsite's topics: one table for nodes, recordings and docs.

An excavator's topics live under ``/<id>/`` (``/exc1/points``); site-wide ones (truck poses,
terrain, KPIs) under ``/site/``.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.ros.qos import QosKind
from base.errors import InputError

# relative name -> (message type, QoS); see docs/ros.md for who publishes what
EXCAVATOR_TOPICS: dict[str, tuple[str, QosKind]] = {
    "points": ("sensor_msgs/msg/PointCloud2", QosKind.SENSOR),
    "joint_states": ("sensor_msgs/msg/JointState", QosKind.SENSOR),
    "pose": ("geometry_msgs/msg/PoseStamped", QosKind.SENSOR),
    "bucket_load": ("std_msgs/msg/Float64", QosKind.SENSOR),
    "truck/bed": ("visualization_msgs/msg/Marker", QosKind.LATCHED),
    "joint_trajectory": ("trajectory_msgs/msg/JointTrajectory", QosKind.COMMAND),
    "joint_trajectory/meta": ("std_msgs/msg/String", QosKind.COMMAND),
    # the machine's word on a trajectory it ended (optional: a machine without it times out)
    "joint_trajectory/status": ("std_msgs/msg/String", QosKind.COMMAND),
    "cmd_vel": ("geometry_msgs/msg/Twist", QosKind.COMMAND),
    "plan/path": ("nav_msgs/msg/Path", QosKind.COMMAND),
    "plan/markers": ("visualization_msgs/msg/MarkerArray", QosKind.LATCHED),
    "tree/xml": ("std_msgs/msg/String", QosKind.LATCHED),
    "tree/status": ("std_msgs/msg/String", QosKind.STATUS),
    # the machine's URDF (skills.urdf), latched, as robot_state_publisher reads it
    "robot_description": ("std_msgs/msg/String", QosKind.LATCHED),
}

SITE_TOPICS: dict[str, tuple[str, QosKind]] = {
    "terrain": ("sensor_msgs/msg/PointCloud2", QosKind.LATCHED),
    "kpis": ("std_msgs/msg/String", QosKind.STATUS),
}
TRUCK_POSE = ("geometry_msgs/msg/PoseStamped", QosKind.SENSOR)
# a truck's on-board scale (tonnes): the simulator publishes it, the fleet counts passes from it
TRUCK_PAYLOAD = ("std_msgs/msg/Float64", QosKind.STATUS)


@dataclass(frozen=True)
class ExcavatorTopics:
    """Absolute topic names of one excavator, e.g. ``ExcavatorTopics("exc1").name("points")``."""

    machine_id: str

    def name(self, relative: str) -> str:
        return f"/{self.machine_id}/{relative}"

    def type_of(self, relative: str) -> str:
        return EXCAVATOR_TOPICS[relative][0]

    def qos_of(self, relative: str) -> QosKind:
        return EXCAVATOR_TOPICS[relative][1]


def site_topic(relative: str) -> str:
    return f"/site/{relative}"


def kpi_topic(*names: str) -> str:
    """One numeric KPI as ``std_msgs/Float64``: ``kpi_topic("excavator_utilisation", "exc1")``
    is ``/site/kpi/excavator_utilisation/exc1`` (each token made a valid ROS name)."""
    tokens = []
    for name in names:
        clean = "".join(c if c.isalnum() else "_" for c in str(name))
        tokens.append(clean if clean[:1].isalpha() else f"k_{clean}")
    return "/site/kpi/" + "/".join(tokens)


def truck_pose_topic(truck_id: str) -> str:
    return f"/site/trucks/{truck_id}/pose"


def truck_payload_topic(truck_id: str) -> str:
    return f"/site/trucks/{truck_id}/payload"


def check_id(machine_id: str) -> str:
    """A machine or truck id usable as a ROS name token (letters, digits, underscore)."""

    ok = machine_id[:1].isalpha() and all(c.isalnum() or c == "_" for c in machine_id)
    if not ok:
        raise InputError(
            f"id {machine_id!r} is not a valid ROS name",
            field="--id",
            valid="a letter, then letters, digits or underscores, e.g. exc1",
        )
    return machine_id
