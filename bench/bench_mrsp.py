"""``mrsp``: attack point + dig parameters on a 100k-point cloud of a pile (goal: median <= 20 ms).

The cloud is sampled from a trapezoidal pile in the simulator's terrain with 2 cm noise, over a
14 x 16 m patch around a Cat 320 whose sector region (4.5..7.0 m, 70 deg) covers the pile.
``after_cut_*``: the same pile with a bucket-wide trench already cut through its middle, where
the line through the highest point holds less than a bucket and sideways lines are searched too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from base.geometry import Pose2D, rectangle
from base.regions import LocalRegion, RegionShape
from bench import Ctx, benchmark
from sim.terrain import Terrain
from skills.catalogue import get_machine
from skills.machine_port import BasePose
from skills.mrsp import attack_point, dig_parameters, region_state
from skills.primitives import dig_trajectory


def _scene(n_points: int, seed: int = 0, cut_strip: bool = False) -> tuple[Any, ...]:
    rng = np.random.default_rng(seed)
    t = Terrain.flat(-2.0, -8.0, 14.0, 16.0, 0.1)
    t.add_pile(rectangle((6.0, 0.0), 0.3, 4.0, 3.5), 1.2, side_slope_deg=35.0)
    if cut_strip:  # a bucket-wide trench already through the middle of the pile
        for r in np.arange(8.0, 3.0, -0.05):
            t.cut_strip((r, 0.0, -0.05), (r - 0.05, 0.0, -0.05), (0.0, 1.0), 1.3, 100.0)
    x0, y0, x1, y1 = t.bounds
    xy = rng.uniform((x0, y0), (x1, y1), size=(n_points, 2))
    pts = np.column_stack([xy, t.height_at(xy) + rng.normal(0.0, 0.02, n_points)])
    region = LocalRegion.build(
        RegionShape.SECTOR,
        0.0,
        math.radians(70.0),
        4.5,
        7.0,
        Pose2D(0.0, 0.0, 0.0),
        [[-50, -50], [50, -50], [50, 50], [-50, 50]],
    )
    base = BasePose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return pts.astype(np.float32), region, base, get_machine("cat-320")


@benchmark("mrsp")
def mrsp_plan(ctx: Ctx) -> dict[str, Any]:
    pts, region, base, model = _scene(100_000)

    def plan() -> Any:
        ap = attack_point(pts, region, base)
        return dig_parameters(pts, region, base, model, target_height_m=0.0, attack=ap)

    repeat = ctx.repeats(40, 5)
    out = Ctx.time(plan, repeat)
    state = Ctx.time(lambda: region_state(pts, region), repeat)
    d = plan()
    q0 = (0.0, math.radians(25.0), math.radians(-95.0), math.radians(-60.0))
    traj = Ctx.time(lambda: dig_trajectory(model, d, base, q0), ctx.repeats(20, 3))
    # after one strip: the highest point's line runs along the cut, sideways lines are tried
    pts2 = _scene(100_000, cut_strip=True)[0]
    shifted = Ctx.time(
        lambda: dig_parameters(pts2, region, base, model, target_height_m=0.0), repeat
    )
    d2 = dig_parameters(pts2, region, base, model, target_height_m=0.0)
    return {
        **out,
        "points": len(pts),
        "candidates": d.candidates,
        "fill_ratio": round(d.fill_ratio, 4),
        "region_state_median_s": state["median_s"],
        "dig_trajectory_median_s": traj["median_s"],
        "after_cut_median_s": shifted["median_s"],
        "after_cut_fill_ratio": round(d2.fill_ratio, 4),
        "goal_median_s": 0.020,
    }
