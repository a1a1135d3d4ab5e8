"""The trench task (paper section 3.2, backward movement, rectangles).

Route point i stands r_max + i*d from the trench beginning, facing it; its region spans
r_min..r_max ahead; the last region's near end is r_max + (n-1)d - l. n = ceil(l/d), with
d = r_max - r_min - r_o. The simulated site is level ground at the trench's top.
"""

from __future__ import annotations

import math
from pathlib import Path

from base.geometry import Pose2D
from base.plan import Plan, RouteKind, RoutePoint, Subtask
from base.regions import LocalRegion, RegionShape
from base.tasks import KindFields, Task, read_line_zone
from base.validation import Fields
from executive.kinds.spec import TaskKindSpec, register_task_kind
from executive.planner import dump_for, line_segment, plan_params, route_move, task_summary
from sim.terrain import Terrain
from skills.kinematics import reach_interval
from skills.machine_model import MachineModel

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def read_trench(f: Fields) -> KindFields:
    zone, ground, floor = read_line_zone(f)
    for key in ("layer_thickness_m", "sectors_per_route_point", "columns"):
        if f.has(key):
            raise f.fail(key, "applies only to pile and large_pile tasks")
    return KindFields(zone, ground, floor)


def check_trench(task: Task, model: MachineModel) -> None:
    """Whether the machine can dig this trench at all; the error names the field."""
    z = task.zone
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
    check_dig_depth(task, model, depth_m=task.depth_m, half_width_m=z.width_m / 2.0)


def check_dig_depth(
    task: Task,
    model: MachineModel,
    *,
    depth_m: float,
    half_width_m: float,
    what: str = "trench",
    beyond: str = "",
) -> None:
    """The arm digs ``depth_m`` below the ground it stands on and reaches the band out to the
    far corner ``half_width_m`` aside there; else an error on ``depth_m`` (``beyond`` is added
    to its message)."""
    if depth_m > model.max_dig_depth_m:
        raise task.error(
            "depth_m",
            f"{depth_m:g} m is deeper than the {model.display_name} digs "
            f"({model.max_dig_depth_m:g} m)",
            valid=f"<= {model.max_dig_depth_m:g} m",
        )
    lo, hi = reach_interval(model, -depth_m)
    far = math.hypot(model.r_max_m, half_width_m)
    if lo > model.r_min_m or hi < far:
        raise task.error(
            "depth_m",
            f"at {depth_m:g} m deep the arm reaches {lo:.2f}..{hi:.2f} m, not the band "
            f"{model.r_min_m:g}..{far:.2f} m{beyond}",
            valid=f"a shallower {what}, or a machine with more reach",
        )


def plan_trench(task: Task, model: MachineModel) -> Plan:
    check_trench(task, model)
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
        sub = Subtask(f"rp{i}/s0", region, task.target_height_m, 1, dump_for(task, pose), task.end)
        path = () if prev is None else (line_segment(prev, pose, reverse=True),)
        rps.append(
            RoutePoint(i, RouteKind.WORK, route_move(model, pose, path, reverse=True), (sub,))
        )
        prev = pose
    summary = task_summary(task, "trench", 1, 1)
    # the bucket stays inside the trench's walls (the MRSP's contain_bucket)
    params = plan_params(model) | {"n_route_points": float(n), "contain_bucket": 1.0}
    return Plan(model.name, summary, tuple(rps), params, ())


def _no_material(terrain: Terrain, task: Task, plan: Plan) -> None:
    """A trench is dug into the level ground: nothing to add."""


TRENCH = register_task_kind(
    TaskKindSpec(
        name="trench",
        summary="dig a straight trench to a floor height, stepping backwards along it",
        read=read_trench,
        plan=plan_trench,
        ground_height_m=lambda task: task.top_height_m,
        shape_terrain=_no_material,
        default_tree="trench.xml",
        example=EXAMPLES / "paper_trench.yaml",
    )
)
