"""The one machine port: every skill talks to an excavator only through ``Machine``.

The simulator (``sim.machine.SimMachine``) and the ROS 2 adapter (``app.ros``) both
implement it, so the same tree runs on either. Frames follow REP-103/105: ``map`` for the site,
``base_link`` at the swing axis on the ground (x forward, z up); radians and metres inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from base.geometry import Pose2D
from skills.catalogue import JOINTS, MachineModel


class HandleStatus(str, Enum):
    RUNNING = "RUNNING"
    SUCCEEDED = "SUCCEEDED"
    FAILED = "FAILED"
    CANCELLED = "CANCELLED"

    @property
    def done(self) -> bool:
        return self is not HandleStatus.RUNNING


@runtime_checkable
class Handle(Protocol):
    """A command in progress on a machine. Polling never blocks."""

    @property
    def status(self) -> HandleStatus: ...

    @property
    def reason(self) -> str | None:
        """Why the command FAILED (stall, joint limit, tracking error, ...), else None."""
        ...

    def cancel(self) -> None:
        """Stop the command; status becomes CANCELLED unless it had already finished."""
        ...


@dataclass(frozen=True)
class BasePose:
    """Base pose in the map frame, with roll and pitch of the undercarriage."""

    x: float
    y: float
    z: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    stamp_s: float

    def pose2d(self) -> Pose2D:
        return Pose2D(self.x, self.y, self.yaw_rad)


@dataclass(frozen=True)
class JointState:
    """Arm joints in ``JOINTS`` order: swing, boom, stick, bucket (rad, rad/s)."""

    position_rad: tuple[float, float, float, float]
    velocity_rad_s: tuple[float, float, float, float]
    stamp_s: float
    names: tuple[str, ...] = JOINTS

    def as_array(self) -> NDArray[np.float64]:
        return np.asarray(self.position_rad, dtype=float)


@dataclass(frozen=True, eq=False)
class PointCloud:
    """LiDAR points in the map frame, (N, 3) float32, and the time of the scan."""

    points_map: NDArray[np.float32]
    stamp_s: float
    dropped_invalid: int = 0  # points that were NaN/inf and removed at the edge


@dataclass(frozen=True, eq=False)
class Observation:
    """What a machine reports at one instant."""

    time_s: float
    base: BasePose
    joints: JointState
    cloud: PointCloud | None  # None until the first scan, or while the LiDAR is down
    bucket_load_m3: float
    localisation_ok: bool = True
    lidar_ok: bool = True


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """A time-parametrised arm trajectory, sampled (at 100 Hz by the primitives).

    ``times_s`` start at 0 and increase; ``positions_rad`` and ``velocities_rad_s`` are (T, 4) in
    ``JOINTS`` order. ``phases`` names consecutive sample ranges ``(name, first, last)`` such as
    approach / penetrate / drag / curl / lift / swing / open / return; ``may_cut`` marks samples
    where the bucket may be below the terrain (the dig phases only).
    """

    times_s: NDArray[np.float64]
    positions_rad: NDArray[np.float64]
    velocities_rad_s: NDArray[np.float64]
    phases: tuple[tuple[str, int, int], ...] = ()
    may_cut: NDArray[np.bool_] | None = None
    label: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1]) if len(self.times_s) else 0.0

    def phase_at(self, index: int) -> str:
        for name, first, last in self.phases:
            if first <= index <= last:
                return name
        return ""


@dataclass(frozen=True, eq=False)
class BasePath:
    """Waypoints for the base, (N, 3) of x, y, heading in the map frame, with constraints."""

    poses: NDArray[np.float64]
    reverse: NDArray[np.bool_]  # per waypoint: driven backwards
    speed_limit_m_s: float
    goal_tolerance_m: float = 0.2
    goal_tolerance_rad: float = math.radians(3.0)
    label: str = ""

    @property
    def goal(self) -> Pose2D:
        x, y, h = self.poses[-1]
        return Pose2D(float(x), float(y), float(h))

    @property
    def length_m(self) -> float:
        return (
            float(np.hypot(*np.diff(self.poses[:, :2], axis=0).T).sum())
            if len(self.poses) > 1
            else 0.0
        )


@dataclass(frozen=True)
class TrackCommand:
    """One base command from a path tracker."""

    v_m_s: float
    omega_rad_s: float
    done: bool = False
    failure: str | None = None


class BaseTracker(Protocol):
    """Turns a ``BasePath`` and the current pose into velocity commands (MPC, pure pursuit, ...).

    Machines run one at 10 Hz for ``start_base_path``; the simulator and the ROS adapter share it.
    """

    def reset(self, path: BasePath) -> None: ...

    def command(
        self, pose: Pose2D, v_m_s: float, omega_rad_s: float, t_s: float
    ) -> TrackCommand: ...


@runtime_checkable
class Machine(Protocol):
    """An excavator as skills see it."""

    @property
    def id(self) -> str: ...

    @property
    def model(self) -> MachineModel: ...

    def observe(self) -> Observation: ...

    def start_joint_trajectory(self, trajectory: JointTrajectory) -> Handle: ...

    def start_base_path(self, path: BasePath) -> Handle: ...


@dataclass
class SimpleHandle:
    """A ``Handle`` an implementation can drive: ``finish()`` / ``fail()`` from its own loop."""

    _status: HandleStatus = HandleStatus.RUNNING
    _reason: str | None = None
    on_cancel: list[object] = field(default_factory=list)

    @property
    def status(self) -> HandleStatus:
        return self._status

    @property
    def reason(self) -> str | None:
        return self._reason

    def cancel(self) -> None:
        if self._status is HandleStatus.RUNNING:
            self._status = HandleStatus.CANCELLED
            for fn in self.on_cancel:
                fn()  # type: ignore[operator]

    def finish(self) -> None:
        if self._status is HandleStatus.RUNNING:
            self._status = HandleStatus.SUCCEEDED

    def fail(self, reason: str) -> None:
        if self._status is HandleStatus.RUNNING:
            self._status = HandleStatus.FAILED
            self._reason = reason


@dataclass(frozen=True)
class TruckBed:
    """A spotted truck's bed as the fleet (or perception) reports it onto an excavator's blackboard.

    ``pose`` is the bed's centre in the map frame with the heading along the truck; heights are
    map z. The MRSP's truck dump mode aims inside this box, clear of the rails.
    """

    truck_id: str
    pose: Pose2D
    length_m: float
    width_m: float
    floor_z_m: float
    rail_z_m: float
    payload_t: float = 0.0
    rated_payload_t: float = 0.0
    max_payload_t: float = 0.0
