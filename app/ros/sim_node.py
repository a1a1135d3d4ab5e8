"""``SimNode``: a simulated excavator served over the same topics a real one uses.

It wraps any object with the ``Machine`` methods (``observe``, ``start_joint_trajectory``,
``start_base_path``) plus an ``advance(dt_s)`` callable that moves the simulation on, so the
executive's ``RosMachine`` runs unchanged against it in another process:

- a wall timer keeps the simulation ``real_time_factor`` times as fast as the wall clock, in
  steps of ``step_s`` (several per timer call when it runs fast; as fast as it can when a step
  costs more), and publishes ``joint_states`` (50 Hz), ``pose`` and ``bucket_load`` (20 Hz),
  ``points`` whenever the scan changes, and ``/clock`` (sim time) at every step; functions in
  ``after_step`` run after each step (``sim_trucks.SimTrucks`` puts the fleet's trucks there);
- ``joint_trajectory`` starts a trajectory on the machine (paired with its ``joint_trajectory/meta``
  for phases and ``may_cut``); an empty one cancels the running trajectory;
- ``plan/path`` starts a base path whose tracker is a ``CmdVelTracker``: the base follows the
  ``cmd_vel`` the executive's own tracker sends, exactly as a real machine's drive would. An empty
  path ends it. A machine with a ``tracker_factory`` attribute (``sim.machine.SimMachine``) is
  rebound to it; any other must be built with ``SimNode.tracker`` as its tracker.

Only the stepping timer touches the machine: subscriptions (in their own group, so a timer that
is always due cannot starve them) leave commands for it, so the machine is never touched from two
threads at once.
"""

from __future__ import annotations

import json
import logging
import time
from collections import deque
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from app.ros import conversions as cv
from app.ros.cdr import decode_trajectory
from app.ros.qos import QosKind
from app.ros.runtime import publisher, subscription
from app.ros.topics import ExcavatorTopics
from base.errors import DigsiteError, LinkError
from base.geometry import Pose2D
from skills.catalogue import JOINTS
from skills.machine_port import BasePath, Handle, JointTrajectory, Observation, TrackCommand
from skills.urdf import urdf

log = logging.getLogger("digsite.ros.sim")

MIN_TIMER_S = 0.005  # faster timers cost more in rclpy than the steps they would take
MAX_CATCH_UP = 10  # steps per timer call: callbacks in between stay prompt


class Simulated(Protocol):
    def observe(self) -> Observation: ...

    def start_joint_trajectory(self, trajectory: JointTrajectory) -> Handle: ...

    def start_base_path(self, path: BasePath) -> Handle: ...


class CmdVelTracker:
    """A ``BaseTracker`` that replays the latest ``cmd_vel`` (zero once it is ``stale_after_s``
    old in wall time, so a dead executive stops the base). It never finishes a path itself."""

    def __init__(
        self, stale_after_s: float = 0.5, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.stale_after_s = stale_after_s
        self._clock = clock
        self._cmd = (0.0, 0.0)
        self._at = -float("inf")

    def set(self, v_m_s: float, omega_rad_s: float) -> None:
        self._cmd, self._at = (v_m_s, omega_rad_s), self._clock()

    def reset(self, path: BasePath) -> None:
        self._cmd, self._at = (0.0, 0.0), -float("inf")

    def command(self, pose: Pose2D, v_m_s: float, omega_rad_s: float, t_s: float) -> TrackCommand:
        if self._clock() - self._at > self.stale_after_s:
            return TrackCommand(0.0, 0.0)
        return TrackCommand(*self._cmd)


def blend_from(
    traj: JointTrajectory,
    q_now: np.ndarray,
    machine: Any,
    *,
    above_rad: float = 0.005,
    min_s: float = 0.2,
) -> JointTrajectory:
    """``traj`` led in from ``q_now`` when it starts elsewhere, as ros2_control's
    joint_trajectory_controller does: over DDS the arm has moved on between the executive's
    observation and the trajectory's arrival. The lead-in is a smooth (cosine) move at half
    the joints' rate limits, at the trajectory's sample period; phases shift by it."""
    q0 = np.asarray(traj.positions_rad[0], dtype=float)
    gap = q0 - q_now
    if len(traj.times_s) < 2 or float(np.max(np.abs(gap))) <= above_rad:
        return traj
    model = getattr(machine, "model", None)
    rates = (
        np.array([model.joint(j).rate_rad_s for j in JOINTS])
        if model is not None
        else np.full(4, 0.5)
    )
    dt = float(traj.times_s[1] - traj.times_s[0])
    duration = max(min_s, float(np.max(np.abs(gap) / (0.5 * rates))))
    n = max(2, int(np.ceil(duration / dt)))
    s = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, n, endpoint=False))
    lead = q_now + s[:, None] * gap
    lead_v = (
        (0.5 * np.pi / (n * dt)) * np.sin(np.linspace(0.0, np.pi, n, endpoint=False))[:, None] * gap
    )
    times = np.concatenate([np.arange(n) * dt, traj.times_s + n * dt])
    cut = None if traj.may_cut is None else np.concatenate([np.zeros(n, bool), traj.may_cut])
    phases = (("lead-in", 0, n - 1), *((p, a + n, b + n) for p, a, b in traj.phases))
    return JointTrajectory(
        times,
        np.vstack([lead, traj.positions_rad]),
        np.vstack([lead_v, traj.velocities_rad_s]),
        phases,
        cut,
        traj.label,
    )


class SimNode:
    """Serve ``machine`` on ``/<machine_id>/...`` from ``node`` (see the module docstring)."""

    def __init__(
        self,
        node: Any,
        machine_id: str,
        machine: Simulated,
        advance: Callable[[float], None],
        *,
        tracker: CmdVelTracker | None = None,
        step_s: float = 0.01,
        real_time_factor: float = 1.0,
        joint_rate_hz: float = 50.0,
        pose_rate_hz: float = 20.0,
        speed_limit_m_s: float = 1.0,
        publish_clock: bool = True,
    ) -> None:
        from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

        self._node, self._machine, self._advance = node, machine, advance
        self.tracker = tracker or CmdVelTracker()
        if hasattr(machine, "tracker_factory"):
            # sim.machine.SimMachine builds a tracker per base path from this factory
            machine.tracker_factory = lambda *_: self.tracker
        self.topics = ExcavatorTopics(machine_id)
        self.step_s = step_s
        self._periods = {"joint_states": 1.0 / joint_rate_hz, "pose": 1.0 / pose_rate_hz}
        self._next = {"joint_states": 0.0, "pose": 0.0}
        self._speed_limit = speed_limit_m_s
        self._group = MutuallyExclusiveCallbackGroup()  # the timer: the only one touching it
        self._inbox = MutuallyExclusiveCallbackGroup()  # commands in, left for the timer
        self._pubs = {
            rel: publisher(
                node, self.topics.name(rel), self.topics.type_of(rel), self.topics.qos_of(rel)
            )
            for rel in (
                "points",
                "joint_states",
                "pose",
                "bucket_load",
                "joint_trajectory/status",
                "robot_description",
            )
        }
        model = getattr(machine, "model", None)
        if model is not None:  # latched: a viewer that joins later still gets it
            self._publish("robot_description", cv.string_msg(urdf(model)))
        self._clock_pub = (
            publisher(node, "/clock", "rosgraph_msgs/msg/Clock", QosKind.SENSOR)
            if publish_clock
            else None
        )
        self._subs = [
            self._subscribe("joint_trajectory", self._on_trajectory),
            self._subscribe("joint_trajectory/meta", self._on_meta),
            self._subscribe("cmd_vel", self._on_cmd_vel),
            self._subscribe("plan/path", self._on_path),
        ]
        self._metas: deque[dict[str, Any]] = deque(maxlen=8)
        self._pending: tuple[Any, float] | None = None
        self._pending_polls = 0
        self._cancel_arm = False
        self._path_in: tuple[BasePath | None] | None = None
        self._arm: Handle | None = None
        self._arm_sent: dict[str, Any] = {}  # what the executive sent: label, n, duration
        self._base: Handle | None = None
        self._cloud_stamp: float | None = None
        self.steps = 0
        self.errors: list[str] = []
        self.after_step: list[Callable[[Observation], None]] = []
        self._period_s = step_s / real_time_factor  # wall seconds per step
        self._wall0: float | None = None
        self._timer = node.create_timer(
            max(self._period_s, MIN_TIMER_S), self._on_timer, callback_group=self._group
        )

    @property
    def inbox_group(self) -> Any:
        """The callback group for subscriptions that leave work for the timer (a timer that is
        always due would starve subscriptions sharing its group)."""
        return self._inbox

    def _subscribe(self, rel: str, fn: Callable[[Any], None]) -> Any:
        return subscription(
            self._node,
            self.topics.name(rel),
            self.topics.type_of(rel),
            self.topics.qos_of(rel),
            fn,
            self._inbox,
            raw=rel == "joint_trajectory",
        )

    def _publish(self, rel: str, data: dict[str, Any]) -> None:
        self._pubs[rel].publish(cv.to_ros(self.topics.type_of(rel), data))

    def _error(self, text: str) -> None:
        self.errors.append(text)
        log.warning("%s: %s", self.topics.machine_id, text)

    # --- commands in ---------------------------------------------------------------------------

    def _on_meta(self, msg: Any) -> None:
        try:
            self._metas.append(json.loads(msg.data))
        except json.JSONDecodeError as exc:
            self._error(f"bad joint_trajectory/meta: {exc}")

    def _on_trajectory(self, data: bytes) -> None:
        try:
            _, names, times, pos, vel = decode_trajectory(data)
        except LinkError as exc:
            self._error(str(exc))
            return
        if len(times) == 0:
            self._pending, self._cancel_arm = None, True  # the timer cancels the arm
            return
        self._pending = ((names, times, pos, vel), time.monotonic())
        self._pending_polls = 0

    def _start_pending(self) -> None:
        """Apply the commands that came in: cancel the arm, start or end a base path, start the
        pending trajectory once its meta is here (or without one after 0.2 s and three timer
        calls, so a meta already queued is never given up on)."""
        if self._cancel_arm:
            self._cancel_arm = False
            if self._arm is not None:
                self._arm.cancel()
        if self._path_in is not None:
            (path,), self._path_in = self._path_in, None
            self._start_path(path)
        if self._pending is None:
            return
        (names, times, pos, vel), at = self._pending
        meta = next(
            (m for m in reversed(self._metas) if cv.meta_matches(m, len(times), float(times[-1]))),
            None,
        )
        self._pending_polls += 1
        if meta is None and (time.monotonic() - at < 0.2 or self._pending_polls < 3):
            return
        self._pending = None
        sent = {
            "label": str((meta or {}).get("label", "")),
            "n_points": len(times),
            "duration_s": float(times[-1]),
        }
        try:
            traj = cv.trajectory_from_arrays(names, times, pos, vel, meta)
            if self._arm is not None:
                self._arm.cancel()
            traj = blend_from(traj, self._joints_now(), self._machine)
            self._arm, self._arm_sent = self._machine.start_joint_trajectory(traj), sent
        except DigsiteError as exc:
            self._error(f"joint trajectory refused: {exc}")
            self._arm_status(sent, "FAILED", f"refused: {exc}")

    def _arm_status(self, sent: dict[str, Any], status: str, reason: str | None) -> None:
        self._publish(
            "joint_trajectory/status", cv.json_msg({**sent, "status": status, "reason": reason})
        )

    def _watch_arm(self) -> None:
        """Tell the executive how the trajectory ended (its handle fails at once, with the
        machine's reason, instead of timing out)."""
        arm = self._arm
        if arm is None or not arm.status.done:
            return
        self._arm = None
        if arm.status.value in ("SUCCEEDED", "FAILED"):
            if arm.status.value == "FAILED":
                log.info(
                    "%s: %s failed: %s",
                    self.topics.machine_id,
                    self._arm_sent.get("label"),
                    arm.reason,
                )
            self._arm_status(self._arm_sent, arm.status.value, arm.reason)

    def _joints_now(self) -> np.ndarray:
        true = getattr(self._machine, "joints_true", None)  # the simulator's unnoised angles
        q = true() if callable(true) else self._machine.observe().joints.position_rad
        return np.asarray(q, dtype=float)

    def _on_cmd_vel(self, msg: Any) -> None:
        self.tracker.set(*cv.twist_from_msg(msg))

    def _on_path(self, msg: Any) -> None:
        try:
            path = cv.base_path_from_msg(msg, speed_limit_m_s=self._speed_limit)
        except LinkError as exc:
            self._error(f"bad plan/path: {exc}")
            return
        self._path_in = (path,)  # started by the timer

    def _start_path(self, path: BasePath | None) -> None:
        if self._base is not None:
            self._base.cancel()
            self._base = None
        if path is not None:
            try:
                self._base = self._machine.start_base_path(path)
            except DigsiteError as exc:
                self._error(f"base path refused: {exc}")

    # --- simulation and state out --------------------------------------------------------------

    def _on_timer(self) -> None:
        """Take the steps the wall clock says are due (at most ``MAX_CATCH_UP`` at once: a
        simulation slower than asked runs as fast as it can instead of bursting)."""
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0 = now - self._period_s
        due = int((now - self._wall0) / self._period_s) - self.steps
        if due > MAX_CATCH_UP:
            self._wall0 += (due - MAX_CATCH_UP) * self._period_s
            due = MAX_CATCH_UP
        self._start_pending()
        for _ in range(due):
            self._step()

    def _step(self) -> None:
        self._advance(self.step_s)
        self.steps += 1
        self._watch_arm()
        obs = self._machine.observe()
        for fn in self.after_step:
            fn(obs)
        if self._clock_pub is not None:
            self._clock_pub.publish(
                cv.to_ros("rosgraph_msgs/msg/Clock", {"clock": cv.stamp(obs.time_s)})
            )
        if obs.time_s + 1e-9 >= self._next["joint_states"]:
            self._next["joint_states"] = obs.time_s + self._periods["joint_states"]
            self._publish("joint_states", cv.joint_state_msg(obs.joints))
        if obs.time_s + 1e-9 >= self._next["pose"]:
            self._next["pose"] = obs.time_s + self._periods["pose"]
            self._publish("pose", cv.pose_msg(obs.base))
            self._publish("bucket_load", cv.float_msg(obs.bucket_load_m3))
        if obs.cloud is not None and obs.cloud.stamp_s != self._cloud_stamp:
            self._cloud_stamp = obs.cloud.stamp_s
            self._publish("points", cv.point_cloud_msg(obs.cloud.points_map, obs.cloud.stamp_s))
