"""``ExecutivePublisher``: what an excavator's executive node publishes besides machine commands.

``plan/markers`` (the plan's regions, route points and nominal path, latched), ``tree/xml`` (the
BehaviorTree.CPP XML of the running tree, latched, for Groot-style viewers and Foxglove) and
``tree/status`` (JSON, each tick; see ``conversions.tree_status``). ``ExecutiveLoop`` ticks an
excavator's tree at 10 Hz of the node's clock and publishes its status (``digsite ros
excavator``).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from py_trees.common import Status

from app.ros import conversions as cv
from app.ros.runtime import publisher
from app.ros.topics import ExcavatorTopics
from trees.clock import ManualClock
from trees.reasons import failure_reason


class ExecutivePublisher:
    def __init__(self, node: Any, machine_id: str) -> None:
        self.topics = ExcavatorTopics(machine_id)
        self._node = node
        self._pubs = {
            rel: publisher(
                node, self.topics.name(rel), self.topics.type_of(rel), self.topics.qos_of(rel)
            )
            for rel in ("plan/markers", "tree/xml", "tree/status")
        }

    def _publish(self, rel: str, data: dict[str, Any]) -> None:
        self._pubs[rel].publish(cv.to_ros(self.topics.type_of(rel), data))

    def plan(self, plan: Any, t_s: float) -> None:
        """Publish an ``base.plan.Plan`` as markers."""
        self._publish("plan/markers", cv.plan_markers_msg(plan, t_s))

    def tree_xml(self, xml: str) -> None:
        self._publish("tree/xml", cv.string_msg(xml))

    def tree_status(self, status: Mapping[str, Any] | str) -> None:
        """Publish a status dict (``conversions.tree_status(root, t)``) or a JSON string."""
        self._publish("tree/status", cv.json_msg(status))

    def tick(self, root: Any, t_s: float) -> None:
        """Publish the status of a py_trees root after a tick."""
        self.tree_status(cv.tree_status(root, t_s))

    def close(self) -> None:
        for pub in self._pubs.values():
            self._node.destroy_publisher(pub)


@dataclass
class ExecutiveOutcome:
    status: str  # SUCCESS, FAILURE, STOPPED
    reason: str | None
    started_s: float
    ended_s: float
    ticks: int


class ExecutiveLoop:
    """Tick a tree at ``tick_s`` of ``now`` (the node's clock: ``/clock`` in simulation), with
    the time frozen during each tick as in the simulator's runner (``tick_clock``, which the
    tree and its context must be set up with), publishing its status after every tick."""

    def __init__(
        self, now: Callable[[], float], publisher: ExecutivePublisher, *, tick_s: float = 0.1
    ) -> None:
        self.now = now
        self.publisher = publisher
        self.tick_s = tick_s
        self.tick_clock = ManualClock(now())
        self.ticks = 0

    def run(self, tree: Any, stop: threading.Event, *, max_s: float = math.inf) -> ExecutiveOutcome:
        start = next_s = self.now()
        root = tree.root
        while not stop.is_set():
            t = self.now()
            if t + 1e-9 < next_s:
                time.sleep(0.001)
                continue
            # a slow tick (planning) is not made up with a burst: the next is a period on
            next_s = next_s + self.tick_s if next_s + self.tick_s > t else t + self.tick_s
            self.tick_clock.set(t)
            tree.tick()
            self.ticks += 1
            self.publisher.tick(root, t)
            if root.status in (Status.SUCCESS, Status.FAILURE):
                return ExecutiveOutcome(
                    root.status.value, failure_reason(root), start, t, self.ticks
                )
            if t - start >= max_s:
                break
        tree.interrupt()  # cancels every running motion
        return ExecutiveOutcome(
            "STOPPED", "stopped before the tree finished", start, self.now(), self.ticks
        )
