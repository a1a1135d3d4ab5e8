"""The pile and large-pile tasks (paper sections 3.3 and 3.4, forward movement, sectors).

Each column's route point i stands -r_min + i*d along the column (the first one r_min before
the zone, so its inner arc touches the zone start); the sector covers the half annulus
r_min..r_max ahead, clipped to the zone. n = ceil(l/d), plus the route points the far corners
need when the column is wide. A single column of half-width h covers the zone only while
h <= min(q/2, sqrt(r_max^2 - r_min^2)) (the paper's q, and the first route point reaching the
start corners); wider zones are split into columns joined by semicircular U-turns (or omega
turns under the minimum turning radius). A ``pile`` too wide for one column is planned as a
``large_pile``. The simulated site is level ground at the goal height with the material as a
box on the zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.geometry import Pose2D, annulus_sector, clip_polygon, polygon_area, wrap_angles
from base.plan import PathSegment, Plan, RouteKind, RoutePoint, Subtask
from base.regions import LocalRegion, RegionShape
from base.tasks import KindFields, Task, TaskKind, read_area_zone
from base.validation import Fields
from executive.kinds.spec import TaskKindSpec, register_task_kind
from executive.planner import (
    dump_for,
    line_segment,
    plan_params,
    route_move,
    task_summary,
    u_turn,
)
from sim.terrain import Terrain
from skills.kinematics import reach_interval
from skills.machine_model import MachineModel

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PILE, LARGE_PILE = "pile", "large_pile"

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


def read_pile(f: Fields) -> KindFields:
    return _read_forward(f, columns_allowed=False)


def read_large_pile(f: Fields) -> KindFields:
    return _read_forward(f, columns_allowed=True)


def _read_forward(f: Fields, *, columns_allowed: bool) -> KindFields:
    zone, top, goal = read_area_zone(f)
    layer = f.number("layer_thickness_m", None, positive=True, hi=10.0, unit="m")
    sectors = f.integer("sectors_per_route_point", None, lo=1, hi=36)
    columns = f.integer("columns", None, lo=1, hi=100)
    if columns is not None and not columns_allowed:
        raise f.fail(
            "columns",
            "applies only to large_pile tasks (a pile is one column)",
            valid="remove it, or use kind: large_pile",
        )
    return KindFields(zone, top, goal, layer, sectors, columns)


def check_pile(task: Task, model: MachineModel) -> None:
    """Whether the arm reaches the material's height over the digging band."""
    height = task.top_height_m - task.target_height_m
    lo, hi = reach_interval(model, height)
    if lo > model.r_min_m or hi < model.r_max_m:
        raise task.error(
            "material_top_m",
            f"material {height:g} m above the goal is out of the "
            f"arm's digging reach at the band {model.r_min_m:g}..{model.r_max_m:g} m",
            valid="a lower pile, or layers on a bigger machine",
        )


def plan_pile(task: Task, model: MachineModel) -> Plan:
    """One column if the zone is narrow enough, else a large pile (with a note saying why)."""
    check_pile(task, model)
    limits = column_limits(model)
    notes: list[str] = []
    kind: TaskKind = task.kind
    if kind == PILE and task.zone.width_m > limits.width_m + 1e-9:
        kind = LARGE_PILE
        notes.append(
            f"zone width {task.zone.width_m:g} m exceeds one column's {limits.width_m:.2f} m "
            f"(q = {limits.q_m:.2f} m, start-corner limit {limits.start_m:.2f} m): "
            "planned as large_pile"
        )
    return _plan_forward(task, model, kind, limits, notes)


def _layers(task: Task) -> list[float]:
    if task.layer_thickness_m is None:
        return [task.target_height_m]
    t = task.layer_thickness_m
    k = max(1, math.ceil((task.top_height_m - task.target_height_m) / t - 1e-9))
    return [max(task.top_height_m - t * (j + 1), task.target_height_m) for j in range(k)]


def _sector_parts(task: Task, kind: TaskKind, model: MachineModel) -> list[tuple[float, float]]:
    """(alpha, beta) of the sector parts at one route point; a pile has one computed later."""
    if kind == PILE:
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
    if kind == PILE:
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
            path = u_turn(prev, first, model.min_turning_radius_soft_m)
            prev = None
            pending_path: tuple[PathSegment, ...] = path
        else:
            pending_path = ()
        for i in range(n):
            pose = frame.compose(-model.r_min_m + i * model.d_m, 0.0)
            subs = _column_subtasks(
                task, model, kind, pose, clip, parts, layers, len(rps), n, i, s / 2.0, cache
            )
            path = pending_path if i == 0 else (line_segment(rps[-1].pose, pose),)
            pending_path = ()
            rps.append(
                RoutePoint(len(rps), RouteKind.WORK, route_move(model, pose, path), tuple(subs))
            )
        if j < m - 1:
            transit = frame.compose(z.length_m + model.r_min_m, 0.0)
            rps.append(
                RoutePoint(
                    len(rps),
                    RouteKind.TRANSIT,
                    route_move(model, transit, (line_segment(rps[-1].pose, transit),)),
                )
            )
            prev = transit
    summary = task_summary(task, kind, m, len(layers))
    params = (
        plan_params(model)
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
        if kind == PILE and len(outline):  # shrink to the angles it really spans
            bearing = np.abs(wrap_angles(np.arctan2(outline[:, 1], outline[:, 0])))
            alpha, beta = 0.0, min(math.pi, 2.0 * float(bearing.max()) + 2.0 * BETA_MARGIN_RAD)
            outline = _clipped_outline(alpha, beta, model.r_min_m, r_max, clip_local, {})
        regions.append(
            LocalRegion.from_local_outline(
                RegionShape.SECTOR, alpha, beta, model.r_min_m, r_max, pose, clip, outline
            )
        )
    subs: list[Subtask] = []
    dump = dump_for(task, pose)  # one route point: one dump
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


def add_material_box(terrain: Terrain, task: Task, plan: Plan) -> None:
    """The pile's material: a box of the task's height on its zone."""
    terrain.add_pile(
        np.asarray(plan.task.zone_polygon_map), task.top_height_m - task.target_height_m
    )


def _forward_spec(name: str, summary: str, read: object, example: str, tree: str) -> TaskKindSpec:
    return TaskKindSpec(
        name=name,
        summary=summary,
        read=read,  # type: ignore[arg-type]
        plan=plan_pile,
        ground_height_m=lambda task: task.target_height_m,
        shape_terrain=add_material_box,
        default_tree=tree,
        example=EXAMPLES / example,
    )


register_task_kind(
    _forward_spec(
        PILE,
        "remove a pile down to a goal height, moving forwards along it (a wide one in columns)",
        read_pile,
        "paper_pile.yaml",
        "pile.xml",
    )
)
register_task_kind(
    _forward_spec(
        LARGE_PILE,
        "remove a large pile in columns joined by U-turns, sectors at each route point",
        read_large_pile,
        "paper_large_pile_sim.yaml",
        "large_pile.xml",
    )
)
