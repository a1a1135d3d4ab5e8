"""Truck-dump mode (paper 4.1.3): the lowest spot of the bed the load can land on, reachable."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from base.errors import PlanningError
from base.geometry import FloatArray
from base.tasks import DumpMode
from skills.catalogue import MachineModel
from skills.machine_port import BasePose, TruckBed
from skills.mrsp.dump_geometry import (
    DUMP_WHY,
    DumpTarget,
    lowest_dump_height,
    make_target,
    pins_for_drops,
    release_span,
    sweep_clearance_z,
)
from skills.mrsp.frames import level_to_map, map_to_level
from skills.mrsp.obstacles import obstacle_heights, with_fresh_heap
from skills.mrsp.options import MrspOptions


def bed_spots(truck: TruckBed, rail_margin_m: float, step_m: float) -> FloatArray:
    """Candidate drop spots (N, 2) in the bed frame, clear of the rails by ``rail_margin_m``."""
    hl, hw = truck.length_m / 2 - rail_margin_m, truck.width_m / 2 - rail_margin_m
    if hl <= 0 or hw <= 0:
        raise PlanningError(
            f"truck '{truck.truck_id}': its bed ({truck.length_m:.2f} x "
            f"{truck.width_m:.2f} m) has no room clear of the rails by "
            f"{rail_margin_m:.2f} m"
        )
    us = np.linspace(-hl, hl, max(1, math.floor(2 * hl / step_m) + 1))
    vs = np.linspace(-hw, hw, max(1, math.floor(2 * hw / step_m) + 1))
    uu, vv = np.meshgrid(us, vs)
    return np.stack([uu.ravel(), vv.ravel()], axis=1)


def bed_load_heights(
    truck: TruckBed, pts: FloatArray | None, spots: FloatArray, window_m: float
) -> FloatArray:
    """Load surface (map z) around each spot: the highest bed point within ``window_m``.

    Spots with no point near them take the highest seen load (or the floor, if the bed shows no
    point at all): an unseen corner is never taken for the lowest.
    """
    if pts is None or not len(pts):
        return np.full(len(spots), truck.floor_z_m)
    local = truck.pose.to_local(pts[:, :2])
    inside = (
        (np.abs(local[:, 0]) <= truck.length_m / 2)
        & (np.abs(local[:, 1]) <= truck.width_m / 2)
        & (pts[:, 2] >= truck.floor_z_m - 0.3)
        & (pts[:, 2] <= truck.rail_z_m + 3.0)
    )
    if not inside.any():
        return np.full(len(spots), truck.floor_z_m)
    lp, z = local[inside], pts[inside, 2]
    d = np.hypot(lp[None, :, 0] - spots[:, None, 0], lp[None, :, 1] - spots[:, None, 1])
    h = np.where(d <= window_m, z[None, :], -np.inf).max(axis=1)
    return np.where(np.isfinite(h), h, max(float(z.max()), truck.floor_z_m))


def in_bed(
    truck: TruckBed, base: BasePose, pts_level_xy: FloatArray, margin: float
) -> NDArray[np.bool_]:
    """Which level-frame points lie in the bed, ``margin`` inside its rails."""
    m = level_to_map(base, np.column_stack([pts_level_xy, np.zeros(len(pts_level_xy))]))
    local = truck.pose.to_local(m[:, :2])
    return (np.abs(local[:, 0]) <= truck.length_m / 2 - margin + 1e-9) & (
        np.abs(local[:, 1]) <= truck.width_m / 2 - margin + 1e-9
    )


def truck_target(
    base: BasePose,
    model: MachineModel,
    pts: FloatArray | None,
    truck: TruckBed,
    opts: MrspOptions,
) -> DumpTarget:
    """The lowest bed spot whose whole release span lands in the bed and that the arm can open
    over, clear of rails, load and the fresh heap; among equals the one nearest the centre."""
    rail_margin_m, margin_m = opts.rail_margin_m, opts.dump_margin_m
    spots = bed_spots(truck, rail_margin_m, opts.spot_step_m)
    heights = bed_load_heights(truck, pts, spots, 0.5 * model.bucket_width_m)
    drops = map_to_level(base, np.column_stack([truck.pose.to_map(spots), heights]))[:, :2]
    pins_xy = pins_for_drops(model, drops)
    near_end, far_end = release_span(model, pins_xy)
    inside = in_bed(truck, base, near_end, rail_margin_m) & in_bed(
        truck, base, far_end, rail_margin_m
    )
    obstacles = with_fresh_heap(
        obstacle_heights(pts, truck), truck.pose.to_map(spots), model.bucket_heaped_m3
    )
    z_min = np.maximum(
        sweep_clearance_z(model, base, pins_xy, obstacles, margin_m),
        truck.rail_z_m + margin_m - base.z,
    )
    z = np.where(inside, lowest_dump_height(model, pins_xy, z_min), np.nan)
    ok = np.isfinite(z)
    if not ok.any():
        raise _unreachable(base, truck, inside, rail_margin_m)
    # lowest load first; among equals the one nearest the bed centre spreads the load evenly
    i = int(np.lexsort((np.hypot(spots[:, 0], spots[:, 1]), np.round(heights, 2), ~ok))[0])
    pin = np.array([*pins_xy[i], z[i]])
    return make_target(
        DumpMode.TRUCK,
        base,
        model,
        pin,
        drops[i],
        pts=pts,
        margin_m=margin_m,
        truck=truck,
        spot_m=float(heights[i]),
    )


def _unreachable(
    base: BasePose, truck: TruckBed, inside: NDArray[np.bool_], rail_margin_m: float
) -> PlanningError:
    d = math.hypot(*map_to_level(base, np.array([[truck.pose.x, truck.pose.y, 0.0]]))[0, :2])
    if inside.any():
        why = DUMP_WHY
    else:
        why = f"the load would not land clear of the rails by {rail_margin_m:.2f} m from any spot"
    return PlanningError(
        f"truck '{truck.truck_id}': no spot of its bed ({d:.1f} m from the "
        f"swing axis, rails at {truck.rail_z_m:.2f} m) is reachable: {why}"
    )
