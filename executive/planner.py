"""The high-level task planner (paper section 3): a task becomes route points and sub-task regions.

The geometry convention (docs/planner-geometry.md) in short, with d = r_max - r_min - r_o:

* trench (backward movement, rectangles): route point i stands r_max + i*d from the trench
  beginning, facing it; its region spans r_min..r_max ahead; the last region's near end is
  r_max + (n-1)d - l. n = ceil(l/d).
* pile and each large-pile column (forward movement, sectors): route point i stands
  -r_min + i*d along the column (the first one r_min before the zone, so its inner arc touches
  the zone start); the sector covers the half annulus r_min..r_max ahead, clipped to the zone.
  n = ceil(l/d), plus the route points the far corners need when the column is wide.
* a single column of half-width h covers the zone only while h <= min(q/2, sqrt(r_max^2 - r_min^2))
  (the paper's q, and the first route point reaching the start corners); wider zones are split
  into columns joined by semicircular U-turns (or omega turns under the minimum turning radius).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from executive.plan import (
    BaseMove,
    PathSegment,
    Plan,
    RouteKind,
    RoutePoint,
    SegmentKind,
    Subtask,
    TaskSummary,
)
from executive.tasks import DumpMode, DumpSpec, Task, TaskKind
from skills.catalogue import MachineModel
from skills.geometry import (
    Pose2D,
    annulus_sector,
    as_points,
    clip_polygon,
    polygon_area,
    wrap_angle,
    wrap_angles,
)
from skills.kinematics import reach_interval
from skills.regions import LocalRegion, RegionShape

LIDAR_FOV_RAD = math.radians(98.4)  # Livox Mid-100 horizontal field of view
SECTOR_FOV_USE = 0.7  # fraction of the FOV one sector part may span
BETA_MARGIN_RAD = math.radians(1.0)  # slack on a pile sector's computed angle range
MIN_REGION_AREA_M2 = 0.05


@dataclass(frozen=True)
class ColumnLimits:
    """How wide one forward-moving column may be, and which limit binds."""

    q_m: float  # the paper's steady-state limit, 2 sqrt(r_max^2 - d^2)
    start_m: float  # first route point reaching the start corners, 2 sqrt(r_max^2 - r_min^2)

    @property
    def width_m(self) -> float:
        return min(self.q_m, self.start_m)


def column_limits(model: MachineModel) -> ColumnLimits:
    return ColumnLimits(model.q_m, 2.0 * math.sqrt(model.r_max_m**2 - model.r_min_m**2))


def route_points_needed(length_m: float, half_width_m: float, model: MachineModel) -> int:
    """Route points of one forward column: ceil(l/d), or more when the far corners need them."""
    d = model.d_m
    n = max(1, math.ceil(length_m / d - 1e-9))
    reach_at_edge = math.sqrt(max(model.r_max_m**2 - half_width_m**2, 0.0))
    n_far = math.ceil((length_m + model.r_min_m - reach_at_edge) / d - 1e-9) + 1
    return max(n, n_far)


def plan_task(task: Task, model: MachineModel) -> Plan:
    """Divide ``task`` into route points and sub-task regions for ``model``."""
    _check_workable(task, model)
    if task.kind is TaskKind.TRENCH:
        return _plan_trench(task, model)
    limits = column_limits(model)
    notes: list[str] = []
    kind = task.kind
    if kind is TaskKind.PILE and task.zone.width_m > limits.width_m + 1e-9:
        kind = TaskKind.LARGE_PILE
        notes.append(
            f"zone width {task.zone.width_m:g} m exceeds one column's {limits.width_m:.2f} m "
            f"(q = {limits.q_m:.2f} m, start-corner limit {limits.start_m:.2f} m): "
            "planned as large_pile"
        )
    return _plan_forward(task, model, kind, limits, notes)


# -- checks --------------------------------------------------------------------------------------


def _check_workable(task: Task, model: MachineModel) -> None:
    z = task.zone
    if task.kind is TaskKind.TRENCH:
        if z.width_m < model.bucket_width_m:
            raise task.error(
                "width_m",
                f"{z.width_m:g} m is narrower than the {model.display_name}'s "
                f"bucket ({model.bucket_width_m:g} m)",
                valid=f">= {model.bucket_width_m:g} m, or a machine with a narrower bucket",
            )
        if z.width_m / 2.0 >= model.r_min_m:
            raise task.error(
                "width_m",
                f"{z.width_m:g} m is too wide for a trench with this machine",
                valid=f"< {2 * model.r_min_m:g} m, or a pile task",
            )
        if task.depth_m > model.max_dig_depth_m:
            raise task.error(
                "depth_m",
                f"{task.depth_m:g} m is deeper than the "
                f"{model.display_name} digs ({model.max_dig_depth_m:g} m)",
                valid=f"<= {model.max_dig_depth_m:g} m",
            )
        lo, hi = reach_interval(model, -task.depth_m)
        far = math.hypot(model.r_max_m, z.width_m / 2.0)
        if lo > model.r_min_m or hi < far:
            raise task.error(
                "depth_m",
                f"at {task.depth_m:g} m deep the arm reaches "
                f"{lo:.2f}..{hi:.2f} m, not the band {model.r_min_m:g}..{far:.2f} m",
                valid="a shallower trench, or a machine with more reach",
            )
        return
    height = task.top_height_m - task.target_height_m
    lo, hi = reach_interval(model, height)
    if lo > model.r_min_m or hi < model.r_max_m:
        raise task.error(
            "material_top_m",
            f"material {height:g} m above the goal is out of the "
            f"arm's digging reach at the band {model.r_min_m:g}..{model.r_max_m:g} m",
            valid="a lower pile, or layers on a bigger machine",
        )


# -- trench --------------------------------------------------------------------------------------


def _plan_trench(task: Task, model: MachineModel) -> Plan:
    z, d = task.zone, model.d_m
    n = max(1, math.ceil(z.length_m / d - 1e-9))
    clip = z.polygon_map()
    rps: list[RoutePoint] = []
    prev: Pose2D | None = None
    for i in range(n):
        p = model.r_max_m + i * d
        pose = z.frame.compose(p, 0.0, math.pi)
        near = model.r_min_m if i < n - 1 else p - z.length_m
        region = LocalRegion.build(
            RegionShape.RECTANGLE, 0.0, z.width_m, near, model.r_max_m, pose, clip
        )
        sub = Subtask(f"rp{i}/s0", region, task.target_height_m, 1, _dump_for(task, pose), task.end)
        path = () if prev is None else (_line(prev, pose, reverse=True),)
        rps.append(RoutePoint(i, RouteKind.WORK, _move(model, pose, path, reverse=True), (sub,)))
        prev = pose
    summary = _summary(task, TaskKind.TRENCH, 1, 1)
    params = _params(model) | {"n_route_points": float(n)}
    return Plan(model.name, summary, tuple(rps), params, ())


# -- pile and large pile -------------------------------------------------------------------------


def _layers(task: Task) -> list[float]:
    if task.layer_thickness_m is None:
        return [task.target_height_m]
    t = task.layer_thickness_m
    k = max(1, math.ceil((task.top_height_m - task.target_height_m) / t - 1e-9))
    return [max(task.top_height_m - t * (j + 1), task.target_height_m) for j in range(k)]


def _sector_parts(task: Task, kind: TaskKind, model: MachineModel) -> list[tuple[float, float]]:
    """(alpha, beta) of the sector parts at one route point; a pile has one computed later."""
    if kind is TaskKind.PILE:
        return [(0.0, math.pi)]
    k = task.sectors_per_route_point or math.ceil(math.pi / (LIDAR_FOV_RAD * SECTOR_FOV_USE))
    overlap = min(model.r_o_m / model.r_min_m, math.pi / k)
    beta = math.pi / k + overlap
    return [(-math.pi / 2 + (j + 0.5) * math.pi / k, beta) for j in range(k)]


def _plan_forward(
    task: Task, model: MachineModel, kind: TaskKind, limits: ColumnLimits, notes: list[str]
) -> Plan:
    z = task.zone
    ro = model.r_o_m
    if kind is TaskKind.PILE:
        m, half_extra = 1, 0.0
    else:
        usable = limits.width_m
        m_min = max(1, math.ceil(z.width_m / usable - 1e-9))
        if task.columns is not None and task.columns < m_min:
            raise task.error(
                "columns",
                f"{task.columns} column(s) of {z.width_m / task.columns:.2f} m "
                f"are wider than this machine covers from one line "
                f"({usable:.2f} m)",
                valid=f">= {m_min}",
            )
        m, half_extra = task.columns or m_min, ro / 2.0
    s = z.width_m / m
    layers = _layers(task)
    parts = _sector_parts(task, kind, model)
    rps: list[RoutePoint] = []
    prev: Pose2D | None = None
    counts = []
    for j in range(m):
        cache: dict[tuple[float, float, float], np.ndarray] = {}
        v_c = -z.width_m / 2.0 + (j + 0.5) * s
        forward = j % 2 == 0
        frame = (
            z.frame.compose(0.0, v_c, 0.0) if forward else z.frame.compose(z.length_m, v_c, math.pi)
        )
        v0 = max(-z.width_m / 2.0, v_c - s / 2.0 - half_extra)
        v1 = min(z.width_m / 2.0, v_c + s / 2.0 + half_extra)
        clip = z.strip_map(0.0, z.length_m, v0, v1)
        # each column's own route points cover its core strip; the clip's extra r_o/2 on the
        # inner sides only adds overlap with the neighbour column
        n = route_points_needed(z.length_m, s / 2.0, model)
        counts.append(n)
        if prev is not None:  # U-turn from the previous column's transit point
            first = frame.compose(-model.r_min_m, 0.0)
            path = _u_turn(prev, first, model.min_turning_radius_soft_m)
            prev = None
            pending_path: tuple[PathSegment, ...] = path
        else:
            pending_path = ()
        for i in range(n):
            pose = frame.compose(-model.r_min_m + i * model.d_m, 0.0)
            subs = _column_subtasks(
                task, model, kind, pose, clip, parts, layers, len(rps), n, i, s / 2.0, cache
            )
            path = pending_path if i == 0 else (_line(rps[-1].pose, pose),)
            pending_path = ()
            rps.append(RoutePoint(len(rps), RouteKind.WORK, _move(model, pose, path), tuple(subs)))
        if j < m - 1:
            transit = frame.compose(z.length_m + model.r_min_m, 0.0)
            rps.append(
                RoutePoint(
                    len(rps),
                    RouteKind.TRANSIT,
                    _move(model, transit, (_line(rps[-1].pose, transit),)),
                )
            )
            prev = transit
    summary = _summary(task, kind, m, len(layers))
    params = (
        _params(model)
        | {
            "column_width_max_m": limits.width_m,
            "start_limit_m": limits.start_m,
            "columns": float(m),
            "column_width_m": s,
            "sectors_per_route_point": float(len(parts)),
            "layers": float(len(layers)),
            "n_per_column_ceil_l_over_d": float(max(1, math.ceil(z.length_m / model.d_m - 1e-9))),
        }
        | {f"n_route_points_column_{c}": float(n) for c, n in enumerate(counts)}
    )
    for c, n in enumerate(counts):
        n_paper = max(1, math.ceil(z.length_m / model.d_m - 1e-9))
        if n > n_paper:
            notes.append(
                f"column {c}: {n} route points instead of ceil(l/d) = {n_paper}, so the "
                f"last region reaches the far corners"
            )
    return Plan(model.name, summary, tuple(rps), params, tuple(notes))


def _column_subtasks(
    task: Task,
    model: MachineModel,
    kind: TaskKind,
    pose: Pose2D,
    clip: np.ndarray,
    parts: list[tuple[float, float]],
    layers: list[float],
    rp_index: int,
    n: int,
    i: int,
    core_half_m: float,
    cache: dict[tuple[float, float, float], np.ndarray],
) -> list[Subtask]:
    r_max = model.r_max_m
    clip_local = pose.to_local(np.asarray(clip))
    if i == n - 1:  # the last region need not reach beyond the zone's farthest corner
        r_max = min(r_max, float(np.hypot(clip_local[:, 0], clip_local[:, 1]).max()))
        r_max = max(r_max, model.r_min_m + model.r_o_m)
    candidates = []
    for alpha, beta in parts:
        if not _part_in_core(alpha, beta, model, core_half_m, cache):
            continue  # the part only reaches the overlap margin the next column covers
        outline = _clipped_outline(alpha, beta, model.r_min_m, r_max, clip_local, cache)
        candidates.append((abs(polygon_area(outline)), alpha, beta, outline))
    # drop slivers, but a work route point always keeps its largest part: with n = ceil(l/d)
    # the last region can be thin (paper: remote end r_min + l - (n-1)d)
    kept = [c for c in candidates if c[0] >= MIN_REGION_AREA_M2]
    if not kept and candidates:
        kept = [max(candidates, key=lambda c: c[0])]
    regions = []
    for _, alpha, beta, outline in kept:
        if kind is TaskKind.PILE and len(outline):  # shrink to the angles it really spans
            bearing = np.abs(wrap_angles(np.arctan2(outline[:, 1], outline[:, 0])))
            alpha, beta = 0.0, min(math.pi, 2.0 * float(bearing.max()) + 2.0 * BETA_MARGIN_RAD)
            outline = _clipped_outline(alpha, beta, model.r_min_m, r_max, clip_local, {})
        regions.append(
            LocalRegion.from_local_outline(
                RegionShape.SECTOR, alpha, beta, model.r_min_m, r_max, pose, clip, outline
            )
        )
    subs: list[Subtask] = []
    dump = _dump_for(task, pose)  # one route point: one dump
    for layer, height in enumerate(layers, start=1):
        for region in regions:
            sid = f"rp{rp_index}/s{len(subs)}"
            subs.append(Subtask(sid, region, height, layer, dump, task.end))
    return subs


def _part_in_core(
    alpha: float,
    beta: float,
    model: MachineModel,
    core_half_m: float,
    cache: dict[tuple[float, float, float], np.ndarray],
) -> bool:
    """Whether a sector part reaches the column's own strip |y| <= core_half_m (not the margin)."""
    key = (alpha, beta, -core_half_m)
    if key not in cache:
        r = model.r_max_m
        band = np.array(
            [
                [-2 * r, -core_half_m],
                [2 * r, -core_half_m],
                [2 * r, core_half_m],
                [-2 * r, core_half_m],
            ]
        )
        cache[key] = clip_polygon(annulus_sector(model.r_min_m, r, alpha, beta), band)
    return abs(polygon_area(cache[key])) >= MIN_REGION_AREA_M2


def _clipped_outline(
    alpha: float,
    beta: float,
    r_min: float,
    r_max: float,
    clip_local: np.ndarray,
    cache: dict[tuple[float, float, float], np.ndarray],
) -> np.ndarray:
    """The sector's outline clipped to the column, in the route point's frame.

    Route points of one column share the lateral clip in their own frames, so the laterally
    clipped outline is computed once per (alpha, beta, r_max); only route points whose sector
    crosses the column's start or end edge clip again.
    """
    ys = clip_local[:, 1]
    key = (alpha, beta, r_max)
    if key not in cache:
        band = np.array(
            [
                [-2 * r_max, ys.min()],
                [2 * r_max, ys.min()],
                [2 * r_max, ys.max()],
                [-2 * r_max, ys.max()],
            ]
        )
        cache[key] = clip_polygon(annulus_sector(r_min, r_max, alpha, beta), band)
    outline = cache[key]
    xs = clip_local[:, 0]
    if len(outline) and (outline[:, 0].min() < xs.min() or outline[:, 0].max() > xs.max()):
        outline = clip_polygon(outline, clip_local)
    return outline


# -- moves ---------------------------------------------------------------------------------------


def _move(
    model: MachineModel, target: Pose2D, path: tuple[PathSegment, ...], reverse: bool = False
) -> BaseMove:
    return BaseMove(
        target,
        path,
        reverse_allowed=reverse or not path,
        speed_limit_m_s=round(0.5 * model.travel_speed_m_s, 6),
        min_turning_radius_m=model.min_turning_radius_soft_m,
    )


def _line(a: Pose2D, b: Pose2D, reverse: bool = False) -> PathSegment:
    return PathSegment(SegmentKind.LINE, a, b, reverse=reverse)


def _arc(start: Pose2D, centre: tuple[float, float], radius: float, sweep: float) -> PathSegment:
    cx, cy = centre
    a0 = math.atan2(start.y - cy, start.x - cx)
    end = Pose2D(
        cx + radius * math.cos(a0 + sweep),
        cy + radius * math.sin(a0 + sweep),
        wrap_angle(start.heading_rad + sweep),
    )
    return PathSegment(SegmentKind.ARC, start, end, centre=centre, radius_m=radius, sweep_rad=sweep)


def _u_turn(a: Pose2D, b: Pose2D, r_min_turn: float) -> tuple[PathSegment, ...]:
    """A semicircle from ``a`` to ``b`` (parallel, opposite headings), or an omega turn when the
    semicircle would be tighter than the soft-ground minimum turning radius."""
    local = a.to_local(np.array([[b.x, b.y]]))[0]
    s = float(local[1])  # lateral offset, + means b is to the left
    side = 1.0 if s > 0 else -1.0
    s = abs(s)
    if s / 2.0 >= r_min_turn - 1e-9:
        centre = a.point_to_map(0.0, side * s / 2.0)
        return (_arc(a, centre, s / 2.0, side * math.pi),)
    r = r_min_turn
    x2 = math.sqrt(4 * r * r - (s / 2.0 + r) ** 2)
    theta = math.pi / 2 - math.atan2((s / 2.0 + r) / 2.0, x2 / 2.0)
    c1 = a.point_to_map(0.0, -side * r)
    first = _arc(a, c1, r, -side * theta)
    c2 = a.point_to_map(x2, side * s / 2.0)
    second = _arc(first.end, c2, r, side * (math.pi + 2 * theta))
    c3 = a.point_to_map(0.0, side * (s + r))
    third = _arc(second.end, c3, r, -side * theta)
    return first, second, third


# -- summaries -----------------------------------------------------------------------------------


def _dump_for(task: Task, pose: Pose2D) -> DumpSpec:
    """Floating dump points: each sub-task gets the plan's point (or the point of the plan's
    spoil line) nearest its route point."""
    d = task.dump
    if d.mode is not DumpMode.FLOATING:
        return d
    if d.line_map_m:
        best = _nearest_on_polyline(d.line_map_m, pose)
    elif len(d.points_map_m) > 1:
        best = min(d.points_map_m, key=lambda p: math.hypot(p[0] - pose.x, p[1] - pose.y))
    else:
        return d
    return DumpSpec(d.mode, points_map_m=(best,), wait_timeout_s=d.wait_timeout_s)


def _nearest_on_polyline(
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


def _summary(task: Task, kind: TaskKind, columns: int, layers: int) -> TaskSummary:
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


def _params(model: MachineModel) -> dict[str, float]:
    return {
        "r_min_m": model.r_min_m,
        "r_max_m": model.r_max_m,
        "r_o_m": model.r_o_m,
        "d_m": model.d_m,
        "q_m": model.q_m,
        "min_turning_radius_m": model.min_turning_radius_soft_m,
    }
