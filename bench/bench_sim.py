"""Simulator benchmarks: ``terrain`` (soil ops/s), ``lidar`` (20k-ray scans/s), ``sim_rtf``.

``sim_rtf`` runs the scripted dig-dump cycle of ``sim.scripted.demo_world`` (Cat 320, 30 m site,
one truck) and reports the real-time factor three ways: ``rtf`` with the LiDAR scanning every
10 Hz frame (eager), ``rtf_lazy`` observed at 10 Hz like the executive does but reading the
point cloud once per cycle (scans are lazy), and ``rtf_physics`` without observing at all.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from base.geometry import Pose2D, rectangle
from bench import Ctx, benchmark
from sim.lidar import LidarConfig, SurfaceSampler, scan, sensor_rotation
from sim.scripted import cycle_trajectory, demo_world
from sim.terrain import Terrain
from sim.truck import SimTruck, TruckSpec


def _site(size_m: float = 40.0) -> Any:
    t = Terrain.flat(-size_m / 2, -size_m / 2, size_m, size_m)
    t.add_pile(rectangle((5.0, 0.0), 0.2, 12.0, 10.0), 1.5, side_slope_deg=35.0)
    return t


@benchmark("terrain")
def terrain_ops(ctx: Ctx) -> dict[str, Any]:
    """Cut (one 100 Hz step of a drag), deposit (a 1.19 m^3 bucket) and relax (a 4 x 4 m window
    around a vertical-sided 1 m box, at most 50 iterations)."""

    t = _site()
    fresh = t.heights.copy()
    rng = np.random.default_rng(0)
    n = 300 if ctx.quick else 3000

    def cuts() -> None:
        t.heights[...] = fresh  # every run cuts untouched soil (costs ~0.1 ms)
        for k in range(n):
            x = 2.0 + 0.01 * (k % 400)
            y = -3.0 + 6.0 * ((k // 400) % 10) / 10
            t.cut_strip((x + 0.01, y, 0.8), (x, y, 0.8), (0.0, 1.0), 1.3, 10.0)

    spots = rng.uniform(-15.0, 15.0, (n, 2))

    def deposits() -> None:
        t.heights[...] = fresh
        for k in range(n // 10):
            t.deposit(spots[k], 1.19, 35.0)

    steep = _site()
    for x, y in spots[: n // 10]:  # vertical-sided 1 m boxes for the relax to slump
        steep.add_pile(rectangle((float(x), float(y)), 0.0, 1.0, 1.0), 1.0)
    steep_fresh = steep.heights.copy()

    def relaxes() -> None:
        steep.heights[...] = steep_fresh
        for k in range(n // 10):
            x, y = spots[k]
            steep.relax(35.0, bbox=(x - 2.0, y - 2.0, x + 2.0, y + 2.0), max_iter=50)

    cut = Ctx.time(cuts, ctx.repeats(5, 1))
    dep = Ctx.time(deposits, ctx.repeats(5, 1))
    rel = Ctx.time(relaxes, ctx.repeats(5, 1))
    per_cut = cut["median_s"] / n
    per_dep = dep["median_s"] / (n // 10)
    per_rel = rel["median_s"] / (n // 10)
    # the mix of a dig-dump cycle: ~200 cut steps, one deposit, one relax
    mixed = (200 * per_cut + per_dep + per_rel) / 202
    return {
        "median_s": mixed,
        "ops_per_s": 1.0 / mixed,
        "cut_per_s": 1.0 / per_cut,
        "deposit_per_s": 1.0 / per_dep,
        "relax_4x4m_per_s": 1.0 / per_rel,
        "grid_cells": t.heights.size,
    }


@benchmark("lidar")
def lidar_scans(ctx: Ctx) -> dict[str, Any]:
    """One 20k-ray Mid-100-like scan against a 40 m site with a pile and a truck."""

    t = _site()
    truck = SimTruck("t1", TruckSpec(), Pose2D(2.0, -8.0, 0.0), ground_fn=t.height_at_xy)
    truck.deposit(truck.bed_pose().x, truck.bed_pose().y, 3.0, 35.0)
    cfg = LidarConfig(points_per_scan=20000)
    surface = SurfaceSampler(t, [truck])
    rot = sensor_rotation(0.01, math.radians(cfg.tilt_deg) + 0.02, -0.3)
    r_k = cfg.range_samples()
    rng = np.random.default_rng(0)
    origin = (-4.0, 0.0, 3.2)
    res = Ctx.time(lambda: scan(surface, origin, rot, cfg, rng, r_k), ctx.repeats(100, 10))
    pts = scan(surface, origin, rot, cfg, rng, r_k)
    return {
        **res,
        "scans_per_s": 1.0 / res["median_s"],
        "rays": cfg.rows * cfg.columns,
        "returns": len(pts),
        "goal_scans_per_s": 100,
    }


def _cycles(n: int, *, eager: bool, observe: bool) -> tuple[float, float]:
    world, m, truck = demo_world(seed=1, lidar=LidarConfig(eager=eager))
    sim_s = 0.0
    wall = 0.0
    for k in range(n):
        traj = cycle_trajectory(world, m, truck, swing_rad=0.3 * ((k % 3) - 1), depth_m=0.5)
        t0 = time.perf_counter()
        h = m.start_joint_trajectory(traj)
        start = world.time_s
        first = True
        while h.status.value == "RUNNING":
            world.advance(0.1)
            if observe:
                obs = m.observe()
                if first and obs.cloud is not None:  # the MRSP reads the scan once a cycle
                    _ = obs.cloud.points_map
                    first = False
        wall += time.perf_counter() - t0
        sim_s += world.time_s - start
    return sim_s, wall


@benchmark("sim_rtf")
def sim_rtf(ctx: Ctx) -> dict[str, Any]:
    n = 1 if ctx.quick else 3
    out: dict[str, Any] = {}
    for name, eager, observe in (
        ("rtf", True, True),
        ("rtf_lazy", False, True),
        ("rtf_physics", False, False),
    ):
        runs = [_cycles(n, eager=eager, observe=observe) for _ in range(ctx.repeats(3, 1))]
        factors = sorted(s / w for s, w in runs)
        out[name] = factors[len(factors) // 2]
        if name == "rtf":
            sim_s, wall = runs[len(runs) // 2]
            out["median_s"] = wall
            out["sim_s"] = sim_s
    out["cycles"] = n
    out["goal_rtf"] = 200
    return out
