"""digsite's leaves: the paper's sub-task planners and motion primitives as py_trees behaviours.

Every leaf follows the py_trees lifecycle: ``__init__`` takes its ports only, ``setup(context=)``
receives the ``trees.context.ExcavatorContext`` (machine, plan, operator commands, records),
``initialise`` starts work on the machine, ``update`` polls and returns at once, ``terminate``
cancels what still runs. Motion leaves also stop the machine when a ``PauseUnless`` guard
pauses them and start again from where the machine is when it resumes. Each leaf class carries
its ports and their types as ``SPEC``; the registry (``trees/registry.py``) collects them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from py_trees.common import Status

from base.errors import DigsiteError
from base.tasks import DumpMode
from skills import bmsp, mrsp, primitives
from skills.machine_port import Handle, HandleStatus, Observation
from trees.context import CycleRecord
from trees.leaf import Leaf
from trees.leaves import MAX_AGE_PORT, in_port, inout_port, out_port
from trees.ports import PortBinding
from trees.specs import LeafSpec

RUNNING, SUCCESS, FAILURE = Status.RUNNING, Status.SUCCESS, Status.FAILURE

# A route point counts as reached when the base is this close (a dig can nudge the base).
AT_ROUTE_POINT_M = 0.3
AT_ROUTE_POINT_RAD = math.radians(5.0)
# Regions this small that the LiDAR sees no point of are thin slivers of the plan, not work.
SLIVER_AREA_M2 = 0.5
DUMP_VIEW_RADIUS_M = 4.0

PENETRATION_STEP = 0.6
MIN_PENETRATION_SCALE = 0.2


class ContextLeaf(Leaf):
    """A leaf that needs the excavator's run-time context."""

    def __init__(self, name: str, ports: PortBinding) -> None:
        super().__init__(name, ports)
        self.ctx: Any = None

    def setup(self, **kwargs: Any) -> None:
        ctx = kwargs.get("context")
        if ctx is None:
            raise RuntimeError(
                f"{type(self).__name__} '{self.name}' needs setup(context=...) "
                "with an trees.context.ExcavatorContext"
            )
        self.ctx = ctx

    def observe(self) -> Observation:
        return self.ctx.observe()


# -- guards -----------------------------------------------------------------------------------


class EStopClear(ContextLeaf):
    SPEC = LeafSpec(
        "EStopClear", "Condition", description="SUCCESS while no emergency stop is engaged"
    )

    def update(self) -> Status:
        if self.ctx.control.estop:
            return self.fail(self.ctx.control.reason or "emergency stop")
        return SUCCESS


class NotPaused(ContextLeaf):
    SPEC = LeafSpec(
        "NotPaused",
        "Condition",
        description="SUCCESS while the operator has not paused this machine",
    )

    def update(self) -> Status:
        if self.ctx.control.paused:
            return self.fail(self.ctx.control.reason or "paused by the operator")
        return SUCCESS


class LocalisationHealthy(ContextLeaf):
    SPEC = LeafSpec(
        "LocalisationHealthy",
        "Condition",
        ports=(MAX_AGE_PORT,),
        description="SUCCESS while the base pose is fresh and valid",
    )

    def update(self) -> Status:
        obs = self.observe()
        age = obs.time_s - obs.base.stamp_s
        if not obs.localisation_ok:
            return self.fail("localisation lost: the RTK fix is not valid")
        if age > self.ports.get("max_age_s") + 1e-9:
            return self.fail(f"localisation stale: last base pose {age:.2f} s old")
        return SUCCESS


class LidarAlive(ContextLeaf):
    SPEC = LeafSpec(
        "LidarAlive",
        "Condition",
        ports=(MAX_AGE_PORT,),
        description="SUCCESS while LiDAR point clouds keep arriving",
    )

    def update(self) -> Status:
        obs = self.observe()
        if not obs.lidar_ok or obs.cloud is None:
            return self.fail("LiDAR lost: no point cloud")
        age = obs.time_s - obs.cloud.stamp_s
        if age > self.ports.get("max_age_s") + 1e-9:
            return self.fail(f"LiDAR stale: last point cloud {age:.2f} s old")
        return SUCCESS


# -- iterating the plan -----------------------------------------------------------------------


class NextRoutePoint(ContextLeaf):
    SPEC = LeafSpec(
        "NextRoutePoint",
        "Action",
        ports=(out_port("route_point", int, "index of the route point to work next"),),
        description="pop the next route point of the plan; FAILURE when none is left",
    )

    def update(self) -> Status:
        index = self.ctx.cursor.next_route_point()
        if index is None:
            return self.fail("no route point left")
        self.ports.set("route_point", index)
        return SUCCESS


class NextSubtask(ContextLeaf):
    SPEC = LeafSpec(
        "NextSubtask",
        "Action",
        ports=(
            in_port("route_point", int, "route point whose sub-tasks to pop"),
            out_port("subtask", str, "ID of the sub-task to work next"),
        ),
        description="pop the next sub-task of a route point; FAILURE when none is left",
    )

    def update(self) -> Status:
        sid = self.ctx.cursor.next_subtask(int(self.ports.get("route_point")))
        if sid is None:
            return self.fail("no sub-task left at this route point")
        self.ports.set("subtask", sid)
        return SUCCESS


# -- MRSP -------------------------------------------------------------------------------------


class SubtaskDone(ContextLeaf):
    """SUCCESS once the sub-task's end condition holds (or the journal says it was finished)."""

    SPEC = LeafSpec(
        "SubtaskDone",
        "Condition",
        ports=(in_port("subtask", str, "sub-task ID"),),
        description="SUCCESS once the sub-task's end condition holds",
    )

    def update(self) -> Status:
        sid = str(self.ports.get("subtask"))
        if sid in self.ctx.done:
            return SUCCESS
        sub = self.ctx.subtask(sid)
        self.ctx.subtask_started(sid)
        points = self.ctx.zone_points()
        if points is None:
            return self.fail("no point cloud to check the end condition on")
        try:
            check = mrsp.check_end_condition(points, sub.region, sub.end, sub.target_height_m)
        except DigsiteError as exc:
            if sub.region.area_m2 < SLIVER_AREA_M2:
                self.ctx.records.notes.append(
                    f"{sid}: {sub.region.area_m2:.2f} m2 sliver with no LiDAR point counted as done"
                )
                self.ctx.subtask_finished(sid)
                return SUCCESS
            return self.fail(f"{sid}: {exc}")
        if check.done:
            self.ctx.subtask_finished(sid)
            return SUCCESS
        return self.fail(f"{sid}: {check.why_not}")


class FindAttackPoint(ContextLeaf):
    """Point of attack and dig parameters for the next pass (paper 4.1.1, 4.1.2)."""

    SPEC = LeafSpec(
        "FindAttackPoint",
        "Action",
        ports=(
            in_port("subtask", str, "sub-task ID"),
            out_port("dig_params", "any", "dig motion parameters for Dig"),
        ),
        description="find the point of attack in the sub-task region (MRSP)",
    )

    def update(self) -> Status:
        sid = str(self.ports.get("subtask"))
        sub = self.ctx.subtask(sid)
        obs = self.observe()
        points = self.ctx.zone_points()
        if points is None:
            return self.fail("no point cloud to find the attack point in")
        try:
            params = mrsp.dig_parameters(
                points,
                sub.region,
                obs.base,
                self.ctx.model,
                target_height_m=sub.target_height_m,
                contain_bucket=self.ctx.contain_bucket,
            )
        except DigsiteError as exc:
            return self.fail(f"{sid}: {exc}")
        self.ctx.current_subtask = sid
        if params.note:
            note = f"{sid}: {params.note}"
            if note not in self.ctx.records.notes:
                self.ctx.records.notes.append(note)

        self.ctx.cycle = CycleRecord(sid, obs.time_s, predicted_m3=params.predicted_volume_m3)
        self.ports.set("dig_params", params)
        return SUCCESS


class ReduceDepth(ContextLeaf):
    """Recovery for a stalled dig: the next attempt penetrates shallower."""

    SPEC = LeafSpec(
        "ReduceDepth",
        "Action",
        ports=(inout_port("penetration_scale", float, "penetration scale to lower", default=1.0),),
        description="recovery for a stalled dig: lower the penetration scale",
    )

    def update(self) -> Status:
        scale = float(self.ports.get("penetration_scale")) * PENETRATION_STEP
        if scale < MIN_PENETRATION_SCALE:
            return self.fail(
                f"cannot dig shallower than {MIN_PENETRATION_SCALE:.0%} of the planned penetration"
            )
        self.ports.set("penetration_scale", scale)
        return SUCCESS


class WaitForTruck(ContextLeaf):
    """Wait (RUNNING, not failing) until a truck is spotted at this excavator, up to a timeout."""

    SPEC = LeafSpec(
        "WaitForTruck",
        "Action",
        ports=(
            in_port("timeout_s", float, "how long to wait [s]", default=600.0),
            out_port("truck", "any", "the spotted truck's bed"),
        ),
        description="wait until a truck is spotted at this excavator",
    )

    def initialise(self) -> None:
        self.t0 = self.ctx.now()

    def update(self) -> Status:
        truck = self.ctx.truck()
        if truck is not None:
            self.ports.set("truck", truck)
            return SUCCESS
        waited = self.ctx.now() - self.t0
        if waited >= float(self.ports.get("timeout_s")) - 1e-9:
            return self.fail(f"no truck spotted in {waited:.0f} s")
        self.feedback_message = f"waiting for a truck ({waited:.0f} s)"
        return RUNNING


class WaitForLidar(ContextLeaf):
    SPEC = LeafSpec(
        "WaitForLidar",
        "Action",
        ports=(in_port("timeout_s", float, "how long to wait [s]", default=30.0),),
        description="wait until LiDAR point clouds arrive again",
    )

    def initialise(self) -> None:
        self.t0 = self.ctx.now()

    def update(self) -> Status:
        obs = self.observe()
        if obs.lidar_ok and obs.cloud is not None:
            return SUCCESS
        if self.ctx.now() - self.t0 >= float(self.ports.get("timeout_s")) - 1e-9:
            return self.fail(f"LiDAR still lost after {self.ports.get('timeout_s'):g} s")
        return RUNNING


# -- motions ----------------------------------------------------------------------------------


class MotionLeaf(ContextLeaf):
    """Starts one command on the machine and polls its handle; stops it when paused."""

    primitive = "motion"

    def initialise(self) -> None:
        self.handle: Handle | None = None
        self.error: str | None = None
        self.done_already = False
        self._start()

    def _start(self) -> None:
        self.handle, self.error, self.done_already = None, None, False
        try:
            handle = self.start()
        except DigsiteError as exc:
            self.error = str(exc)
            return
        if handle is None:
            self.done_already = True
        self.handle = handle

    def start(self) -> Handle | None:
        """Start the command (None: nothing to do). Raise ``DigsiteError`` with the reason."""
        raise NotImplementedError

    def finished(self) -> None:
        """Called once when the command succeeded."""

    def update(self) -> Status:
        if self.error is not None:
            self.ctx.primitive(self.primitive, self._label(), "FAILED", self.error)
            return self.fail(self.error)
        if self.done_already:
            return SUCCESS
        if self.handle is None:  # paused: on_resume starts again
            return RUNNING
        status = self.handle.status
        if status is HandleStatus.RUNNING:
            return RUNNING
        if status is HandleStatus.SUCCEEDED:
            self.finished()
            self.ctx.primitive(self.primitive, self._label(), "SUCCEEDED", None)
            return SUCCESS
        reason = self.handle.reason or status.value.lower()
        self.ctx.primitive(self.primitive, self._label(), status.value, reason)
        return self.fail(f"{self.primitive} {self._label()}: {reason}")

    def terminate(self, new_status: Status) -> None:
        handle = getattr(self, "handle", None)
        if handle is not None and handle.status is HandleStatus.RUNNING:
            handle.cancel()

    def on_pause(self) -> None:
        if self.handle is not None and self.handle.status is HandleStatus.RUNNING:
            self.handle.cancel()
        self.handle = None

    def on_resume(self) -> None:
        if not self.done_already and self.error is None:
            self._start()

    def _label(self) -> str:
        return str(self.ctx.current_subtask or "")


class Dig(MotionLeaf):
    SPEC = LeafSpec(
        "Dig",
        "Action",
        ports=(
            in_port("dig_params", "any", "dig motion parameters from FindAttackPoint"),
            in_port(
                "penetration_scale",
                float,
                "scale of the penetration depth (recovery lowers it)",
                default=1.0,
            ),
        ),
        description="run one dig motion primitive",
    )

    primitive = "dig"

    def start(self) -> Handle | None:
        params = self.ports.get("dig_params")
        scale = float(self.ports.get("penetration_scale"))
        obs = self.observe()
        if params is None:
            raise DigsiteError("Dig has no dig_params (run FindAttackPoint first)")
        if scale < 1.0 - 1e-9 and self.ctx.current_subtask is not None:
            sub = self.ctx.subtask(self.ctx.current_subtask)
            points = self.ctx.zone_points()
            if points is None:
                raise DigsiteError("no point cloud to plan the shallower dig on")
            params = mrsp.dig_parameters(
                points,
                sub.region,
                obs.base,
                self.ctx.model,
                target_height_m=sub.target_height_m,
                contain_bucket=self.ctx.contain_bucket,
                penetration_scale=scale,
            )
        traj = primitives.dig_trajectory(self.ctx.model, params, obs.base, obs.joints)
        if self.ctx.cycle is not None:
            self.ctx.cycle.penetration_scale = scale
        self._traj, self._base, self._load0 = traj, obs.base, obs.bucket_load_m3
        self._cut_path = traj
        self._t0 = self.ctx.now()
        self._swing_err: list[float] = []
        return self.ctx.machine.start_joint_trajectory(traj)

    def update(self) -> Status:
        status = super().update()
        if status == RUNNING and self.handle is not None:
            self._record_swing()
        return status

    def _record_swing(self) -> None:
        """How far the swing (encoder) is from the plan while the bucket cuts: the arm's
        sideways error moves the cut strip, which decides the cells at the strip's edges."""
        traj = self._traj
        if traj is not self._cut_path or traj.may_cut is None:
            return
        k = min(
            int(np.searchsorted(traj.times_s, self.ctx.now() - self._t0)), len(traj.times_s) - 1
        )
        if traj.may_cut[k]:
            err = self.observe().joints.position_rad[0] - traj.positions_rad[k, 0]
            self._swing_err.append(float(np.remainder(err + np.pi, 2 * np.pi) - np.pi))

    def on_pause(self) -> None:
        # where in its plan the dig stopped: a pause in the soil resumes the rest of the cut
        traj = getattr(self, "_traj", None)
        self._paused_at_k = None
        if traj is not None and self.handle is not None:
            elapsed = self.ctx.now() - self._t0
            self._paused_at_k = min(
                int(np.searchsorted(traj.times_s, elapsed)), len(traj.times_s) - 1
            )
        super().on_pause()

    def on_resume(self) -> None:
        k = getattr(self, "_paused_at_k", None)
        self._paused_at_k = None
        traj = getattr(self, "_traj", None)
        in_soil = (
            k is not None and traj is not None and traj.may_cut is not None and traj.may_cut[k]
        )
        if k is None or not in_soil or self.error is not None or self.done_already:
            super().on_resume()  # paused before the bucket entered the soil: start again
            return
        try:
            rest = _remaining_cut(self.ctx.model, traj, k, self.observe().joints.as_array())
            self.handle = self.ctx.machine.start_joint_trajectory(rest)
        except DigsiteError as exc:
            self.handle, self.error = None, f"resuming the dig after a pause: {exc}"
            return
        self._traj, self._t0 = rest, self.ctx.now()

    def finished(self) -> None:
        obs = self.observe()
        self._carve(obs.bucket_load_m3 - self._load0)
        cycle = self.ctx.cycle
        if cycle is not None:
            cycle.load_m3 = obs.bucket_load_m3
            cycle.fill_ratio = obs.bucket_load_m3 / self.ctx.model.bucket_heaped_m3
            cycle.dig_end_s = obs.time_s

    def _carve(self, taken_m3: float) -> None:
        """Tell the terrain memory where the teeth cut (the LiDAR may not see a deep floor)."""
        cut = self._cut_path.may_cut
        q = self._cut_path.positions_rad if cut is None else self._cut_path.positions_rad[cut]
        if self._swing_err:  # the strip where the arm actually was, sideways
            q = q.copy()
            q[:, 0] += float(np.median(self._swing_err))
        teeth, _ = primitives.arm_points_map(self.ctx.model, q, self._base)
        self.ctx.memory.carve(teeth, self.ctx.model.bucket_width_m, taken_m3)


class Dump(MotionLeaf):
    """Dump mode fixed, floating or truck (paper 4.1.3).

    The cab-mounted LiDAR faces the dig while the next dump is planned, so it does not see the
    spoil heap (or the bed's load) grown by earlier dumps: each dump takes one scan as its
    bucket opens over the target and remembers the points around it (``ctx.dump_views``), and
    the next dump plans on the current scan plus those points.
    """

    SPEC = LeafSpec(
        "Dump",
        "Action",
        ports=(
            in_port("subtask", str, "sub-task ID (its dump spec)"),
            in_port(
                "truck",
                "any",
                "the truck bed to dump into (truck mode; unwritten: the truck spotted now)",
                default="{truck}",
                required=False,
            ),
        ),
        description="run one dump motion primitive (fixed, floating or truck mode)",
    )

    primitive = "dump"

    def start(self) -> Handle | None:
        sid = str(self.ports.get("subtask"))
        sub = self.ctx.subtask(sid)
        obs = self.observe()
        truck = self.ports.get("truck", None) if sub.dump.mode is DumpMode.TRUCK else None
        if sub.dump.mode is DumpMode.TRUCK and truck is None:
            truck = self.ctx.truck()
        plan_point = sub.dump.points_map_m[0] if sub.dump.points_map_m else None
        target = mrsp.dump_target(
            sub.dump,
            obs.base,
            self.ctx.model,
            points_map=_with_dump_views(obs, self.ctx.dump_views),
            truck=truck,
            plan_point_map=plan_point,
            bucket_load_t=obs.bucket_load_m3 * self.ctx.density_t_m3,
        )
        if target is None:
            raise DigsiteError(f"{sid}: no truck spotted to dump into")
        # swing back facing the region: the cab LiDAR must see it for the end condition
        facing = sub.region.seen_from(obs.base.pose2d()).alpha_rad
        traj = primitives.dump_trajectory(
            self.ctx.model, target, obs.base, obs.joints, return_swing_rad=facing
        )
        handle = self.ctx.machine.start_joint_trajectory(traj)
        self._view_at_s: float | None = self.ctx.now() + _phase_end_s(traj, "open")
        self._drop_xy = (target.drop_x_map, target.drop_y_map)
        self._view_key = (
            target.truck_id or "ground",
            round(target.drop_x_map),
            round(target.drop_y_map),
        )
        return handle

    def update(self) -> Status:
        status = super().update()
        view_at = getattr(self, "_view_at_s", None)
        if view_at is not None and self.ctx.now() >= view_at - 1e-9:
            self._view_at_s = None
            self._remember_view()
        return status

    def _remember_view(self) -> None:
        cloud = self.observe().cloud
        if cloud is None:
            return
        pts = np.asarray(cloud.points_map, dtype=float)
        near = np.hypot(pts[:, 0] - self._drop_xy[0], pts[:, 1] - self._drop_xy[1])
        self.ctx.dump_views[self._view_key] = pts[near <= DUMP_VIEW_RADIUS_M]

    def finished(self) -> None:
        cycle = self.ctx.cycle
        if cycle is not None:
            cycle.dump_end_s = self.ctx.now()
            self.ctx.records.cycles.append(cycle)
            self.ctx.cycle = None


class BaseMove(MotionLeaf):
    """Drive to a route point along the BMSP's path (paper 4.2), tracked by the machine's MPC."""

    SPEC = LeafSpec(
        "BaseMove",
        "Action",
        ports=(
            in_port("route_point", int, "index of the target route point"),
            in_port("backend", str, "base path planner", default="hybrid_astar"),
            out_port(
                "path_length_m",
                float,
                "length of the driven path [m]",
                default="{path_length_m}",
                required=False,
            ),
        ),
        description="drive the base to a route point (BMSP)",
    )

    primitive = "base_move"

    def start(self) -> Handle | None:
        index = int(self.ports.get("route_point"))
        rp = self.ctx.route_point(index)
        obs = self.observe()
        here = obs.base.pose2d()
        target = rp.pose
        if (
            here.distance(target) <= AT_ROUTE_POINT_M
            and abs(math.remainder(here.heading_rad - target.heading_rad, 2 * math.pi))
            <= AT_ROUTE_POINT_RAD
        ):
            return None
        if obs.cloud is None:
            raise DigsiteError(f"no point cloud to plan the move to route point {index}")
        replans = self.ctx.replans.get(index, 0)
        backend = str(self.ports.get("backend") or self.ctx.backend)
        planned = bmsp.plan_base_move_from_cloud(
            here,
            rp.move,
            obs.cloud.points_map,
            self.ctx.model,
            backend=backend,
            use_nominal=replans == 0,
        )
        self.length_m = planned.path.length_m
        return self.ctx.machine.start_base_path(planned.path)

    def finished(self) -> None:
        self.ctx.records.base_travel_m += getattr(self, "length_m", 0.0)
        self.ports.set("path_length_m", getattr(self, "length_m", 0.0))

    def _label(self) -> str:
        return f"rp{self.ports.get('route_point')}"


class Replan(ContextLeaf):
    """Recovery for a blocked base path: the next attempt plans around what the LiDAR sees
    instead of taking the planner's nominal path."""

    SPEC = LeafSpec(
        "Replan",
        "Action",
        ports=(in_port("route_point", int, "index of the target route point"),),
        description="recovery for a blocked base path: plan again around obstacles",
    )

    def update(self) -> Status:
        index = int(self.ports.get("route_point"))
        self.ctx.replans[index] = self.ctx.replans.get(index, 0) + 1
        return SUCCESS


def _phase_end_s(traj: Any, phase: str) -> float:
    """Time from the trajectory's start to the end of its last ``phase`` sample (else its end)."""
    ends = [last for name, _, last in traj.phases if name == phase]
    return float(traj.times_s[ends[-1]]) if ends else float(traj.duration_s)


def _with_dump_views(obs: Observation, views: dict[Any, Any]) -> Any:
    """The current scan plus the points remembered around earlier dump targets."""
    if obs.cloud is None or not views:
        return obs.cloud
    return np.concatenate([np.asarray(obs.cloud.points_map, dtype=float), *views.values()])


def _remaining_cut(model: Any, traj: Any, k: int, q_now: np.ndarray) -> Any:
    """The rest of a dig trajectory from sample ``k``, from where the arm stopped, re-timed from
    rest, all of it a cutting phase (the bucket is in the soil)."""
    pts = np.vstack([q_now, traj.positions_rad[k:]])
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s_cum = np.concatenate([[0.0], np.cumsum(step)])
    if s_cum[-1] < 1e-9:
        raise DigsiteError("nothing left of the dig to resume")
    u_knots = s_cum / s_cum[-1]

    def path(u: Any) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return np.column_stack([np.interp(u, u_knots, pts[:, j]) for j in range(pts.shape[1])])

    return primitives.time_parametrize(
        model, [primitives.Segment("resume", path, True)], label="dig (resumed)"
    )
