"""The backfill task: return a trench's spoil heap into it, in lifts, to the original ground.

The site is the trench task's after it was dug: a trench ``length_m`` x ``width_m`` x
``depth_m`` from ``start_m`` along ``heading_deg``, and beside it (``spoil_side``, looking along
the heading; ``spoil_gap_m`` from the trench's edge) its spoil: a heap along the trench with
sides at the angle of repose (35 deg), ``spoil_height_m`` high, of the trench's volume. The zone
is the rectangle holding both; the design surface is the original ground over all of it.

Division (docs/task-kinds.md): the trench task's route points, reversed in purpose: route point i
stands on the trench's line at u = r_max + i d facing its start and steps backwards; it works the
band u in [i d, (i + 1) d] of the trench and of the heap beside it (the regions lie ahead, so the
LiDAR sees them; the route points stand beyond the trench's end while l <= r_max). At it, the
heap's part in the band is cut in k = ceil(depth / lift_thickness_m) layers from its top (the
last to the ground), each dumping at the trench's centre in the band: lift j of the trench is
heap layer j. Then the trench's part is cut back to the ground (the overfill to the task's
floating spoil point). Regions reach ``r_o`` into the next band, as a trench's overlap; the
sub-tasks' targets carry the MRSP's cut allowance (``grade.CUT_ALLOWANCE_M``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base.geometry import FloatArray, Pose2D
from base.plan import Plan, RouteKind, RoutePoint, Subtask
from base.regions import LocalRegion, RegionShape
from base.tasks import DumpMode, DumpSpec, KindFields, Task, Zone
from base.validation import Fields
from executive.kinds.grade import CUT_ALLOWANCE_M, DUMP_LIFT_M
from executive.kinds.spec import TaskKindSpec, register_task_kind
from executive.planner import dump_for, line_segment, plan_params, route_move, task_summary
from sim.terrain import Terrain
from skills.kinematics import reach_interval
from skills.machine_model import MachineModel

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
BACKFILL = "backfill"
REPOSE_DEG = 35.0
CLEAR_M = 1.5  # between the excavator's tracks and the trench's end


@dataclass(frozen=True)
class BackfillOptions:
    side: float  # +1: the heap is left of the trench (looking along the heading), -1: right
    trench_v: tuple[float, float]  # zone-frame v range of the trench
    heap_v: tuple[float, float]  # ... and of the heap's footprint
    depth_m: float
    heap_height_m: float
    lift_thickness_m: float
    tolerance_m: float


def read_backfill(f: Fields) -> KindFields:
    sx, sy = f.vector("start_m", 2, unit="m")
    heading = math.radians(f.number("heading_deg", unit="deg"))
    length = f.number("length_m", positive=True, unit="m")
    width = f.number("width_m", positive=True, unit="m")
    depth = f.number("depth_m", positive=True, unit="m")
    ground = f.number("ground_height_m", 0.0, unit="m")
    side = 1.0 if f.string("spoil_side", "left", choices=["left", "right"]) == "left" else -1.0
    gap = f.number("spoil_gap_m", 0.5, non_negative=True, unit="m")
    height = f.number("spoil_height_m", 0.7, positive=True, unit="m")
    lift = f.number("lift_thickness_m", 0.3, positive=True, unit="m")
    tol = f.number("tolerance_m", 0.05, positive=True, unit="m")
    run = height / math.tan(math.radians(REPOSE_DEG))
    if length < 2 * run:
        raise f.fail(
            "spoil_height_m",
            f"a heap {height:g} m high needs a length of {2 * run:.2f} m (its ends at the "
            f"angle of repose); the trench is {length:g} m long",
            valid=f"<= {length / 2 * math.tan(math.radians(REPOSE_DEG)):.2f} m",
        )
    base = heap_base_m(length, width * depth * length, height)
    zone_w = width + gap + base
    # zone frame: centred on the rectangle holding trench and heap
    off = side * (zone_w / 2.0 - width / 2.0)  # trench centre line -> zone centre line
    c, s = math.cos(heading), math.sin(heading)
    zone = Zone(sx - s * off, sy + c * off, heading, length, zone_w)
    trench_v = (-off - width / 2.0, -off + width / 2.0)
    half = zone_w / 2.0
    heap_v = (half - base, half) if side > 0 else (-half, -half + base)
    opts = BackfillOptions(side, trench_v, heap_v, depth, height, lift, tol)
    return KindFields(zone, ground + height, ground, options=opts)


def heap_base_m(length_m: float, volume_m3: float, height_m: float) -> float:
    """The base width of a heap ``length_m`` long and ``height_m`` high with sides (and ends) at
    the angle of repose that holds ``volume_m3``: its level set at height h is the footprint
    shrunk by h / tan(repose) all round, so V = L B H - (L + B) H^2 / t + 4 H^3 / (3 t^2)."""
    t = math.tan(math.radians(REPOSE_DEG))
    h = height_m
    return (volume_m3 + length_m * h * h / t - 4 * h**3 / (3 * t * t)) / (length_m * h - h * h / t)


def _opts(task: Task) -> BackfillOptions:
    assert isinstance(task.options, BackfillOptions), "a backfill task carries BackfillOptions"
    return task.options


def backfill_design(task: Task, x: FloatArray, y: FloatArray) -> FloatArray:
    """The original ground."""
    return np.full(np.shape(x), task.target_height_m)


def check_backfill(task: Task, model: MachineModel) -> None:
    o = _opts(task)
    centre_v = 0.5 * sum(o.trench_v)
    lateral = max(abs(o.heap_v[0] - centre_v), abs(o.heap_v[1] - centre_v))
    _, hi = reach_interval(model, o.heap_height_m)
    if hi < math.hypot(model.r_max_m, lateral):
        raise task.error(
            "spoil_gap_m",
            f"the heap's far side lies {lateral:.2f} m beside the trench, beyond the "
            f"{model.display_name}'s reach from its line ({hi:.2f} m at the heap's top)",
            valid="a smaller gap or a narrower heap (spoil_height_m higher)",
        )
    if o.depth_m > model.max_dig_depth_m:
        raise task.error("depth_m", "deeper than the machine digs", valid="a shallower trench")


def plan_backfill(task: Task, model: MachineModel) -> Plan:
    check_backfill(task, model)
    o, z = _opts(task), task.zone
    if task.dump.mode is not DumpMode.FLOATING:
        raise task.error(
            "dump",
            "a backfill task's overfill goes to floating dump points",
            valid="mode: floating with points_map_m or line_map_m",
        )
    centre_v = 0.5 * sum(o.trench_v)
    d = model.d_m
    n = max(1, math.ceil(z.length_m / d - 1e-9))
    k = max(1, math.ceil(o.depth_m / o.lift_thickness_m - 1e-9))
    ground = task.target_height_m
    rps: list[RoutePoint] = []
    prev: Pose2D | None = None
    for i in range(n):
        u0, u1 = i * d, min((i + 1) * d, z.length_m)
        # beyond the open trench's end: the tracks may not stand over it
        u_rp = max(model.r_max_m + i * d, z.length_m + model.track_length_m / 2 + CLEAR_M)
        lateral = max(abs(w - centre_v) for w in (*o.heap_v, *o.trench_v))
        _, reach = reach_interval(model, o.heap_height_m)
        if math.hypot(u_rp - u0, lateral) > reach:
            raise task.error(
                "length_m",
                f"{z.length_m:g} m is too long to backfill from beyond the trench's end "
                f"(band {i} lies {u_rp - u0:.2f} m away, beyond the arm's {reach:.2f} m)",
                valid=f"<= {model.r_max_m - model.track_length_m / 2 - CLEAR_M:.2f} m",
            )
        pose = z.frame.compose(u_rp, centre_v, math.pi)  # on the trench's line, facing its start
        u1x = min(u1 + model.r_o_m, z.length_m)

        def region(
            v: tuple[float, float], pose: Pose2D = pose, u0: float = u0, u1x: float = u1x
        ) -> LocalRegion:
            clip = z.strip_map(u0, u1x, v[0], v[1])
            far = pose.to_local(np.array([z.to_map(u0, 0.0)]))[0, 0]
            near = pose.to_local(np.array([z.to_map(u1x, 0.0)]))[0, 0]
            return LocalRegion.build(
                RegionShape.RECTANGLE, 0.0, 2 * z.width_m + 2.0, near, far, pose, clip
            )

        tx, ty = z.to_map(0.5 * (u0 + u1), 0.5 * sum(o.trench_v))
        into = DumpSpec(DumpMode.FLOATING, points_map_m=((tx, ty, ground + DUMP_LIFT_M),))
        subs: list[Subtask] = []
        for j in range(1, k + 1):
            target = ground + o.heap_height_m * (1.0 - j / k) + (CUT_ALLOWANCE_M if j == k else 0)
            sid = f"rp{i}/s{len(subs)}"
            subs.append(Subtask(sid, region(o.heap_v), round(target, 6), j, into, task.end))
        sid = f"rp{i}/s{len(subs)}"
        back = round(ground + CUT_ALLOWANCE_M, 6)
        spoil = dump_for(task, pose)
        subs.append(Subtask(sid, region(o.trench_v), back, k + 1, spoil, task.end))
        path = () if prev is None else (line_segment(prev, pose, reverse=True),)
        rps.append(RoutePoint(i, RouteKind.WORK, route_move(model, pose, path, True), tuple(subs)))
        prev = pose
    params = plan_params(model) | {
        "n_route_points": float(n),
        "contain_bucket": 0.0,
        "lifts": float(k),
        "heap_height_m": o.heap_height_m,
        "tolerance_m": o.tolerance_m,
    }
    return Plan(model.name, task_summary(task, BACKFILL, 1, k + 1), tuple(rps), params, ())


def shape_dug_trench(terrain: Terrain, task: Task, plan: Plan) -> None:
    """The trench dug out of the ground, and its spoil heaped beside it, of the same volume
    (``heap_base_m``, then scaled to the volume the grid's trench cells lost)."""
    o, z = _opts(task), task.zone
    mask = terrain.mask_polygon(z.strip_map(0.0, z.length_m, *o.trench_v))
    heap = z.strip_map(0.0, z.length_m, *o.heap_v)
    before = terrain.heights.copy()
    added = terrain.add_pile(heap, o.heap_height_m, side_slope_deg=REPOSE_DEG)
    removed = float(mask.sum()) * terrain.cell_area_m2 * o.depth_m
    if added > 0:  # the grid rounds the footprints: scale the heap to the trench's volume
        terrain.heights[:] = before + (terrain.heights - before) * (removed / added)
    terrain.heights[mask] -= o.depth_m


BACKFILL_KIND = register_task_kind(
    TaskKindSpec(
        name=BACKFILL,
        summary="return a trench's spoil heap into it in lifts, to the original ground",
        read=read_backfill,
        plan=plan_backfill,
        ground_height_m=lambda task: task.target_height_m,
        shape_terrain=shape_dug_trench,
        default_tree="backfill.xml",
        example=EXAMPLES / "backfill_trench.yaml",
        design_height_m=backfill_design,
        tolerance_m=lambda task: _opts(task).tolerance_m,
    )
)
