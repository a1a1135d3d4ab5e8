"""The pit task: a rectangular excavation with battered (sloped) walls, dug from its rim.

The pit's floor is ``floor_length_m`` x ``floor_width_m`` at ``depth_m`` below the ground; its
walls rise ``wall_slope_h_per_v`` metres outwards per metre up (1.0: the usual 1:1), so the
outline at the ground is (L + 2sD) x (W + 2sD). The zone is that outline. The design surface is
``floor + min(D, max(e_u, e_v) / s)``, with e_u, e_v how far a point lies outside the floor
along and across the pit.

Division (docs/task-kinds.md): k = ceil(D / step_height_m) levels of height h = D/k (the step
defaults to twice the tolerance). Level j's box is the outline shrunk by s j h on every side,
dug to the ground less (j + 1/2) h; the floor's box (shrunk by s D) last, to the floor height.
What a level leaves outside the next box is the ring of the walls between j h and (j + 1) h
deep, so its constant target is within h/2 of the design there. Route points step backwards
along the centre line as in a trench (i at u = r_max + i d, the band u in [i d, i d + d + r_o]);
at each, one sub-task per level, the part of its box in the band, shallowest first (a pile's
layers, on shrinking boxes). A region is its box shrunk by what a dig takes beyond the highest
point it aims at (``_reach_box``): the bucket is not held inside the region (a pile's digs,
``contain_bucket`` off), since radial dig lines meet the sides of a wide box at an angle and
a contained bucket leaves wedges along them that it can never reach.

A pit deeper than the arm reaches from the rim would need benches dug from inside it (a ramp,
the machine working down): that is not planned; such a task is refused, naming depth_m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.geometry import FloatArray
from base.plan import Plan, RouteKind, RoutePoint, Subtask
from base.regions import LocalRegion, RegionShape
from base.tasks import KindFields, Task, Zone
from base.validation import Fields
from executive.kinds.spec import TaskKindSpec, register_task_kind
from executive.kinds.trench import check_dig_depth
from executive.planner import dump_for, line_segment, plan_params, route_move, task_summary
from sim.terrain import Terrain
from skills.machine_model import MachineModel

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PIT = "pit"
BUCKET_ROOM_M = 0.15  # the floor is at least the bucket's width plus this on each side
END_SHRINK_M = 0.5  # the attack point lies this far beyond the highest point (MRSP offset_m)
MIN_PIECE_M = 0.25  # a level's piece shorter than this along the pit is left to the next band
DEFAULT_TOLERANCE_M = 0.1


@dataclass(frozen=True)
class PitOptions:
    floor_length_m: float
    floor_width_m: float
    depth_m: float
    wall_slope_h_per_v: float
    tolerance_m: float
    step_height_m: float

    @property
    def wall_m(self) -> float:
        """Horizontal width of one wall, s x D."""
        return self.wall_slope_h_per_v * self.depth_m


def read_pit(f: Fields) -> KindFields:
    cx, cy = f.vector("centre_m", 2, unit="m")
    heading = math.radians(f.number("heading_deg", unit="deg"))
    length = f.number("floor_length_m", positive=True, unit="m")
    width = f.number("floor_width_m", positive=True, unit="m")
    depth = f.number("depth_m", positive=True, unit="m")
    slope = f.number("wall_slope_h_per_v", positive=True, unit="m/m")
    ground = f.number("ground_height_m", 0.0, unit="m")
    tol = f.number("tolerance_m", DEFAULT_TOLERANCE_M, positive=True, unit="m")
    step = f.number("step_height_m", 2.0 * tol, positive=True, unit="m")
    opts = PitOptions(length, width, depth, slope, tol, step)
    top_l, top_w = length + 2 * opts.wall_m, width + 2 * opts.wall_m
    c, s = math.cos(heading), math.sin(heading)
    zone = Zone(cx - c * top_l / 2.0, cy - s * top_l / 2.0, heading, top_l, top_w)
    return KindFields(zone, ground, ground - depth, options=opts)


def _opts(task: Task) -> PitOptions:
    assert isinstance(task.options, PitOptions), "a pit task carries PitOptions"
    return task.options


def zone_uv(zone: Zone, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Map points as zone-frame (u, v)."""
    pts = np.stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)], axis=-1)
    local = zone.frame.to_local(pts.reshape(-1, 2)).reshape(pts.shape)
    return local[..., 0], local[..., 1]


def pit_height_uv(task: Task, u: FloatArray, v: FloatArray) -> FloatArray:
    """The design surface at zone-frame points."""
    o, z = _opts(task), task.zone
    w = o.wall_m
    eu = np.maximum.reduce([np.zeros_like(u), w - u, u - (z.length_m - w)])
    ev = np.maximum(np.abs(v) - o.floor_width_m / 2.0, 0.0)
    rise = np.minimum(np.maximum(eu, ev) / o.wall_slope_h_per_v, o.depth_m)
    return np.asarray(task.target_height_m + rise, dtype=float)


def pit_design(task: Task, x: FloatArray, y: FloatArray) -> FloatArray:
    u, v = zone_uv(task.zone, x, y)
    return pit_height_uv(task, u, v)


def check_pit(task: Task, model: MachineModel) -> None:
    o, z = _opts(task), task.zone
    if o.floor_width_m < model.bucket_width_m + 2 * BUCKET_ROOM_M:
        raise task.error(
            "floor_width_m",
            f"{o.floor_width_m:g} m leaves no room for the {model.display_name}'s "
            f"{model.bucket_width_m:g} m bucket",
            valid=f">= {model.bucket_width_m + 2 * BUCKET_ROOM_M:g} m",
        )
    if z.width_m / 2.0 >= model.r_min_m:
        raise task.error(
            "floor_width_m",
            f"the pit is {z.width_m:.2f} m wide at the ground, wider than one lane dug from "
            f"its centre line ({2 * model.r_min_m:g} m for the {model.display_name})",
            valid=f"floor_width_m + 2 x depth_m x wall_slope_h_per_v < {2 * model.r_min_m:g} m",
        )
    check_dig_depth(
        task,
        model,
        depth_m=o.depth_m,
        half_width_m=z.width_m / 2.0,
        what="pit",
        beyond=" (from the rim; benches dug from inside the pit are not planned)",
    )


@dataclass(frozen=True)
class Level:
    """One step of the division: the pit's outline shrunk by ``inset_m`` on every side, dug to
    ``target_m``. What it leaves (the ring outside the next level's box) has the design within
    ``max_deviation_m`` of its target."""

    inset_m: float
    target_m: float
    max_deviation_m: float

    def box(self, zone: Zone) -> tuple[float, float, float, float]:
        """u0, u1, v0, v1 of the level's box in the zone frame."""
        half = zone.width_m / 2.0 - self.inset_m
        return self.inset_m, zone.length_m - self.inset_m, -half, half


def pit_levels(task: Task) -> list[Level]:
    """k = ceil(D / step) levels of height h = D / k, each ring's target halfway down its
    step (the design is within h/2 of it), then the floor's box at the floor height."""
    o = _opts(task)
    k = max(1, math.ceil(o.depth_m / o.step_height_m - 1e-9))
    h = o.depth_m / k
    s = o.wall_slope_h_per_v
    levels = [Level(s * j * h, task.top_height_m - (j + 0.5) * h, h / 2.0) for j in range(k)]
    return [*levels, Level(o.wall_m, task.target_height_m, 0.0)]


def final_target_uv(task: Task, u: FloatArray, v: FloatArray) -> FloatArray:
    """The target of the deepest level box holding each zone-frame point (NaN: none)."""
    out = np.full(np.shape(u), np.nan)
    for lv in pit_levels(task):
        u0, u1, v0, v1 = lv.box(task.zone)
        inside = (u >= u0 - 1e-9) & (u <= u1 + 1e-9) & (v >= v0 - 1e-9) & (v <= v1 + 1e-9)
        out[inside] = lv.target_m
    return out


def plan_pit(task: Task, model: MachineModel) -> Plan:
    check_pit(task, model)
    o, z = _opts(task), task.zone
    levels = pit_levels(task)
    d = model.d_m
    n = max(1, math.ceil(z.length_m / d - 1e-9))
    rps: list[RoutePoint] = []
    prev = None
    for i in range(n):
        u_rp = model.r_max_m + i * d
        pose = z.frame.compose(u_rp, 0.0, math.pi)
        dump = dump_for(task, pose)
        band = (i * d, min(i * d + d + model.r_o_m, z.length_m))
        subs: list[Subtask] = []
        k = len(rps)
        for j, lv in enumerate(levels):
            box = _reach_box(lv.box(z), model)
            u0, u1 = max(box[0], band[0]), min(box[1], band[1])
            if u1 - u0 < MIN_PIECE_M:
                continue  # nothing of this level here, or a sliver the neighbour band holds
            clip = z.strip_map(u0, u1, box[2], box[3])
            region = LocalRegion.build(
                RegionShape.RECTANGLE, 0.0, z.width_m + 1.0, u_rp - u1, u_rp - u0, pose, clip
            )
            sid = f"rp{k}/s{len(subs)}"
            subs.append(Subtask(sid, region, round(lv.target_m, 6), j + 1, dump, task.end))
        if not subs:
            continue  # the bands either side hold all of it
        path = () if prev is None else (line_segment(prev, pose, reverse=True),)
        rps.append(RoutePoint(k, RouteKind.WORK, route_move(model, pose, path, True), tuple(subs)))
        prev = pose
    params = plan_params(model) | {
        "n_route_points": float(len(rps)),
        "contain_bucket": 0.0,
        "levels": float(len(levels)),
        "step_height_m": o.depth_m / (len(levels) - 1),
        "max_level_deviation_m": max(lv.max_deviation_m for lv in levels),
        "tolerance_m": o.tolerance_m,
    }
    notes: tuple[str, ...] = ()
    worst = params["max_level_deviation_m"]
    if worst > o.tolerance_m + 1e-9:
        notes = (
            f"a level's constant target is up to {worst:.3f} m from the design over its ring, "
            f"more than the {o.tolerance_m:g} m tolerance (step_height_m {o.step_height_m:g} m)",
        )
    return Plan(model.name, task_summary(task, PIT, 1, len(levels)), tuple(rps), params, notes)


def _reach_box(
    box: tuple[float, float, float, float], model: MachineModel
) -> tuple[float, float, float, float]:
    """Where a level's highest points are looked for: its box shrunk by what a dig takes beyond
    the highest point (half a bucket to the sides, the attack offset at the far end, as much at
    the near end, where the drag runs on towards the machine), so the digs reach the box's
    edges and not much beyond (a narrow box keeps its centre line)."""
    u0, u1, v0, v1 = box
    side = model.bucket_width_m / 2.0
    uc, vc = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    u0, u1 = min(u0 + END_SHRINK_M, uc), max(u1 - END_SHRINK_M, uc)
    v0, v1 = min(v0 + side, vc - 0.5 * MIN_PIECE_M), max(v1 - side, vc + 0.5 * MIN_PIECE_M)
    return u0, max(u1, u0 + MIN_PIECE_M), v0, v1


def _level_ground(terrain: Terrain, task: Task, plan: Plan) -> None:
    """A pit is dug into the level ground: nothing to add."""


PIT_KIND = register_task_kind(
    TaskKindSpec(
        name=PIT,
        summary="dig a rectangular pit with battered walls from its rim, cell by cell",
        read=read_pit,
        plan=plan_pit,
        ground_height_m=lambda task: task.top_height_m,
        shape_terrain=_level_ground,
        default_tree="pit.xml",
        example=EXAMPLES / "pit.yaml",
        design_height_m=pit_design,
        tolerance_m=lambda task: _opts(task).tolerance_m,
    )
)
