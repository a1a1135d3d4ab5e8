"""The high-level task planner (paper section 3): a task becomes route points and sub-task regions.

``plan_task`` hands the task to its registered kind (``executive.kinds``); the kinds build their
plans from the pieces here, which every kind shares: base moves between route points (lines,
arcs, U-turns), the dump each sub-task uses, the plan's summary and parameters.
docs/planner-geometry.md gives each built-in kind's division.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from base.errors import PlanningError
from base.geometry import Pose2D, as_points, wrap_angle
from base.plan import BaseMove, PathSegment, Plan, SegmentKind, TaskSummary
from base.tasks import DumpMode, DumpSpec, Task, TaskKind
from executive.kinds.spec import task_kind
from skills.machine_model import MachineModel
from skills.machine_port import BasePose
from skills.mrsp import dump_target


def plan_task(task: Task, model: MachineModel) -> Plan:
    """Divide ``task`` into route points and sub-task regions for ``model``."""
    spec = task_kind(task.kind, file=task.source_file or None)
    check_fixed_dump(task, model)
    return spec.plan(task, model)


def check_fixed_dump(task: Task, model: MachineModel) -> None:
    """A fixed dump point the arm cannot reach fails every cycle: refuse it at plan time."""
    if task.dump.mode is not DumpMode.FIXED or task.dump.point_base_m is None:
        return
    try:
        dump_target(task.dump, BasePose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), model)
    except PlanningError as exc:
        x, y, z = task.dump.point_base_m
        raise task.error(
            "dump.point_base_m",
            f"[{x:g}, {y:g}, {z:g}] m is out of the {model.display_name}'s dumping reach ({exc})",
            valid=f"a point the arm reaches, {model.r_min_m:g} to {model.r_max_m:g} m "
            "from the swing axis is safe",
        ) from None


# -- moves ---------------------------------------------------------------------------------------


def route_move(
    model: MachineModel, target: Pose2D, path: tuple[PathSegment, ...], reverse: bool = False
) -> BaseMove:
    return BaseMove(
        target,
        path,
        reverse_allowed=reverse or not path,
        speed_limit_m_s=round(0.5 * model.travel_speed_m_s, 6),
        min_turning_radius_m=model.min_turning_radius_soft_m,
    )


def line_segment(a: Pose2D, b: Pose2D, reverse: bool = False) -> PathSegment:
    return PathSegment(SegmentKind.LINE, a, b, reverse=reverse)


def arc_segment(
    start: Pose2D, centre: tuple[float, float], radius: float, sweep: float
) -> PathSegment:
    cx, cy = centre
    a0 = math.atan2(start.y - cy, start.x - cx)
    end = Pose2D(
        cx + radius * math.cos(a0 + sweep),
        cy + radius * math.sin(a0 + sweep),
        wrap_angle(start.heading_rad + sweep),
    )
    return PathSegment(SegmentKind.ARC, start, end, centre=centre, radius_m=radius, sweep_rad=sweep)


def u_turn(a: Pose2D, b: Pose2D, r_min_turn: float) -> tuple[PathSegment, ...]:
    """A semicircle from ``a`` to ``b`` (parallel, opposite headings), or an omega turn when the
    semicircle would be tighter than the soft-ground minimum turning radius."""
    local = a.to_local(np.array([[b.x, b.y]]))[0]
    s = float(local[1])  # lateral offset, + means b is to the left
    side = 1.0 if s > 0 else -1.0
    s = abs(s)
    if s / 2.0 >= r_min_turn - 1e-9:
        centre = a.point_to_map(0.0, side * s / 2.0)
        return (arc_segment(a, centre, s / 2.0, side * math.pi),)
    r = r_min_turn
    x2 = math.sqrt(4 * r * r - (s / 2.0 + r) ** 2)
    theta = math.pi / 2 - math.atan2((s / 2.0 + r) / 2.0, x2 / 2.0)
    c1 = a.point_to_map(0.0, -side * r)
    first = arc_segment(a, c1, r, -side * theta)
    c2 = a.point_to_map(x2, side * s / 2.0)
    second = arc_segment(first.end, c2, r, side * (math.pi + 2 * theta))
    c3 = a.point_to_map(0.0, side * (s + r))
    third = arc_segment(second.end, c3, r, -side * theta)
    return first, second, third


# -- dumps and summaries -------------------------------------------------------------------------


def dump_for(task: Task, pose: Pose2D) -> DumpSpec:
    """Floating dump points: each sub-task gets the plan's point (or the point of the plan's
    spoil line) nearest its route point."""
    d = task.dump
    if d.mode is not DumpMode.FLOATING:
        return d
    if d.line_map_m:
        best = nearest_on_polyline(d.line_map_m, pose)
    elif len(d.points_map_m) > 1:
        best = min(d.points_map_m, key=lambda p: math.hypot(p[0] - pose.x, p[1] - pose.y))
    else:
        return d
    return DumpSpec(d.mode, points_map_m=(best,), wait_timeout_s=d.wait_timeout_s)


def nearest_on_polyline(
    line: tuple[tuple[float, float, float], ...], pose: Pose2D
) -> tuple[float, float, float]:
    """The point of the spoil line nearest the route point (its height interpolated)."""
    best, best_d = line[0], math.inf
    for a, b in itertools.pairwise(line):
        dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        seg2 = dx * dx + dy * dy
        t = 0.0 if seg2 == 0 else ((pose.x - a[0]) * dx + (pose.y - a[1]) * dy) / seg2
        t = max(0.0, min(1.0, t))
        p = (a[0] + t * dx, a[1] + t * dy, a[2] + t * dz)
        dist = math.hypot(p[0] - pose.x, p[1] - pose.y)
        if dist < best_d:
            best, best_d = p, dist
    return best


def task_summary(task: Task, kind: TaskKind, columns: int, layers: int) -> TaskSummary:
    """The plan's record of its task; ``kind`` is what was planned (a pile may become a
    large pile), ``task.kind`` what was asked for."""
    z = task.zone
    return TaskSummary(
        kind,
        task.name,
        task.kind,
        as_points(z.polygon_map()),
        z.length_m,
        z.width_m,
        task.top_height_m,
        task.target_height_m,
        columns,
        layers,
    )


def plan_params(model: MachineModel) -> dict[str, float]:
    return {
        "r_min_m": model.r_min_m,
        "r_max_m": model.r_max_m,
        "r_o_m": model.r_o_m,
        "d_m": model.d_m,
        "q_m": model.q_m,
        "min_turning_radius_m": model.min_turning_radius_soft_m,
    }
