"""The simulated site for one task: terrain with the task's material, the excavator, a truck.

``build_world`` makes a ``sim.world.World`` from a task and its plan: flat ground covering the
zone, the route points and the dump points with room to work, a box pile on the zone for pile
tasks, the excavator a few metres before its first route point, and (truck mode) a truck
standing where the task says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from base.errors import InputError
from base.geometry import Pose2D
from base.plan import Plan
from base.tasks import DumpMode, Task
from executive.kinds import task_kind
from executive.trucks import add_truck_pool
from sim.terrain import Terrain
from sim.truck import TruckSpec
from sim.world import World
from skills.catalogue import MachineModel
from skills.kinematics import ready_pose
from skills.mpc import MPCTracker

APPROACH_M = 3.0  # the excavator starts this far before its first route point
ARM_CLEARANCE_M = 1.0  # the bucket starts this far above the material under it
SITE_MARGIN_M = 6.0


@dataclass(frozen=True)
class SiteOptions:
    resolution_m: float = 0.1
    seed: int = 0
    approach_m: float = APPROACH_M
    hard_layer_depth_m: float | None = None


def start_pose(task: Task, plan: Plan, approach_m: float = APPROACH_M) -> Pose2D:
    """Where the excavator starts: the task's ``start_pose``, else ``approach_m`` before rp0."""
    if task.start_pose is not None:
        return task.start_pose
    first = plan.route_points[0].pose
    return first.compose(-approach_m, 0.0)


def site_bounds(
    task: Task, plan: Plan, model: MachineModel, start: Pose2D
) -> tuple[float, float, float, float]:
    pts = [np.asarray(plan.task.zone_polygon_map)]
    pts.append(
        np.array([[rp.pose.x, rp.pose.y] for rp in plan.route_points] + [[start.x, start.y]])
    )
    for sub in plan.subtasks:
        if sub.dump.points_map_m:
            pts.append(np.array([p[:2] for p in sub.dump.points_map_m]))
    xy = np.concatenate(pts)
    reach = model.r_max_m + SITE_MARGIN_M
    lo, hi = xy.min(axis=0) - reach, xy.max(axis=0) + reach
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


MAX_GRID_CELLS = 16_000_000  # one float64 height grid of 128 MB; the world keeps a few of them


def check_grid(
    task: Task, plan: Plan, model: MachineModel, options: SiteOptions, *, field: str
) -> None:
    """Refuse a terrain resolution whose grid over this task's site would not fit in memory."""
    start = start_pose(task, plan, options.approach_m)
    check_grid_bounds(site_bounds(task, plan, model, start), options.resolution_m, field=field)


def check_grid_bounds(
    bounds: tuple[float, float, float, float], resolution_m: float, *, field: str
) -> None:
    """Refuse a resolution whose grid over ``bounds`` (x0, y0, x1, y1) would not fit in memory."""
    x0, y0, x1, y1 = bounds
    res = resolution_m
    if not (math.isfinite(res) and res > 0):
        raise InputError(f"{res!r} m is not a resolution", field=field, valid="a number > 0")
    cells = max(2, round((x1 - x0) / res)) * max(2, round((y1 - y0) / res))
    if cells > MAX_GRID_CELLS:
        finest = math.sqrt((x1 - x0) * (y1 - y0) / MAX_GRID_CELLS)
        raise InputError(
            f"{res:g} m over this {x1 - x0:.0f} x {y1 - y0:.0f} m site is a grid of {cells:.3g} "
            f"cells ({cells * 8 / 2**30:.1f} GiB per height map), over the limit of "
            f"{MAX_GRID_CELLS:.3g}",
            field=field,
            valid=f"a resolution of at least {math.ceil(finest * 1000) / 1000:g} m",
        )


def build_world(
    task: Task,
    plan: Plan,
    model: MachineModel,
    options: SiteOptions | None = None,
    *,
    excavator_id: str = "exc1",
) -> World:
    """The world for a single-excavator run (``digsite run``)."""

    opts = options or SiteOptions()
    check_grid(task, plan, model, opts, field="resolution_m")
    start = start_pose(task, plan, opts.approach_m)
    ground = task_kind(task.kind).ground_height_m(task)
    terrain = site_terrain(site_bounds(task, plan, model, start), opts.resolution_m, ground)
    shape_task_terrain(terrain, task, plan)
    if opts.hard_layer_depth_m is not None:
        terrain.set_hard_layer(opts.hard_layer_depth_m)
    world = World(terrain, seed=opts.seed)
    place_excavator(world, excavator_id, model, start, task, ground)
    if is_truck_task(task):
        x0, y0 = terrain.origin_xy
        add_truck_pool(world, TruckSpec(), Pose2D(x0 + 10.0, y0 + 10.0, 0.0))
    return world


def site_terrain(
    bounds: tuple[float, float, float, float], resolution_m: float, ground_m: float
) -> Terrain:
    """Level ground over ``bounds`` (x0, y0, x1, y1) at ``ground_m``."""
    check_grid_bounds(bounds, resolution_m, field="resolution_m")
    x0, y0, x1, y1 = bounds
    return Terrain.flat(x0, y0, x1 - x0, y1 - y0, resolution_m, height_m=ground_m)


def shape_task_terrain(terrain: Terrain, task: Task, plan: Plan) -> None:
    """Put the task's material on the ground, as its kind says (a pile's box, ...)."""
    task_kind(task.kind).shape_terrain(terrain, task, plan)


def place_excavator(
    world: World, excavator_id: str, model: MachineModel, pose: Pose2D, task: Task, ground_m: float
) -> None:
    """The excavator at ``pose`` with the MPC base tracker, its bucket curled level
    ``ARM_CLEARANCE_M`` above the task's material (a tall pile would hold the carry pose)."""
    lift = max(task.top_height_m - ground_m, task.target_height_m - ground_m, 0.0)
    world.add_excavator(
        excavator_id,
        model,
        pose,
        tracker_factory=MPCTracker,
        joints_rad=ready_pose(model, lift + ARM_CLEARANCE_M),
    )


def truck_stand(task: Task, base: Pose2D, model: MachineModel) -> Pose2D:
    """Where a truck stands for an excavator at ``base``: the task's stand, else beside it on the
    side away from the zone, at the dump radius."""
    d = task.dump
    if d.truck_stand_base_m is not None:
        x, y = d.truck_stand_base_m
        return base.compose(x, y, math.radians(d.truck_heading_deg))
    side = 0.5 * (model.r_min_m + model.r_max_m)
    return base.compose(-1.0, -side, 0.0)


def is_truck_task(task: Task) -> bool:
    return task.dump.mode is DumpMode.TRUCK
