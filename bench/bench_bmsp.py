"""``hybrid_astar`` and ``ompl``: the BMSP planners on one 100 m x 100 m site at 0.25 m.

The site has a windrow of piles down the middle of the work area and scattered piles around it;
the machine (a Cat 320 footprint, 4 m soft-ground turning radius) stands at the south end of one
column heading north, and the target is the south end of the next column heading south: a U-turn
around the north end of the windrow, about 150 m of travel. Both backends plan the same problem.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np

from base.geometry import Pose2D
from bench import Ctx, benchmark
from skills.catalogue import get_machine

SITE_M = 100.0
RESOLUTION_M = 0.25
REPOSE_RAD = math.radians(35.0)


def pile_heights(
    centres_m: np.ndarray,
    heights_m: np.ndarray,
    size_m: float = SITE_M,
    resolution_m: float = RESOLUTION_M,
) -> np.ndarray:
    """Height map (ny, nx) of conical piles at the angle of repose over flat ground at z = 0."""
    n = round(size_m / resolution_m)
    xs = (np.arange(n) + 0.5) * resolution_m
    gx, gy = np.meshgrid(xs, xs)
    z = np.zeros((n, n))
    for (cx, cy), h in zip(centres_m, heights_m, strict=True):
        cone = h - math.tan(REPOSE_RAD) * np.hypot(gx - cx, gy - cy)
        np.maximum(z, cone, out=z)
    return z


@cache
def site() -> tuple[Any, Any, Any, Any]:
    """(grid, start, goal, turning radius) of the benchmark problem, built once."""
    from skills.occupancy import OccupancyGrid

    rng = np.random.default_rng(20240611)
    windrow = np.column_stack([np.full(15, 37.5), np.linspace(2.0, 68.0, 15)])
    scattered = rng.uniform([5.0, 5.0], [95.0, 95.0], size=(40, 2))
    keep = ~((np.abs(scattered[:, 0] - 37.5) < 14.0) & (scattered[:, 1] < 88.0))
    centres = np.concatenate([windrow, scattered[keep]])
    heights = np.concatenate([np.full(len(windrow), 3.0), rng.uniform(1.5, 4.0, keep.sum())])
    model = get_machine("cat-320")
    grid = OccupancyGrid.from_heightmap(
        pile_heights(centres, heights),
        resolution_m=RESOLUTION_M,
        ground_z=0.0,
        footprint=model.footprint_m,
    )
    start = Pose2D(30.0, 12.0, math.pi / 2)
    goal = Pose2D(45.0, 12.0, -math.pi / 2)
    return grid, start, goal, model.min_turning_radius_soft_m


@benchmark("hybrid_astar")
def bench_hybrid_astar(ctx: Ctx) -> dict[str, Any]:
    from skills.hybrid_astar import hybrid_astar
    from skills.occupancy import OccupancyGrid

    grid, start, goal, radius = site()
    plan = lambda: hybrid_astar(start, goal, grid, turning_radius_m=radius)  # noqa: E731
    timing = Ctx.time(plan, ctx.repeats(7, 2))
    path = plan()
    inflate = Ctx.time(
        lambda: OccupancyGrid.from_occupied(grid.occupied, footprint=grid.footprint),
        ctx.repeats(5, 1),
    )
    return {
        **timing,
        "path_length_m": round(path.length_m, 2),
        "expansions": path.expansions,
        "cusps": path.cusps,
        "inflate_median_s": inflate["median_s"],
        "goal_median_s": 0.5,
    }


@benchmark("ompl")
def bench_ompl(ctx: Ctx) -> dict[str, Any]:
    from skills.ompl_planner import ompl_plan

    grid, start, goal, radius = site()
    out: dict[str, Any] = {}
    for name in ("bitstar", "rrtstar"):
        plan = lambda name=name: ompl_plan(  # noqa: E731
            start,
            goal,
            grid,
            turning_radius_m=radius,
            planner=name,
            seed=7,
        )
        timing = Ctx.time(plan, ctx.repeats(5, 1), warmup=0)
        path = plan()
        prefix = "" if name == "bitstar" else "rrtstar_"
        out.update(
            {
                f"{prefix}median_s": timing["median_s"],
                f"{prefix}path_length_m": round(path.length_m, 2),
            }
        )
    return out
