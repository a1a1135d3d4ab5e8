"""The grade task: cut and fill a pad to a design plane, borrowing from the cuts to fill the lows.

The pad is ``length_m`` x ``width_m`` about ``centre_m``; the design is the plane through
``design_height_m`` at the centre rising ``long_slope_percent`` along the heading and
``cross_slope_percent`` to its left. The existing ground (the survey) is the design plus
``existing.bias_m`` plus a seeded smooth relief of amplitude ``existing.relief_m``: three plane
waves of wavelength about ``existing.wavelength_m`` with random directions and phases from
``existing.seed``. The simulated site is that surface on the pad, level ground at the design's
centre height around it.

Division (docs/task-kinds.md): route points step backwards along the centre line as in a
trench (i at u = r_max + i d); band i of the pad (u in [i d, (i + 1) d], the last to the far
end) is cut across into ``ceil(w / lane)`` lanes; each cell (band x lane) is one region with the
mean design over it as its target, within half the design's rise across the cell (0.04 m at
2 % both ways on 2 x 2 m cells). From the survey each cell has a surplus (soil above its
target) and a deficit (room below it). At each route point the cells with a surplus are cut
first, each dumping (a floating dump point) at the deepest point of the cell of that band with
the most room still unfilled, or at the task's spoil point when no room is left; then every
cell of the band is cut back to its target, the material over the filled lows going to the
spoil. The bucket is not held in its region (the cells meet at nearly one height).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.geometry import FloatArray, Pose2D
from base.plan import Plan, RouteKind, RoutePoint, Subtask
from base.regions import LocalRegion, RegionShape
from base.tasks import DumpMode, DumpSpec, KindFields, Task, Zone
from base.validation import Fields
from executive.kinds.pit import zone_uv
from executive.kinds.spec import TaskKindSpec, register_task_kind
from executive.planner import dump_for, line_segment, plan_params, route_move, task_summary
from sim.terrain import Terrain
from skills.kinematics import reach_interval
from skills.machine_model import MachineModel

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
GRADE = "grade"
LANE_M = 2.0  # the widest lane across the pad
SAMPLE_M = 0.1  # survey sample spacing
MIN_SURPLUS_M3 = 0.05  # a cell with less soil above its target is not cut before the fill
DUMP_LIFT_M = 1.0  # the pin's lowest height over a fill point
# the MRSP's teeth go this far below a sub-task's target (``skills.mrsp.dig_parameters``'
# ``floor_tolerance_m``, so the average can fall below it): the sub-tasks are given the design
# plus this, so the cuts land on the design
CUT_ALLOWANCE_M = 0.05


@dataclass(frozen=True)
class GradeOptions:
    design_height_m: float
    long_slope: float  # rise per metre along the heading
    cross_slope: float  # rise per metre to the left
    relief_m: float
    bias_m: float
    wavelength_m: float
    seed: int
    tolerance_m: float


@dataclass(frozen=True)
class GradeCell:
    u0: float
    u1: float
    v0: float
    v1: float
    target_m: float
    max_deviation_m: float  # largest |design - target| in the cell
    surplus_m3: float  # existing soil above the target
    deficit_m3: float  # room below the target
    deepest_uv: tuple[float, float]  # where the existing ground lies lowest under the target


def read_grade(f: Fields) -> KindFields:
    cx, cy = f.vector("centre_m", 2, unit="m")
    heading = math.radians(f.number("heading_deg", unit="deg"))
    length = f.number("length_m", positive=True, unit="m")
    width = f.number("width_m", positive=True, unit="m")
    z0 = f.number("design_height_m", 0.0, unit="m")
    g_long = f.number("long_slope_percent", 0.0, lo=-10.0, hi=10.0, unit="%") / 100.0
    g_cross = f.number("cross_slope_percent", 0.0, lo=-10.0, hi=10.0, unit="%") / 100.0
    e = f.child("existing")
    relief = e.number("relief_m", non_negative=True, unit="m")
    bias = e.number("bias_m", 0.0, unit="m")
    wave = e.number("wavelength_m", 4.0, positive=True, unit="m")
    seed = e.integer("seed", 0, lo=0, hi=2**31 - 1)
    e.done()
    tol = f.number("tolerance_m", 0.05, positive=True, unit="m")
    c, s = math.cos(heading), math.sin(heading)
    zone = Zone(cx - c * length / 2.0, cy - s * length / 2.0, heading, length, width)
    opts = GradeOptions(z0, g_long, g_cross, relief, bias, wave, seed, tol)
    top = z0 + abs(g_long) * length / 2 + abs(g_cross) * width / 2 + abs(bias) + relief
    return KindFields(zone, top, z0, options=opts)


def _opts(task: Task) -> GradeOptions:
    assert isinstance(task.options, GradeOptions), "a grade task carries GradeOptions"
    return task.options


def design_uv(task: Task, u: FloatArray, v: FloatArray) -> FloatArray:
    o = _opts(task)
    return np.asarray(
        o.design_height_m + o.long_slope * (u - task.zone.length_m / 2.0) + o.cross_slope * v,
        dtype=float,
    )


def existing_uv(task: Task, u: FloatArray, v: FloatArray) -> FloatArray:
    """The surveyed ground: the design, the bias and three seeded plane waves."""
    o = _opts(task)
    rng = np.random.default_rng(o.seed)
    relief = np.zeros(np.shape(u))
    for _ in range(3):
        theta, phase = rng.uniform(0, math.pi), rng.uniform(0, 2 * math.pi)
        lam = o.wavelength_m * rng.uniform(0.7, 1.4)
        relief += np.sin(2 * math.pi * (u * math.cos(theta) + v * math.sin(theta)) / lam + phase)
    return design_uv(task, u, v) + o.bias_m + o.relief_m * relief / 3.0


def grade_design(task: Task, x: FloatArray, y: FloatArray) -> FloatArray:
    u, v = zone_uv(task.zone, x, y)
    return design_uv(task, u, v)


def _samples(lo: float, hi: float) -> FloatArray:
    n = max(2, math.ceil((hi - lo) / SAMPLE_M - 1e-9))
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n  # cell-centred, each of equal area


def grade_cells(task: Task, model: MachineModel) -> list[list[GradeCell]]:
    """Per band along the pad (start edge first), its cells across it, with the survey."""
    z, o = task.zone, _opts(task)
    n = max(1, math.ceil(z.length_m / model.d_m - 1e-9))
    edges_u = [min(i * model.d_m, z.length_m) for i in range(n)] + [z.length_m]
    m = max(1, math.ceil(z.width_m / LANE_M - 1e-9))
    edges_v = np.linspace(-z.width_m / 2, z.width_m / 2, m + 1)
    rows = []
    for u0, u1 in itertools.pairwise(edges_u):
        row = []
        for v0, v1 in itertools.pairwise(edges_v):
            gu, gv = np.meshgrid(_samples(u0, u1), _samples(float(v0), float(v1)))
            design = design_uv(task, gu, gv)
            target = float(design.mean())
            ground = existing_uv(task, gu, gv)
            area = (u1 - u0) * (v1 - v0) / design.size
            k = int(np.argmax(target - ground))
            row.append(
                GradeCell(
                    u0,
                    u1,
                    float(v0),
                    float(v1),
                    target,
                    # a plane: the mean is the centre's height, the corners the farthest from it
                    abs(o.long_slope) * (u1 - u0) / 2 + abs(o.cross_slope) * (v1 - v0) / 2,
                    float(np.clip(ground - target, 0, None).sum() * area),
                    float(np.clip(target - ground, 0, None).sum() * area),
                    (float(gu.flat[k]), float(gv.flat[k])),
                )
            )
        rows.append(row)
    return rows


def check_grade(task: Task, model: MachineModel) -> None:
    z = task.zone
    if z.width_m / 2.0 >= model.r_min_m:
        raise task.error(
            "width_m",
            f"{z.width_m:g} m is wider than one lane graded from its centre line "
            f"({2 * model.r_min_m:g} m for the {model.display_name})",
            valid=f"< {2 * model.r_min_m:g} m",
        )
    lo, hi = reach_interval(model, -_opts(task).relief_m - 0.5)
    if lo > model.r_min_m or hi < math.hypot(model.r_max_m, z.width_m / 2.0):
        raise task.error("width_m", "the arm does not reach the pad's corners", valid="narrower")
    if task.dump.mode is not DumpMode.FLOATING:
        raise task.error(
            "dump",
            "a grade task's spoil goes to floating dump points (its fills do too)",
            valid="mode: floating with points_map_m or line_map_m",
        )


def plan_grade(task: Task, model: MachineModel) -> Plan:
    check_grade(task, model)
    z = task.zone
    rows = grade_cells(task, model)
    rps: list[RoutePoint] = []
    prev = None
    filled_to = 0.0
    room: dict[tuple[int, int], float] = {}
    for i, row in enumerate(rows):
        u_rp = model.r_max_m + i * model.d_m
        pose = z.frame.compose(u_rp, 0.0, math.pi)
        spoil = dump_for(task, pose)
        subs: list[Subtask] = []
        for j, c in enumerate(row):
            room[(i, j)] = c.deficit_m3

        def region(c: GradeCell, u_rp: float = u_rp, pose: Pose2D = pose) -> LocalRegion:
            u1 = min(c.u1 + model.r_o_m, z.length_m)
            clip = z.strip_map(c.u0, u1, c.v0, c.v1)
            return LocalRegion.build(
                RegionShape.RECTANGLE, 0.0, z.width_m + 1.0, u_rp - u1, u_rp - c.u0, pose, clip
            )

        for j, c in sorted(enumerate(row), key=lambda jc: -jc[1].surplus_m3):
            if c.surplus_m3 < MIN_SURPLUS_M3:
                continue
            others = [(k, room[(i, k)]) for k in range(len(row)) if k != j]
            low = max(others, key=lambda r: r[1], default=(-1, 0.0))
            if low[1] > MIN_SURPLUS_M3:
                room[(i, low[0])] -= c.surplus_m3
                filled_to += min(c.surplus_m3, low[1])
                lu, lv = row[low[0]].deepest_uv
                x, y = z.to_map(lu, lv)
                dz = row[low[0]].target_m + DUMP_LIFT_M
                dump = DumpSpec(DumpMode.FLOATING, points_map_m=((x, y, dz),))
            else:
                dump = spoil
            sid = f"rp{i}/s{len(subs)}"
            goal = round(c.target_m + CUT_ALLOWANCE_M, 6)
            subs.append(Subtask(sid, region(c), goal, 1, dump, task.end))
        for c in row:  # back to grade: the fills' tops, and whatever the cuts left
            sid = f"rp{i}/s{len(subs)}"
            goal = round(c.target_m + CUT_ALLOWANCE_M, 6)
            subs.append(Subtask(sid, region(c), goal, 2, spoil, task.end))
        path = () if prev is None else (line_segment(prev, pose, reverse=True),)
        rps.append(RoutePoint(i, RouteKind.WORK, route_move(model, pose, path, True), tuple(subs)))
        prev = pose
    cells = [c for row in rows for c in row]
    surplus = sum(c.surplus_m3 for c in cells)
    deficit = sum(c.deficit_m3 for c in cells)
    params = plan_params(model) | {
        "n_route_points": float(len(rps)),
        "contain_bucket": 0.0,
        "cells": float(len(cells)),
        "max_cell_deviation_m": max(c.max_deviation_m for c in cells),
        "tolerance_m": _opts(task).tolerance_m,
        "survey_cut_m3": surplus,
        "survey_fill_m3": deficit,
        "planned_borrow_m3": filled_to,
    }
    notes = (
        f"survey: {surplus:.2f} m3 above the design, {deficit:.2f} m3 of room below; "
        f"{filled_to:.2f} m3 planned from cuts into lows of the same band, the rest to spoil",
    )
    return Plan(model.name, task_summary(task, GRADE, 1, 2), tuple(rps), params, notes)


def shape_existing(terrain: Terrain, task: Task, plan: Plan) -> None:
    """The surveyed ground on the pad (heights and the terrain's ground both)."""
    mask = terrain.mask_polygon(np.asarray(plan.task.zone_polygon_map))
    xy = terrain.cell_centres()[mask.reshape(-1)]
    u, v = zone_uv(task.zone, xy[:, 0], xy[:, 1])
    existing = existing_uv(task, u, v)
    terrain.heights[mask] = existing
    terrain.ground[mask] = existing


GRADE_KIND = register_task_kind(
    TaskKindSpec(
        name=GRADE,
        summary="cut and fill a pad to a design plane, the cuts filling the lows first",
        read=read_grade,
        plan=plan_grade,
        ground_height_m=lambda task: _opts(task).design_height_m,
        shape_terrain=shape_existing,
        default_tree="grade.xml",
        example=EXAMPLES / "grade_pad.yaml",
        design_height_m=grade_design,
        tolerance_m=lambda task: _opts(task).tolerance_m,
    )
)
