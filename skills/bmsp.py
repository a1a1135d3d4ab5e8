"""The base-move sub-task planner (BMSP, paper section 4.2).

Input: the current base pose, the target route point (x, y, heading) with its walking
constraints from the high-level planner (reverse allowed, speed limit, minimum turning radius,
nominal path), and an occupancy grid made from the LiDAR point cloud. Output: a ``BasePath`` of
waypoints between the current and the target pose, each flagged forward or reverse, carrying the
speed limit and the goal tolerances as constraints for the base-move primitive (the MPC).

The move is duck-typed (``target``, ``reverse_allowed``, ``speed_limit_m_s``,
``min_turning_radius_m``, ``path``), so skills need not import the executive; a bare
``Pose2D`` target takes its constraints from the keyword arguments.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.errors import InputError, RegistryError
from base.geometry import Pose2D, wrap_angle
from base.registry import Registry
from skills.catalogue import MachineModel
from skills.curves import motion_reverse
from skills.hybrid_astar import PlannedPath, hybrid_astar
from skills.machine_port import BasePath
from skills.occupancy import OccupancyGrid, OccupancyStats, occupancy_from_points
from skills.ompl_planner import ompl_plan

# A registered base-move planner: ``planner(start, target, grid, *, turning_radius_m,
# reverse_allowed, **options) -> PlannedPath`` (its own options as keywords), raising
# ``PlanningError`` with its reason when it finds no path. ``hybrid_astar`` and ``ompl_plan`` are.
BaseMovePlanner = Callable[..., PlannedPath]


def _check_planner(name: str, planner: BaseMovePlanner) -> None:
    if not callable(planner):
        raise RegistryError(f"base-move planner '{name}' is not callable")


BASE_MOVE_PLANNERS: Registry[BaseMovePlanner] = Registry(
    "base-move planner", "digsite.base_move_planners", check=_check_planner
)
BASE_MOVE_PLANNERS.register("hybrid_astar", hybrid_astar)
BASE_MOVE_PLANNERS.register("ompl", ompl_plan)


def register_base_move_planner(
    name: str, planner: BaseMovePlanner, *, replace: bool = False
) -> BaseMovePlanner:
    """Add a base-move planner that ``backend=name`` (a tree's ``BaseMove backend``) selects."""
    return BASE_MOVE_PLANNERS.register(name, planner, replace=replace)


@dataclass(frozen=True)
class MoveConstraints:
    """What the BMSP must respect on one base move."""

    target: Pose2D
    reverse_allowed: bool
    speed_limit_m_s: float
    turning_radius_m: float
    nominal: tuple[Any, ...] = ()  # PathSegment-like: .sample(step_m) -> [Pose2D], .reverse


@dataclass(frozen=True, eq=False)
class BaseMovePlan:
    """The BMSP's answer with how it was obtained."""

    path: BasePath
    source: str  # "nominal", "hybrid_astar", "ompl:bitstar", "in place"
    planned: PlannedPath | None = None
    grid: OccupancyGrid | None = None
    grid_stats: OccupancyStats | None = None


def constraints_for(
    move: Any,
    model: MachineModel,
    *,
    reverse_allowed: bool | None = None,
    speed_limit_m_s: float | None = None,
    min_turning_radius_m: float | None = None,
) -> MoveConstraints:
    """Read a ``BaseMove``-like move (or a bare ``Pose2D`` target) into ``MoveConstraints``.

    The turning radius is never below the machine's soft-ground minimum, and the speed never
    above its travel speed; keyword arguments override what the move says.
    """
    if isinstance(move, Pose2D):
        target, nominal = move, ()
        rev = True if reverse_allowed is None else reverse_allowed
        speed = 0.5 if speed_limit_m_s is None else speed_limit_m_s
        radius = min_turning_radius_m or 0.0
    elif hasattr(move, "target"):
        target, nominal = move.target, tuple(getattr(move, "path", ()) or ())
        rev = bool(move.reverse_allowed) if reverse_allowed is None else reverse_allowed
        speed = float(move.speed_limit_m_s) if speed_limit_m_s is None else speed_limit_m_s
        radius = float(
            move.min_turning_radius_m if min_turning_radius_m is None else min_turning_radius_m
        )
    else:
        raise InputError(
            f"cannot read a base move from {type(move).__name__}",
            field="move",
            valid="a BaseMove (target, constraints) or a Pose2D target",
        )
    if not speed > 0.0:
        raise InputError(f"speed limit {speed} m/s", field="speed_limit_m_s", valid="> 0")
    return MoveConstraints(
        target,
        rev,
        min(speed, model.travel_speed_m_s),
        max(radius, model.min_turning_radius_soft_m),
        nominal,
    )


def plan_base_move(
    start: Pose2D,
    move: Any,
    grid: OccupancyGrid,
    model: MachineModel,
    *,
    backend: str = "hybrid_astar",
    **options: Any,
) -> BasePath:
    """Waypoints from ``start`` to the move's target; see ``plan_base_move_detailed``."""
    return plan_base_move_detailed(start, move, grid, model, backend=backend, **options).path


def plan_base_move_detailed(
    start: Pose2D,
    move: Any,
    grid: OccupancyGrid,
    model: MachineModel,
    *,
    backend: str = "hybrid_astar",
    reverse_allowed: bool | None = None,
    speed_limit_m_s: float | None = None,
    min_turning_radius_m: float | None = None,
    goal_tolerance_m: float = 0.2,
    goal_tolerance_rad: float = math.radians(3.0),
    use_nominal: bool = True,
    waypoint_spacing_m: float = 0.25,
    planner_options: dict[str, Any] | None = None,
) -> BaseMovePlan:
    """Plan one base move: the nominal path if it is clear, else the chosen backend.

    ``backend`` names a registered planner (``BASE_MOVE_PLANNERS``): ``"hybrid_astar"``,
    ``"ompl"`` (BIT* unless ``planner_options`` names ``planner="rrtstar"``) or a plugin's.
    Raises ``PlanningError`` with the planner's reason when no path exists, ``InputError`` for
    an unknown backend or bad constraints.
    """
    planner = BASE_MOVE_PLANNERS.get(backend, field="backend")
    c = constraints_for(
        move,
        model,
        reverse_allowed=reverse_allowed,
        speed_limit_m_s=speed_limit_m_s,
        min_turning_radius_m=min_turning_radius_m,
    )
    if grid.footprint is None:
        grid = grid.with_footprint(model.footprint_m)

    def as_path(poses: NDArray[np.float64], reverse: NDArray[np.bool_], label: str) -> BasePath:
        p, r = thin_waypoints(poses, reverse, waypoint_spacing_m)
        return BasePath(p, r, c.speed_limit_m_s, goal_tolerance_m, goal_tolerance_rad, label)

    if _within(start, c.target, goal_tolerance_m, goal_tolerance_rad):
        poses = np.array(
            [[start.x, start.y, start.heading_rad], [c.target.x, c.target.y, c.target.heading_rad]]
        )
        return BaseMovePlan(
            as_path(poses, np.zeros(2, dtype=bool), "in place"), "in place", grid=grid
        )
    if use_nominal and c.nominal:
        nominal = _nominal_poses(c, start, grid)
        if nominal is not None:
            return BaseMovePlan(as_path(*nominal, "nominal"), "nominal", grid=grid)
    planned = planner(
        start,
        c.target,
        grid,
        turning_radius_m=c.turning_radius_m,
        reverse_allowed=c.reverse_allowed,
        **dict(planner_options or {}),
    )
    label = f"{planned.planner}: {planned.length_m:.1f} m, {planned.cusps} cusps"
    source = backend if planned.planner == backend else f"{backend}:{planned.planner}"
    return BaseMovePlan(as_path(planned.poses, planned.reverse, label), source, planned, grid)


def plan_base_move_from_cloud(
    start: Pose2D,
    move: Any,
    points_map: ArrayLike,
    model: MachineModel,
    *,
    resolution_m: float = 0.25,
    margin_m: float = 15.0,
    ground_z: float | None = None,
    max_step_m: float = 0.5,
    max_slope_deg: float = 20.0,
    **options: Any,
) -> BaseMovePlan:
    """Build the occupancy grid around start and target from the LiDAR points, then plan.

    The grid spans the start, the target and the nominal path with ``margin_m`` around them.
    NaN/inf points are dropped and counted in ``grid_stats.dropped_invalid``.
    """
    c = constraints_for(move, model)
    origin, size = grid_extent(start, c, margin_m)
    grid, stats = occupancy_from_points(
        points_map,
        origin_xy=origin,
        size_m=size,
        resolution_m=resolution_m,
        ground_z=ground_z,
        max_step_m=max_step_m,
        max_slope_deg=max_slope_deg,
        footprint=model.footprint_m,
    )
    plan = plan_base_move_detailed(start, move, grid, model, **options)
    return BaseMovePlan(plan.path, plan.source, plan.planned, grid, stats)


def grid_extent(
    start: Pose2D, c: MoveConstraints, margin_m: float
) -> tuple[tuple[float, float], tuple[float, float]]:
    """(origin, size) of a grid holding start, target and nominal path with a margin."""
    pts = [(start.x, start.y), (c.target.x, c.target.y)]
    for seg in c.nominal:
        pts.extend((p.x, p.y) for p in seg.sample(1.0))
    xy = np.asarray(pts)
    lo = xy.min(axis=0) - margin_m
    hi = xy.max(axis=0) + margin_m
    return (float(lo[0]), float(lo[1])), (float(hi[0] - lo[0]), float(hi[1] - lo[1]))


def thin_waypoints(
    poses: NDArray[np.float64], reverse: NDArray[np.bool_], spacing_m: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Keep a pose about every ``spacing_m``, always the first, the last and each cusp."""
    p = np.asarray(poses, dtype=float)
    r = np.asarray(reverse, dtype=bool)
    if len(p) <= 2:
        return p, r
    keep = np.zeros(len(p), dtype=bool)
    keep[[0, -1]] = True
    keep[:-1] |= r[:-1] != r[1:]
    travelled = 0.0
    step = np.hypot(*np.diff(p[:, :2], axis=0).T)
    for i in range(1, len(p)):
        travelled += step[i - 1]
        if keep[i] or travelled >= spacing_m - 1e-9:
            keep[i] = True
            travelled = 0.0
    return p[keep], r[keep]


def _within(a: Pose2D, b: Pose2D, tol_m: float, tol_rad: float) -> bool:
    return a.distance(b) <= tol_m and abs(wrap_angle(a.heading_rad - b.heading_rad)) <= tol_rad


def _nominal_poses(
    c: MoveConstraints, start: Pose2D, grid: OccupancyGrid
) -> tuple[NDArray[np.float64], NDArray[np.bool_]] | None:
    """The high-level planner's nominal path when it starts at ``start``, ends at the target,
    keeps the turning radius and is collision-free; else None (the BMSP then plans)."""
    step = grid.check_step_m
    parts: list[NDArray[np.float64]] = []
    flags: list[NDArray[np.bool_]] = []
    for seg in c.nominal:
        poses = np.array([(p.x, p.y, p.heading_rad) for p in seg.sample(step)])
        parts.append(poses if not parts else poses[1:])
        flags.append(np.full(len(parts[-1]), bool(getattr(seg, "reverse", False))))
    poses = np.concatenate(parts)
    reverse = np.concatenate(flags)
    first, last = Pose2D(*poses[0]), Pose2D(*poses[-1])
    if not (
        _within(first, start, 0.3, math.radians(5.0))
        and _within(last, c.target, 0.05, math.radians(1.0))
    ):
        return None
    if reverse.any() and not c.reverse_allowed:
        return None
    if max_curvature(poses) > 1.0 / c.turning_radius_m * 1.01:
        return None
    if not grid.footprint_free(poses).all():
        return None
    reverse = motion_reverse(poses) if len(poses) > 1 else reverse
    return poses, reverse


def max_curvature(poses: ArrayLike) -> float:
    """Largest |heading change| / distance between consecutive poses (1/m)."""
    p = np.asarray(poses, dtype=float)
    if len(p) < 2:
        return 0.0
    ds = np.hypot(*np.diff(p[:, :2], axis=0).T)
    dh = np.abs(np.angle(np.exp(1j * np.diff(p[:, 2]))))
    moving = ds > 1e-6
    if (~moving & (dh > 1e-6)).any():
        return math.inf  # a turn on the spot
    return float((dh[moving] / ds[moving]).max()) if moving.any() else 0.0
