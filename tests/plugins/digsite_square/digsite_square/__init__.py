"""digsite-square: an example plugin that extends digsite through its entry points only.

* task kind ``square_pile``: a square zone given by its centre and side, planned as digsite's
  own pile (forward movement, sectors), so a new kind can reuse the built-in planners;
* leaf ``SquareIsClear`` (``nodes.py``), a condition that tree files and Groot2's palette see;
* base-move planner ``straight_line``: drive straight at the target when nothing is in the way;
* machine ``square-320``: a model file shipped in the package's ``machines/`` folder.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from base.errors import PlanningError
from base.geometry import Pose2D
from base.tasks import KindFields, Zone
from base.validation import Fields
from executive.kinds import TaskKindSpec
from executive.kinds.pile import add_material_box, plan_pile
from fleet.dispatch import DispatchState, PolicySpec
from skills.hybrid_astar import PlannedPath

HERE = Path(__file__).resolve().parent


def read_square(f: Fields) -> KindFields:
    cx, cy = f.vector("centre_m", 2, unit="m")
    heading = math.radians(f.number("heading_deg", 0.0, unit="deg"))
    side = f.number("side_m", positive=True, unit="m")
    top = f.number("material_top_m", unit="m")
    if not top > 0.0:
        raise f.fail("material_top_m", f"{top} m is not above the ground", valid="> 0 m")
    c, s = math.cos(heading), math.sin(heading)
    zone = Zone(cx - c * side / 2.0, cy - s * side / 2.0, heading, side, side)
    return KindFields(zone, top, 0.0)


def register_task_kinds(registry: Any) -> None:
    registry.register(
        "square_pile",
        TaskKindSpec(
            name="square_pile",
            summary="remove a square pile given by its centre and side (example plugin)",
            read=read_square,
            plan=plan_pile,
            ground_height_m=lambda task: task.target_height_m,
            shape_terrain=add_material_box,
            default_tree="pile.xml",
            example=HERE / "example.yaml",
        ),
    )


def straight_line(
    start: Pose2D,
    target: Pose2D,
    grid: Any,
    *,
    turning_radius_m: float,
    reverse_allowed: bool,
    step_m: float = 0.25,
    **_: Any,
) -> PlannedPath:
    """The straight segment from ``start`` to ``target`` if every pose on it is free."""
    length = start.distance(target)
    n = max(2, math.ceil(length / step_m) + 1)
    t = np.linspace(0.0, 1.0, n)
    heading = (
        math.atan2(target.y - start.y, target.x - start.x) if length > 0 else start.heading_rad
    )
    poses = np.column_stack(
        [
            start.x + t * (target.x - start.x),
            start.y + t * (target.y - start.y),
            np.full(n, heading),
        ]
    )
    poses[-1, 2] = target.heading_rad
    if not bool(np.all(grid.footprint_free(poses))):
        raise PlanningError("straight_line: the straight path is blocked")
    return PlannedPath(poses, np.zeros(n, dtype=bool), length, n, 0.0, "straight_line")


def register_base_move_planners(registry: Any) -> None:
    registry.register("straight_line", straight_line)


def register_machines(registry: Any) -> None:
    registry.register("digsite_square", HERE / "machines")


def least_backlog(state: DispatchState) -> str | None:
    """The excavator that would finish the trucks already sent to it first (then the nearest)."""
    views = state.available()
    return min(views, key=lambda v: (v.free_at_s, v.eta_s, v.id)).id if views else None


def register_dispatch_policies(registry: Any) -> None:
    registry.register(
        "least_backlog",
        PolicySpec("least_backlog", least_backlog, "the excavator free first", "digsite_square"),
    )
