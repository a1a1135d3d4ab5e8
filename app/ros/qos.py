"""The QoS of every digsite topic, stated once.

Sensor streams (points, joint states, pose, bucket load) are best effort: a late sample is worth
less than the next one. Commands (trajectories, cmd_vel, paths) and the tree status are reliable.
The tree XML, the plan markers and a truck's bed are transient local, so a node or a Foxglove
session that joins late still gets the last one. Publisher and subscriber take the same profile
from here, so they are always compatible.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any

from base.errors import require


class QosKind(str, Enum):
    SENSOR = "sensor"  # best effort, keep last 5, volatile
    COMMAND = "command"  # reliable, keep last 10, volatile
    STATUS = "status"  # reliable, keep last 10, volatile
    LATCHED = "latched"  # reliable, keep last 1, transient local


@dataclass(frozen=True)
class QosSpec:
    reliable: bool
    depth: int
    transient_local: bool


SPECS: dict[QosKind, QosSpec] = {
    QosKind.SENSOR: QosSpec(reliable=False, depth=5, transient_local=False),
    QosKind.COMMAND: QosSpec(reliable=True, depth=10, transient_local=False),
    QosKind.STATUS: QosSpec(reliable=True, depth=10, transient_local=False),
    QosKind.LATCHED: QosSpec(reliable=True, depth=1, transient_local=True),
}


def profile(kind: QosKind) -> Any:
    """The ``rclpy.qos.QoSProfile`` for ``kind``."""
    qos: Any = require("rclpy.qos", "ros")
    spec = SPECS[kind]
    return qos.QoSProfile(
        history=qos.HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=(
            qos.ReliabilityPolicy.RELIABLE if spec.reliable else qos.ReliabilityPolicy.BEST_EFFORT
        ),
        durability=(
            qos.DurabilityPolicy.TRANSIENT_LOCAL
            if spec.transient_local
            else qos.DurabilityPolicy.VOLATILE
        ),
    )
