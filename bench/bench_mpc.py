"""``mpc``: time of one ``UnicycleMPC.solve`` (cvxpy parameter update + warm OSQP solve).

The steps are the ones the tracker takes while a SimMachine drives a turn with cusps (a K-turn
in a 10 m wide lane, then a forward U-turn round a wall) at 10 Hz, so the problem data change
the way they do in use. The DPP compilation happens in the
constructor and is not in the figures.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from base.geometry import Pose2D
from bench import Ctx, benchmark
from sim.terrain import Terrain
from sim.world import World
from skills.catalogue import get_machine
from skills.machine_port import HandleStatus
from skills.mpc import MPCTracker


def _tracked_solve_times(model: Any, path: Any, start: Any) -> list[float]:
    made: list[MPCTracker] = []

    def factory(m: Any) -> MPCTracker:
        made.append(MPCTracker(m))
        return made[-1]

    world = World(Terrain.flat(0.0, 0.0, 40.0, 40.0, resolution_m=0.2), seed=1)
    machine = world.add_excavator("ex1", model, start, tracker_factory=factory)
    handle = machine.start_base_path(path)
    while handle.status is HandleStatus.RUNNING and world.time_s < 300.0:
        world.advance(0.1)
    return made[0].solve_times_s


@benchmark("mpc")
def bench_mpc(ctx: Ctx) -> dict[str, Any]:
    from skills.bmsp import plan_base_move
    from skills.occupancy import OccupancyGrid

    model = get_machine("cat-320")
    occ = np.zeros((160, 160), dtype=bool)
    occ[0:88, 64:80] = True
    grid = OccupancyGrid.from_occupied(occ, footprint=model.footprint_m)
    lane = OccupancyGrid.from_occupied(np.zeros((40, 120), bool), footprint=model.footprint_m)
    runs = [
        (lane, Pose2D(12.0, 5.0, 0.0), Pose2D(16.0, 5.0, math.pi), True),
        (grid, Pose2D(10.0, 5.0, math.pi / 2), Pose2D(26.0, 5.0, -math.pi / 2), False),
    ]
    samples: list[float] = []
    for g, start, goal, rev in runs[: 1 if ctx.quick else 2]:
        path = plan_base_move(start, goal, g, model, reverse_allowed=rev, speed_limit_m_s=0.79)
        samples += _tracked_solve_times(model, path, start)
    s = np.sort(np.asarray(samples))
    p99 = float(s[min(len(s) - 1, round(0.99 * (len(s) - 1)))])
    return {
        "median_s": float(np.median(s)),
        "p99_s": p99,
        "max_s": float(s[-1]),
        "steps": len(s),
        "goal_median_s": 0.005,
        "goal_p99_s": 0.020,
    }
