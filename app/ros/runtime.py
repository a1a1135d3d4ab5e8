"""``RosRuntime``: a ROS 2 context, one node, and an executor spinning it in a background thread.

Spinning choice: a ``MultiThreadedExecutor`` (two threads) runs in a daemon thread for the life of
the runtime, so subscriptions, the 10 Hz path tracker and the trajectory monitors run on their own
while the behaviour tree ticks in the main thread. Behaviours only read cached state and poll
handles, which never blocks. The tracker has its own callback group, so a slow MPC solve does not
delay the joint-state callbacks that finish trajectories.

Isolation (tests, several sites on one host): ``domain_id`` picks the DDS domain and
``localhost_only`` sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` before the context starts.

Time: ``use_sim_time`` sets the node's ``use_sim_time`` parameter, so its clock (``now_s``) and
every timer on it follow ``/clock`` (a simulator running faster or slower than real time);
otherwise ``now_s`` is the monotonic wall clock.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any

from app.ros.conversions import ros_class
from app.ros.qos import QosKind, profile
from base.errors import LinkError, require


class RosRuntime:
    """Use as ``with RosRuntime("executive", namespace="/exc1") as ros: ... ros.node ...``."""

    def __init__(
        self,
        node_name: str,
        *,
        namespace: str = "",
        domain_id: int | None = None,
        localhost_only: bool = False,
        threads: int = 2,
        use_sim_time: bool = False,
    ) -> None:
        self.node_name = node_name
        self.use_sim_time = use_sim_time
        self.namespace = namespace
        self.domain_id = domain_id
        self.localhost_only = localhost_only
        self.threads = threads
        self.node: Any = None
        self._context: Any = None
        self._executor: Any = None
        self._thread: threading.Thread | None = None

    def __enter__(self) -> RosRuntime:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def start(self) -> None:
        if self.localhost_only:  # before rclpy loads its middleware
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
            # Fast DDS's default transports (UDP and shared memory together) stalled sensor
            # streams for a second or more early in a link and dropped scans from a simulator
            # faster than real time; LARGE_DATA did neither, and on one host it talks to
            # participants left on the defaults (docs/ros.md)
            os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "LARGE_DATA")
        rclpy: Any = require("rclpy", "ros")
        executors: Any = require("rclpy.executors", "ros")
        if self.domain_id is not None and not 0 <= self.domain_id <= 232:
            raise LinkError(f"ROS_DOMAIN_ID {self.domain_id} is out of range (valid: 0-232)")
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=self.domain_id)
        overrides = []
        if self.use_sim_time:
            from rclpy.parameter import Parameter

            overrides.append(Parameter("use_sim_time", value=True))
        self.node = rclpy.create_node(
            self.node_name,
            namespace=self.namespace,
            context=self._context,
            parameter_overrides=overrides,
        )
        self._executor = executors.MultiThreadedExecutor(self.threads, context=self._context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(
            target=self._spin, name=f"ros-{self.node_name}", daemon=True
        )
        self._thread.start()

    def now_s(self) -> float:
        """The node's time in seconds: ``/clock`` with ``use_sim_time`` (0 until the first
        message), else the monotonic wall clock."""
        if self.use_sim_time:
            return float(self.node.get_clock().now().nanoseconds) * 1e-9
        return time.monotonic()

    def wait_for_clock(self, timeout_s: float = 20.0) -> float:
        """Block (start-up only) until ``/clock`` has started; returns the time."""
        deadline = time.monotonic() + timeout_s
        while (t := self.now_s()) <= 0.0:
            if time.monotonic() > deadline:
                raise LinkError(
                    f"{self.node_name}: no /clock within {timeout_s:g} s "
                    "(is the simulator running in this ROS domain?)"
                )
            time.sleep(0.01)
        return t

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception as exc:  # ExternalShutdownException on stop(): the thread just ends
            if self._context is not None and self._context.ok():
                raise LinkError(f"ROS 2 executor stopped: {exc}") from exc

    def stop(self) -> None:
        # the spin thread ends before the node goes: a callback still queued on a destroyed
        # node would only raise "cannot use Destroyable" at exit
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=2.0)
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.node is not None:
            self.node.destroy_node()
        if self._context is not None:
            self._context.try_shutdown()
        self._executor = self.node = self._context = self._thread = None


def publisher(node: Any, topic: str, type_name: str, qos: QosKind) -> Any:
    """A publisher of ``type_name`` (``"pkg/msg/Type"``) with digsite's QoS for ``qos``."""
    return node.create_publisher(ros_class(type_name), topic, profile(qos))


def subscription(
    node: Any,
    topic: str,
    type_name: str,
    qos: QosKind,
    callback: Callable[[Any], None],
    group: Any = None,
    *,
    raw: bool = False,
) -> Any:
    """A subscription with digsite's QoS; ``raw`` hands the callback the serialised bytes."""
    return node.create_subscription(
        ros_class(type_name), topic, callback, profile(qos), callback_group=group, raw=raw
    )
