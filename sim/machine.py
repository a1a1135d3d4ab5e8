"""``SimMachine``: one simulated excavator behind the ``skills.machine_port.Machine`` port.

The world calls ``_physics_step`` at 100 Hz and ``_frame`` at 10 Hz; everything a skill sees goes
through ``observe`` / ``start_joint_trajectory`` / ``start_base_path``. Commands are checked at the
edge (a bad one raises ``SimulationError`` and changes nothing); what goes wrong while running
(stall on the hard layer, ground collision outside a dig phase, tracking error, a base leaving
the site) ends the handle as FAILED with the reason. ``docs/simulator.md`` has the figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from base.errors import SimulationError
from base.geometry import Pose2D
from sim.arm import ArmDrive, ArmParams, TrajectoryRun, validate_trajectory
from sim.base import BaseDrive, BaseParams
from sim.lidar import LidarConfig, SurfaceSampler
from sim.sensors import FrameState, RtkConfig, SensorSuite
from skills.catalogue import JOINTS, MachineModel
from skills.machine_port import (
    BasePath,
    BasePose,
    BaseTracker,
    Handle,
    JointState,
    JointTrajectory,
    Observation,
    PointCloud,
    SimpleHandle,
)

if TYPE_CHECKING:
    from sim.world import World

TrackerFactory = Callable[[MachineModel], BaseTracker]


@dataclass(frozen=True)
class DumpEvent:
    """Where a bucket load went when it leaked out (a dump is a deliberate leak)."""

    time_s: float
    volume_m3: float
    target: str  # "truck:<id>", "terrain" or "spill"
    x: float
    y: float


class BaseRun:
    __slots__ = ("handle", "path", "tracker")

    def __init__(self, path: BasePath, tracker: BaseTracker, handle: SimpleHandle) -> None:
        self.path = path
        self.tracker = tracker
        self.handle = handle


class SimMachine:
    """A simulated excavator: arm, base, bucket, sensors. Create it with ``World.add_excavator``."""

    def __init__(
        self,
        world: World,
        index: int,
        id: str,
        model: MachineModel,
        pose: Pose2D,
        *,
        lidar: LidarConfig,
        tracker_factory: TrackerFactory,
        arm: ArmParams,
        base: BaseParams,
        rtk: RtkConfig,
        joints_rad: tuple[float, ...],
    ) -> None:
        self._world = world
        self.index = index
        self._id = id
        self._model = model
        self.lidar_config = lidar
        self.tracker_factory = tracker_factory
        self.arm_params = arm
        self.base_params = base
        self.arm = ArmDrive(model, joints_rad, arm)
        self.base = BaseDrive(model, pose, base)
        self.sensors = SensorSuite(world.seed, index, lidar, rtk, arm.encoder_noise_rad)
        self.bucket_m3 = 0.0
        self.lidar_alive = True
        self.localisation_ok = True
        self.last_dump: DumpEvent | None = None
        self.dumps = 0
        self._traj: TrajectoryRun | None = None
        self._base_run: BaseRun | None = None
        self._frame_state: FrameState | None = None
        self._good_frame: FrameState | None = None  # the last frame with localisation
        dt = world.physics_dt_s
        self._alpha_arm = 1.0 - math.exp(-dt / arm.lag_s)
        self._alpha_base = 1.0 - math.exp(-dt / base.lag_s)
        self.base.fit(world.terrain, force=True)
        self._teeth = self._teeth_map(self.arm.q)

    # -- the Machine port -----------------------------------------------------------------------

    @property
    def id(self) -> str:
        return self._id

    @property
    def model(self) -> MachineModel:
        return self._model

    def observe(self) -> Observation:
        """Time, RTK base pose, encoders, the latest scan (lazy), bucket load estimate."""
        w = self._world
        frame = self._frame_state
        assert frame is not None
        good = frame if self.localisation_ok or self._good_frame is None else self._good_frame
        base = self.sensors.rtk_fix(good)
        step = w.steps
        e = self.sensors.encoder_noise(step)
        q = self.arm.q
        joints = JointState(
            (q[0] + e[0], q[1] + e[1], q[2] + e[2], q[3] + e[3]),
            (self.arm.v[0], self.arm.v[1], self.arm.v[2], self.arm.v[3]),
            w.time_s,
        )
        cloud = self._cloud(frame) if self.lidar_alive else None
        load = self.sensors.load_estimate(frame.frame, self.bucket_m3)
        return Observation(
            w.time_s,
            base,
            joints,
            cloud,
            load,
            localisation_ok=self.localisation_ok,
            lidar_ok=self.lidar_alive,
        )

    def start_joint_trajectory(self, trajectory: JointTrajectory) -> Handle:
        """Follow ``trajectory`` from now on (preempting a running one, which becomes CANCELLED)."""
        validate_trajectory(trajectory, self._model, self.arm.q, self.arm_params)
        handle = SimpleHandle()
        run = TrajectoryRun(trajectory, handle)
        handle.on_cancel.append(lambda: self._cancel_arm(run))
        if self._traj is not None:
            self._traj.handle.cancel()  # type: ignore[attr-defined]
        self.arm.reset_controllers()
        self._traj = run
        return handle

    def start_base_path(self, path: BasePath) -> Handle:
        """Drive ``path`` with a fresh tracker from ``tracker_factory`` (preempts a running one)."""
        self._validate_path(path)
        tracker = self.tracker_factory(self._model)
        tracker.reset(path)
        handle = SimpleHandle()
        run = BaseRun(path, tracker, handle)
        handle.on_cancel.append(lambda: self._cancel_base(run))
        if self._base_run is not None:
            self._base_run.handle.cancel()
        self._base_run = run
        self._drive_tick(run)
        return handle

    # -- fault injection and inspection ---------------------------------------------------------

    def set_lidar_alive(self, alive: bool) -> None:
        """LiDAR fault: while dead, ``observe().cloud`` is None and ``lidar_ok`` False."""
        self.lidar_alive = bool(alive)

    def set_localisation_ok(self, ok: bool) -> None:
        """RTK fault: the pose freezes at the last good fix, ``localisation_ok`` is False."""
        self.localisation_ok = bool(ok)

    def set_joint_gain(self, joint: str, gain: float) -> None:
        """Hydraulic fault: scale a joint's flow (0 = the joint cannot move)."""
        if joint not in JOINTS or not (math.isfinite(gain) and gain >= 0):
            raise SimulationError(
                f"set_joint_gain: joint must be one of {JOINTS} and gain >= 0, "
                f"got {joint!r}, {gain!r}"
            )
        self.arm.gain[JOINTS.index(joint)] = float(gain)

    @property
    def active_joint_handle(self) -> Handle | None:
        return None if self._traj is None else self._traj.handle  # type: ignore[return-value]

    @property
    def active_base_handle(self) -> Handle | None:
        return None if self._base_run is None else self._base_run.handle

    @property
    def busy(self) -> bool:
        return self._traj is not None or self._base_run is not None or self.base.moving

    def true_pose2d(self) -> Pose2D:
        return self.base.pose2d()

    def true_base_pose(self) -> BasePose:
        b = self.base
        return BasePose(b.x, b.y, b.z, b.roll, b.pitch, b.yaw, self._world.time_s)

    def joints_true(self) -> tuple[float, float, float, float]:
        q = self.arm.q
        return q[0], q[1], q[2], q[3]

    def teeth_map(self) -> tuple[float, float, float]:
        return self._teeth

    # -- world hooks ----------------------------------------------------------------------------

    def _frame(self, frame: int) -> None:
        """10 Hz: capture the frame's true state, run the base tracker, scan if eager."""
        b = self.base
        b.fit(self._world.terrain)  # soil dumped under the tracks tilts a parked base too
        w = self._world
        self._frame_state = FrameState(
            frame,
            frame * w.steps_per_frame * w.physics_dt_s,
            (b.x, b.y, b.z, b.roll, b.pitch, b.yaw),
            b.rot,
            self.arm.q[0],
            self._model.lidar_mount_m,
            self.lidar_config.tilt_deg,
        )
        if self.localisation_ok:
            self._good_frame = self._frame_state
        if self._base_run is not None:
            self._drive_tick(self._base_run)
        if self.lidar_config.eager and self.lidar_alive:
            self._cloud(self._frame_state)

    def _physics_step(self, step: int) -> None:
        if self._base_run is not None or self.base.moving:
            self._base_step()
        if self._traj is not None:
            self._arm_step(self._traj, step)

    # -- internals: sensors ---------------------------------------------------------------------

    def _cloud(self, frame: FrameState) -> PointCloud:
        w = self._world
        return self.sensors.cloud(
            frame, lambda: SurfaceSampler(w.terrain, list(w.trucks.values())), w._pending.lazy_cloud
        )

    # -- internals: base ------------------------------------------------------------------------

    def _validate_path(self, path: BasePath) -> None:
        poses = np.asarray(path.poses, dtype=float)
        rev = np.asarray(path.reverse)
        label = f"base path '{path.label}'" if path.label else "base path"
        if poses.ndim != 2 or poses.shape[1] != 3 or len(poses) < 1:
            raise SimulationError(
                f"{label}: poses must be (N, 3) x, y, heading with N >= 1, got shape {poses.shape}"
            )
        if rev.shape != (len(poses),):
            raise SimulationError(
                f"{label}: reverse needs one flag per pose ({len(poses)}), got shape {rev.shape}"
            )
        if not np.isfinite(poses).all():
            k = int(np.flatnonzero(~np.isfinite(poses).all(axis=1))[0])
            raise SimulationError(f"{label}: pose {k} has a NaN or infinite value")
        for name in ("speed_limit_m_s", "goal_tolerance_m", "goal_tolerance_rad"):
            v = getattr(path, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise SimulationError(f"{label}: {name} must be a positive number, got {v!r}")
        margin = self._world.footprint_margin_m(self._model)
        t = self._world.terrain
        for k, (x, y, _) in enumerate(poses):
            if not t.contains_xy(x, y, margin):
                raise SimulationError(
                    f"{label}: pose {k} ({x:.2f}, {y:.2f}) puts the machine off the site "
                    f"(the footprint needs {margin:.1f} m inside x {t.bounds[0]:.1f}.."
                    f"{t.bounds[2]:.1f}, y {t.bounds[1]:.1f}..{t.bounds[3]:.1f})"
                )

    def _drive_tick(self, run: BaseRun) -> None:
        if run.handle.status.done:
            return
        if not self.localisation_ok:
            self._end_base(run, "localisation lost while driving")
            return
        frame = self._frame_state
        assert frame is not None
        fix = self.sensors.rtk_fix(frame)
        b = self.base
        v = 0.5 * (b.v_left + b.v_right)
        w = (b.v_right - b.v_left) / (2.0 * b.half_gauge)
        cmd = run.tracker.command(fix.pose2d(), v, w, self._world.time_s)
        if cmd.failure:
            self._end_base(run, f"tracker: {cmd.failure}")
        elif cmd.done:
            self._end_base(run, None)
        elif not (math.isfinite(cmd.v_m_s) and math.isfinite(cmd.omega_rad_s)):
            self._end_base(
                run, f"tracker gave a non-finite command ({cmd.v_m_s}, {cmd.omega_rad_s})"
            )
        else:
            b.command(cmd.v_m_s, cmd.omega_rad_s)

    def _base_step(self) -> None:
        w = self._world
        b = self.base
        b.step(w.physics_dt_s, self._alpha_base)
        b.fit(w.terrain)
        margin = 0.5 * w.footprint_margin_m(self._model)
        if not w.terrain.contains_xy(b.x, b.y, margin) and self._base_run is not None:
            self._end_base(self._base_run, f"base left the site at ({b.x:.2f}, {b.y:.2f})")
        self._teeth = self._teeth_map(self.arm.q)

    def _end_base(self, run: BaseRun, failure: str | None) -> None:
        self.base.stop()
        if failure is None:
            run.handle.finish()
        else:
            run.handle.fail(failure)
        if self._base_run is run:
            self._base_run = None

    def _cancel_base(self, run: BaseRun) -> None:
        if self._base_run is run:
            self.base.stop()
            self._base_run = None

    # -- internals: arm -------------------------------------------------------------------------

    def _teeth_map(self, q: list[float]) -> tuple[float, float, float]:
        m = self._model
        sw, bo, st, bu = q
        a2 = bo + st
        p = a2 + bu
        r = (
            m.boom_foot_x_m
            + m.boom_m * math.cos(bo)
            + m.stick_m * math.cos(a2)
            + m.bucket_m * math.cos(p)
        )
        z = (
            m.boom_foot_z_m
            + m.boom_m * math.sin(bo)
            + m.stick_m * math.sin(a2)
            + m.bucket_m * math.sin(p)
        )
        return self._to_map(r * math.cos(sw), r * math.sin(sw), z)

    def _to_map(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        b = self.base
        R = b.rot
        return (
            b.x + R[0] * x + R[1] * y + R[2] * z,
            b.y + R[3] * x + R[4] * y + R[5] * z,
            b.z + R[6] * x + R[7] * y + R[8] * z,
        )

    def _arm_step(self, run: TrajectoryRun, step: int) -> None:
        w = self._world
        dt = w.physics_dt_s
        run.steps += 1
        tau = run.steps * dt
        ref, ref_v, may_cut = run.reference(tau)
        arm = self.arm
        e = self.sensors.encoder_noise(step)
        q = arm.q
        meas = [q[0] + e[0], q[1] + e[1], q[2] + e[2], q[3] + e[3]]
        q_prev = list(q)
        arm.step(ref, ref_v, meas, dt, self._alpha_arm)
        p0 = self._teeth
        p1 = self._teeth_map(arm.q)
        terrain = w.terrain
        hard = terrain.hard_at(p1[0], p1[1]) if terrain.hard_z is not None else -math.inf
        if p1[2] < hard - 0.01 and terrain.contains_xy(p1[0], p1[1]):
            # rock: the teeth cannot go on, the cylinders stall where they are
            arm.q = q_prev
            arm.stop()
            p1 = p0
            run.stall_steps += 1
            if run.stall_steps * dt >= self.arm_params.stall_time_s:
                self._end_arm(
                    run,
                    f"stall: bucket teeth on the hard layer at ({p0[0]:.2f}, "
                    f"{p0[1]:.2f}), z {p0[2]:.2f} m (rock at {hard:.2f} m); "
                    f"{self._worst_error(run, ref)}",
                )
                return
        else:
            run.stall_steps = 0
        self._teeth = p1
        if may_cut:
            if p1 != p0:
                self._cut(p0, p1)
        elif self._collides(run, p1):
            return
        if self.bucket_m3 > 0.0 and not may_cut:
            self._maybe_leak()
        self._watch(run, ref, tau)

    def _cut(self, p0: tuple[float, float, float], p1: tuple[float, float, float]) -> None:
        w = self._world
        cap = w.soil.fill_limit * self._model.bucket_heaped_m3 - self.bucket_m3
        if cap <= 0.0:
            return
        b = self.base
        R = b.rot
        sw = self.arm.q[0]
        ux = R[0] * math.cos(sw) + R[1] * math.sin(sw)
        uy = R[3] * math.cos(sw) + R[4] * math.sin(sw)
        n = math.hypot(ux, uy) or 1.0
        lateral = (-uy / n, ux / n)
        self.bucket_m3 += w.terrain.cut_strip(p0, p1, lateral, self._model.bucket_width_m, cap)

    def _collides(self, run: TrajectoryRun, p: tuple[float, float, float]) -> bool:
        w = self._world
        tol = self.arm_params.collision_tolerance_m
        what = None
        ground = w.terrain.cell_height_or_nan(p[0], p[1])
        if p[2] < ground - tol:  # False for NaN: off the grid
            what = f"{ground - p[2]:.2f} m below the terrain"
        for truck in w.trucks.values():
            if what is None and truck.on_site and truck.footprint_contains(p[0], p[1]):
                top = truck.surface_z_at(p[0], p[1])
                if p[2] < top - tol:
                    what = f"{top - p[2]:.2f} m into truck '{truck.id}'"
        if what is None:
            return False
        phase = run.traj.phase_at(run.k) or "-"
        self._end_arm(
            run,
            f"collision: bucket teeth {what} at ({p[0]:.2f}, {p[1]:.2f}) outside "
            f"a dig phase (sample {run.k}, phase '{phase}')",
        )
        return True

    def _bucket_pitch_map(self) -> float:
        """Pin-to-teeth angle above the map horizontal, in the swing plane (base tilt included)."""
        q = self.arm.q
        p = q[1] + q[2] + q[3]
        c, s = math.cos(q[0]), math.sin(q[0])
        R = self.base.rot
        dx, dy, dz = c * math.cos(p), s * math.cos(p), math.sin(p)
        mx = R[0] * dx + R[1] * dy + R[2] * dz
        my = R[3] * dx + R[4] * dy + R[5] * dz
        mz = R[6] * dx + R[7] * dy + R[8] * dz
        ux, uy = R[0] * c + R[1] * s, R[3] * c + R[4] * s  # swing direction in the map
        n = math.hypot(ux, uy) or 1.0
        return math.atan2(mz, (mx * ux + my * uy) / n)

    def _maybe_leak(self) -> None:
        pitch = self._bucket_pitch_map()
        opening = (pitch + 2.0 * math.pi) % (2.0 * math.pi) - math.pi
        if opening <= self._world.soil.leak_open_rad:
            return
        q = self.arm.q
        m = self._model
        sw = q[0]
        a2 = q[1] + q[2]
        p = a2 + q[3]
        r = (
            m.boom_foot_x_m
            + m.boom_m * math.cos(q[1])
            + m.stick_m * math.cos(a2)
            + 0.5 * m.bucket_m * math.cos(p)
        )
        z = (
            m.boom_foot_z_m
            + m.boom_m * math.sin(q[1])
            + m.stick_m * math.sin(a2)
            + 0.5 * m.bucket_m * math.sin(p)
        )
        x, y, _ = self._to_map(r * math.cos(sw), r * math.sin(sw), z)
        vol = self.bucket_m3
        self.bucket_m3 = 0.0
        target = self._world._drop(x, y, vol)
        self.last_dump = DumpEvent(self._world.time_s, vol, target, x, y)
        self.dumps += 1

    def _watch(self, run: TrajectoryRun, ref: list[float], tau: float) -> None:
        p = self.arm_params
        q = self.arm.q
        err = max(abs(ref[j] - q[j]) for j in range(4))
        dt = self._world.physics_dt_s
        if tau >= run.duration_s:
            if err <= p.settle_tolerance_rad:
                self._end_arm(run, None)
            elif tau > run.duration_s + p.settle_timeout_s:
                self._end_arm(
                    run,
                    f"tracking: did not settle within "
                    f"{math.degrees(p.settle_tolerance_rad):.1f} deg of the final "
                    f"pose in {p.settle_timeout_s:.1f} s; "
                    f"{self._worst_error(run, ref)}",
                )
            return
        if err > p.tracking_bound_rad:
            run.err_steps += 1
            if run.err_steps * dt > p.tracking_time_s:
                self._end_arm(run, self._tracking_reason(run, ref, tau))
        else:
            run.err_steps = 0

    def _tracking_reason(self, run: TrajectoryRun, ref: list[float], tau: float) -> str:
        q = self.arm.q
        j = max(range(4), key=lambda i: abs(ref[i] - q[i]))
        bound = math.degrees(self.arm_params.tracking_bound_rad)
        if self.arm.at_limit[j]:
            lim = self.arm.hi[j] if q[j] >= self.arm.hi[j] else self.arm.lo[j]
            return (
                f"joint limit: {JOINTS[j]} held at its limit {math.degrees(lim):.1f} deg while "
                f"the reference is {math.degrees(ref[j]):.1f} deg (t={tau:.2f} s)"
            )
        return (
            f"tracking error: {JOINTS[j]} {math.degrees(abs(ref[j] - q[j])):.1f} deg from the "
            f"reference for {self.arm_params.tracking_time_s:.1f} s at t={tau:.2f} s "
            f"(bound {bound:.1f} deg)"
        )

    def _worst_error(self, run: TrajectoryRun, ref: list[float]) -> str:
        q = self.arm.q
        j = max(range(4), key=lambda i: abs(ref[i] - q[i]))
        return f"tracking error {math.degrees(abs(ref[j] - q[j])):.1f} deg on {JOINTS[j]}"

    def _end_arm(self, run: TrajectoryRun, failure: str | None) -> None:
        self.arm.stop()
        self.arm.reset_controllers()
        h = run.handle
        if failure is None:
            h.finish()  # type: ignore[attr-defined]
        else:
            h.fail(failure)  # type: ignore[attr-defined]
        if self._traj is run:
            self._traj = None
        if self.bucket_m3 > 0.0:
            self._maybe_leak()

    def _cancel_arm(self, run: TrajectoryRun) -> None:
        if self._traj is run:
            self.arm.stop()
            self.arm.reset_controllers()
            self._traj = None
