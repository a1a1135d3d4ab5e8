"""``RosMachine``: the ``Machine`` port over ROS 2 topics under ``/<id>/``.

It subscribes ``points``, ``joint_states``, ``pose``, ``bucket_load`` (and ``truck/bed`` in truck
mode) and caches the latest of each; ``observe()`` assembles an ``Observation`` from the cache.
``start_joint_trajectory`` publishes ``joint_trajectory`` (after its ``joint_trajectory/meta``) and
returns a handle that succeeds once the joint states reach the final point within tolerance, no
earlier than the trajectory's duration, and fails on a timeout or when joint states stop.
``start_base_path`` publishes ``plan/path`` and runs a ``BaseTracker`` at 10 Hz that publishes
``cmd_vel``; when the path ends (done, failed, cancelled) it sends a zero twist and an empty path.

All callbacks run on the executor thread of ``app.ros.runtime.RosRuntime``; the tree's thread
only reads the cache and polls handles under a lock, so nothing here blocks a tick.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.ros import conversions as cv
from app.ros.runtime import publisher, subscription
from app.ros.topics import ExcavatorTopics
from base.errors import LinkError
from base.geometry import wrap_angle
from skills.catalogue import JOINTS, MachineModel
from skills.machine_port import (
    BasePath,
    BasePose,
    BaseTracker,
    HandleStatus,
    JointState,
    JointTrajectory,
    Observation,
    PointCloud,
    TruckBed,
)

log = logging.getLogger("digsite.ros")


class LinkHandle:
    """A thread-safe ``Handle`` finished from executor callbacks and polled by the tree."""

    def __init__(self, on_cancel: Callable[[], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._status = HandleStatus.RUNNING
        self._reason: str | None = None
        self._on_cancel = on_cancel

    @property
    def status(self) -> HandleStatus:
        return self._status

    @property
    def reason(self) -> str | None:
        return self._reason

    def _end(self, status: HandleStatus, reason: str | None = None) -> bool:
        with self._lock:
            if self._status is not HandleStatus.RUNNING:
                return False
            self._status, self._reason = status, reason
            return True

    def cancel(self) -> None:
        if self._end(HandleStatus.CANCELLED) and self._on_cancel is not None:
            self._on_cancel()

    def finish(self) -> None:
        self._end(HandleStatus.SUCCEEDED)

    def fail(self, reason: str) -> None:
        self._end(HandleStatus.FAILED, reason)

    def supersede(self) -> None:
        """End quietly: a newer command replaced this one on the machine."""
        self._end(HandleStatus.CANCELLED)


@dataclass
class _TrajectoryRun:
    handle: LinkHandle
    final_rad: np.ndarray
    duration_s: float
    start_stamp_s: float
    label: str
    samples: int = 0


@dataclass
class _PathRun:
    handle: LinkHandle
    tracker: BaseTracker
    path: BasePath


@dataclass(frozen=True)
class RosMachineConfig:
    """Tolerances and timeouts of the ROS link (times in seconds)."""

    joint_tolerance_rad: float = 0.03
    settle_slack_s: float = 0.1  # a trajectory may end this much before its duration
    timeout_factor: float = 1.5  # FAILED after duration * factor + margin (machine time)
    timeout_margin_s: float = 5.0
    stale_after_s: float = 2.0  # wall time without joint states / pose -> link down
    lidar_stale_after_s: float = 3.0
    tracker_period_s: float = 0.1  # 10 Hz


class RosMachine:
    """An excavator as skills see it, over ROS 2. Construct with a node from ``RosRuntime``."""

    def __init__(
        self,
        node: Any,
        machine_id: str,
        model: MachineModel,
        *,
        tracker_factory: Callable[[], BaseTracker],
        truck_mode: bool = False,
        config: RosMachineConfig | None = None,
    ) -> None:
        self._node = node
        self._id = machine_id
        self._model = model
        self._tracker_factory = tracker_factory
        self.config = config or RosMachineConfig()
        self.topics = ExcavatorTopics(machine_id)
        self._lock = threading.Lock()
        self._joints: JointState | None = None
        self._pose: BasePose | None = None
        self._prev_pose: BasePose | None = None
        self._cloud: PointCloud | None = None
        self._bucket_m3 = 0.0
        self._bed: TruckBed | None = None
        self._seen: dict[str, float] = {}  # topic -> wall time of the last message
        self.rejected: dict[str, int] = {}  # topic -> messages that could not be used
        self._traj: _TrajectoryRun | None = None
        self._run: _PathRun | None = None
        self._last_cmd = (0.0, 0.0)
        self._last_timer: float | None = None
        self._make_endpoints(truck_mode)

    # --- wiring --------------------------------------------------------------------------------

    def _make_endpoints(self, truck_mode: bool) -> None:
        cb = self._node_callback_groups()
        self._pubs = {
            rel: self._publisher(rel)
            for rel in ("joint_trajectory", "joint_trajectory/meta", "cmd_vel", "plan/path")
        }
        handlers: dict[str, Callable[[Any], None]] = {
            "points": self._on_points,
            "joint_states": self._on_joints,
            "pose": self._on_pose,
            "bucket_load": self._on_bucket,
        }
        if truck_mode:
            handlers["truck/bed"] = self._on_bed
        handlers["joint_trajectory/status"] = self._on_trajectory_status
        self._subs = [
            subscription(
                self._node,
                self.topics.name(rel),
                self.topics.type_of(rel),
                self.topics.qos_of(rel),
                self._guarded(rel, fn),
                cb[0],
            )
            for rel, fn in handlers.items()
        ]
        self._timer = self._node.create_timer(
            self.config.tracker_period_s, self._on_timer, callback_group=cb[1]
        )

    def _node_callback_groups(self) -> tuple[Any, Any]:
        from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

        return MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup()

    def _publisher(self, rel: str) -> Any:
        return publisher(
            self._node, self.topics.name(rel), self.topics.type_of(rel), self.topics.qos_of(rel)
        )

    def _publish(self, rel: str, data: dict[str, Any]) -> None:
        self._pubs[rel].publish(cv.to_ros(self.topics.type_of(rel), data))

    def _guarded(self, rel: str, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        """Wrap a callback: record arrival, and count and log messages it cannot use."""

        def callback(msg: Any) -> None:
            try:
                fn(msg)
            except LinkError as exc:
                self.rejected[rel] = self.rejected.get(rel, 0) + 1
                log.warning("%s: %s", self.topics.name(rel), exc)
                return
            self._seen[rel] = time.monotonic()

        return callback

    def close(self) -> None:
        """Stop any running command and remove this machine's endpoints from the node."""
        self._stop_path(None)
        for sub in self._subs:
            self._node.destroy_subscription(sub)
        for pub in self._pubs.values():
            self._node.destroy_publisher(pub)
        self._node.destroy_timer(self._timer)

    # --- the Machine port ----------------------------------------------------------------------

    @property
    def id(self) -> str:
        return self._id

    @property
    def model(self) -> MachineModel:
        return self._model

    @property
    def ready(self) -> bool:
        return self._joints is not None and self._pose is not None

    def wait_ready(self, timeout_s: float = 10.0, *, meta_grace_s: float = 2.0) -> None:
        """Block (at start-up only) until pose and joint states have arrived and the machine
        subscribes ``joint_trajectory`` (DDS discovery finishes endpoint by endpoint: a
        trajectory sent earlier would be lost). ``joint_trajectory/meta`` gets ``meta_grace_s``
        more to be matched: a real machine need not subscribe it."""
        deadline = time.monotonic() + timeout_s
        while not self.ready or self._pubs["joint_trajectory"].get_subscription_count() == 0:
            if time.monotonic() > deadline:
                missing = [
                    self.topics.name(r)
                    for r, v in (("pose", self._pose), ("joint_states", self._joints))
                    if v is None
                ]
                what = (
                    f"nothing received on {', '.join(missing)}"
                    if missing
                    else f"no subscriber on {self.topics.name('joint_trajectory')}"
                )
                raise LinkError(f"machine {self._id}: {what} within {timeout_s:g} s")
            time.sleep(0.01)
        grace = time.monotonic() + meta_grace_s
        while (
            self._pubs["joint_trajectory/meta"].get_subscription_count() == 0
            and time.monotonic() < grace
        ):
            time.sleep(0.01)

    def observe(self) -> Observation:
        with self._lock:
            joints, pose, cloud, load = self._joints, self._pose, self._cloud, self._bucket_m3
        if joints is None or pose is None:
            raise LinkError(f"machine {self._id}: no pose / joint_states yet (call wait_ready)")
        now = time.monotonic()
        return Observation(
            time_s=max(joints.stamp_s, pose.stamp_s),
            base=pose,
            joints=joints,
            cloud=cloud,
            bucket_load_m3=load,
            localisation_ok=self._fresh("pose", now, self.config.stale_after_s),
            lidar_ok=self._fresh("points", now, self.config.lidar_stale_after_s),
        )

    def truck_bed(self) -> TruckBed | None:
        """The bed of the truck the fleet spotted for this excavator (truck mode), if any."""
        return self._bed

    def start_joint_trajectory(self, trajectory: JointTrajectory) -> LinkHandle:
        if len(trajectory.times_s) == 0:
            raise LinkError("refusing an empty joint trajectory (it would stop the arm)")
        start = self.observe().joints.stamp_s
        handle = LinkHandle(on_cancel=self._cancel_trajectory)
        run = _TrajectoryRun(
            handle,
            np.asarray(trajectory.positions_rad[-1], dtype=float),
            trajectory.duration_s,
            start,
            trajectory.label,
            len(trajectory.times_s),
        )
        with self._lock:
            old, self._traj = self._traj, run
        if old is not None:
            old.handle.supersede()
        self._publish("joint_trajectory/meta", cv.trajectory_meta(trajectory))
        # serialised by numpy: building rclpy objects for 2000 samples would stall the tick
        self._pubs["joint_trajectory"].publish(cv.trajectory_cdr(trajectory))
        return handle

    def start_base_path(self, path: BasePath) -> LinkHandle:
        tracker = self._tracker_factory()
        tracker.reset(path)
        handle = LinkHandle(on_cancel=lambda: self._stop_path(handle))
        run = _PathRun(handle, tracker, path)
        with self._lock:
            old, self._run = self._run, run
        if old is not None:
            old.handle.supersede()
        self._publish("plan/path", cv.path_msg(path, self.observe().time_s))
        return handle

    # --- callbacks (executor thread) -----------------------------------------------------------

    def _fresh(self, rel: str, now: float, within_s: float) -> bool:
        seen = self._seen.get(rel)
        return seen is not None and now - seen <= within_s

    def _on_points(self, msg: Any) -> None:
        cloud = cv.cloud_from_msg(msg)
        with self._lock:
            self._cloud = cloud

    def _on_pose(self, msg: Any) -> None:
        pose = cv.base_pose_from_msg(msg)
        with self._lock:
            self._prev_pose, self._pose = self._pose, pose

    def _on_bucket(self, msg: Any) -> None:
        self._bucket_m3 = float(cv.field(msg, "data"))

    def _on_bed(self, msg: Any) -> None:
        self._bed = cv.truck_bed_or_none(msg)

    def _on_joints(self, msg: Any) -> None:
        js = cv.joint_state_from_msg(msg)
        with self._lock:
            self._joints = js
            run = self._traj
        if run is not None:
            self._check_trajectory(run, js)

    def _on_trajectory_status(self, msg: Any) -> None:
        """The machine ended a trajectory: a failure (stall, collision, refusal) ends the
        handle now with the machine's reason; success is still judged by the joint states."""
        body = cv.json_from_msg(msg)
        run = self._traj
        if run is None or run.handle.status.done or body.get("status") != "FAILED":
            return
        if not cv.meta_matches(body, run.samples, run.duration_s) or body.get("label") != run.label:
            return  # about an earlier trajectory
        run.handle.fail(f"{self._id}: {body.get('reason') or 'the machine failed the trajectory'}")

    def _check_trajectory(self, run: _TrajectoryRun, js: JointState) -> None:
        if run.handle.status.done:
            return
        err = np.abs(js.as_array() - run.final_rad)
        elapsed = js.stamp_s - run.start_stamp_s
        c = self.config
        if (
            elapsed >= run.duration_s - c.settle_slack_s
            and float(err.max()) <= c.joint_tolerance_rad
        ):
            run.handle.finish()
        elif elapsed > run.duration_s * c.timeout_factor + c.timeout_margin_s:
            worst = int(err.argmax())
            run.handle.fail(
                f"trajectory {run.label or '(unnamed)'} did not reach its end within "
                f"{c.joint_tolerance_rad:g} rad after {elapsed:.1f} s (duration "
                f"{run.duration_s:.1f} s): {JOINTS[worst]} is {err[worst]:.3f} rad off"
            )

    def _cancel_trajectory(self) -> None:
        # an empty trajectory stops the arm (ros2_control joint_trajectory_controller convention)
        self._publish(
            "joint_trajectory",
            {"header": cv.header(0.0, ""), "joint_names": list(JOINTS), "points": []},
        )

    def _on_timer(self) -> None:
        now = time.monotonic()
        # a timer call this late means this process did not run (an import, a first solver
        # compilation holding the GIL): the messages that came meanwhile are still queued, so
        # silence is not judged on this call
        awake = self._last_timer is None or now - self._last_timer < 0.5 * self.config.stale_after_s
        self._last_timer = now
        traj = self._traj
        if (
            awake
            and traj is not None
            and not traj.handle.status.done
            and not self._fresh("joint_states", now, self.config.stale_after_s)
        ):
            traj.handle.fail(f"no joint_states from {self._id} for {self.config.stale_after_s:g} s")
        run = self._run
        if run is not None and not run.handle.status.done:
            self._track(run, now, awake)

    def _track(self, run: _PathRun, now: float, awake: bool = True) -> None:
        if awake and not self._fresh("pose", now, self.config.stale_after_s):
            run.handle.fail(f"no pose from {self._id} for {self.config.stale_after_s:g} s")
            self._stop_path(run.handle)
            return
        with self._lock:
            pose, prev = self._pose, self._prev_pose
        assert pose is not None
        v, w = self._velocity(pose, prev)
        try:
            cmd = run.tracker.command(pose.pose2d(), v, w, pose.stamp_s)
        except Exception as exc:  # a tracker's solver failure ends the path, not the executor
            run.handle.fail(f"path tracker failed: {exc}")
            self._stop_path(run.handle)
            return
        if cmd.failure is not None or cmd.done:
            if cmd.failure is not None:
                run.handle.fail(cmd.failure)
            else:
                run.handle.finish()
            self._stop_path(run.handle)
            return
        self._last_cmd = (cmd.v_m_s, cmd.omega_rad_s)
        self._publish("cmd_vel", cv.twist_msg(cmd.v_m_s, cmd.omega_rad_s))

    def _velocity(self, pose: BasePose, prev: BasePose | None) -> tuple[float, float]:
        """Forward speed and yaw rate from the last two poses, else the last command."""
        if prev is None or not pose.stamp_s - prev.stamp_s > 1e-6:
            return self._last_cmd
        dt = pose.stamp_s - prev.stamp_s
        dx, dy = pose.x - prev.x, pose.y - prev.y
        v = (dx * math.cos(pose.yaw_rad) + dy * math.sin(pose.yaw_rad)) / dt
        return v, wrap_angle(pose.yaw_rad - prev.yaw_rad) / dt

    def _stop_path(self, handle: LinkHandle | None) -> None:
        """Zero twist and an empty path, if ``handle``'s path (any path when None) is running."""
        with self._lock:
            run = self._run
            if run is None or (handle is not None and run.handle is not handle):
                return
            self._run = None
        self._last_cmd = (0.0, 0.0)
        self._publish("cmd_vel", cv.twist_msg(0.0, 0.0))
        self._publish("plan/path", cv.path_msg(None, self._pose.stamp_s if self._pose else 0.0))
