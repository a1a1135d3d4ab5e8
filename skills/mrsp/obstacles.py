"""What the opening bucket could hit: LiDAR heights, a truck's rails and load, the fresh heap."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from base.geometry import FloatArray
from skills.heightmap import LocalHeightmap
from skills.machine_port import TruckBed
from skills.mrsp.region import neighbour_max

REPOSE_DEG = 35.0  # angle of repose of loose soil (field notes: 30-40 deg)
RAIL_WIDTH_M = 0.3


def with_fresh_heap(
    obstacle_fn: Callable[[FloatArray], FloatArray],
    drops_map: FloatArray,
    volume_m3: float,
    repose_deg: float = REPOSE_DEG,
    walls: float = 1.2,
) -> Callable[[FloatArray], FloatArray]:
    """``obstacle_fn`` plus the heap a load of ``volume_m3`` makes at each drop point (N, 2).

    The bucket keeps opening after the load leaves; its teeth must clear the heap it just made:
    a repose cone, made ``walls`` times higher because a bed's walls keep it from spreading.
    Query points must come in the drop points' order, ``len(drops)`` of them per call.
    """
    tan = math.tan(math.radians(repose_deg))
    radius = (3.0 * volume_m3 / (math.pi * tan)) ** (1.0 / 3.0)
    under = np.asarray(obstacle_fn(drops_map), float)
    under = np.where(np.isfinite(under), under, -np.inf)

    def heights(xy: FloatArray) -> FloatArray:
        d = np.hypot(xy[:, 0] - drops_map[:, 0], xy[:, 1] - drops_map[:, 1])
        cone = np.where(d <= radius, under + walls * tan * (radius - d), -np.inf)
        return np.maximum(np.asarray(obstacle_fn(xy), float), cone)

    return heights


def obstacle_heights(
    pts: FloatArray | None,
    truck: TruckBed | None = None,
    resolution_m: float = 0.2,
    unseen_z: float = -math.inf,
) -> Callable[[FloatArray], FloatArray]:
    """Map z of what the bucket could hit at map points: the highest LiDAR point within a cell
    of each query (``unseen_z`` where none was seen), and, for a truck, its rails along the bed's
    edges and, inside the bed, what ``unseen_bed_z`` allows where no point was seen."""
    grid = _top_grid(pts, resolution_m)
    unseen = unseen_bed_z(truck, pts) if truck is not None else -math.inf

    def heights(xy: FloatArray) -> FloatArray:
        out = np.full(len(xy), -np.inf)
        if grid is not None:
            hm, top = grid
            iu, iv, ok = hm.index_of(xy)
            out = np.where(ok, top[iv, iu], -np.inf)
        out = np.where(np.isfinite(out), out, unseen_z)
        if truck is not None:
            out = np.maximum(out, truck_surface(truck, xy, out, unseen))
        return out

    return heights


def _top_grid(
    pts: FloatArray | None, resolution_m: float
) -> tuple[LocalHeightmap, FloatArray] | None:
    """The points' per-cell maxima, each cell raised to its highest neighbour (None: no point)."""
    if pts is None or not len(pts):
        return None
    lo, hi = pts[:, :2].min(axis=0) - resolution_m, pts[:, :2].max(axis=0) + resolution_m
    hm = LocalHeightmap.from_points(
        pts, (lo[0], lo[1], hi[0], hi[1]), resolution_m, reduce="max", fill="none"
    )
    top = np.where(hm.counts > 0, hm.heights_m, -np.inf)
    return hm, np.maximum(top, neighbour_max(top))


def truck_surface(truck: TruckBed, xy: FloatArray, seen: FloatArray, unseen_z: float) -> FloatArray:
    """A truck's floor (or the load ``seen``, or ``unseen_z`` where unseen) and its rails."""
    local = truck.pose.to_local(xy)
    au, av = np.abs(local[:, 0]), np.abs(local[:, 1])
    hl, hw, rail = truck.length_m / 2, truck.width_m / 2, RAIL_WIDTH_M
    inside = (au <= hl) & (av <= hw)
    on_rails = (au <= hl + rail) & (av <= hw + rail) & ~((au <= hl - rail) & (av <= hw - rail))
    inner = np.where(np.isfinite(seen), seen, unseen_z)
    out = np.where(inside, np.maximum(inner, truck.floor_z_m), -np.inf)
    return np.where(on_rails, np.maximum(out, truck.rail_z_m), out)


def unseen_bed_z(truck: TruckBed, pts: FloatArray | None) -> float:
    """What a bed cell the LiDAR does not see may hold: up to the rails, or to the highest load
    seen, if higher. From a cab about as high as the rails the floor is hidden behind the near
    rail, while anything heaped above the rails is in view."""
    if pts is None or not len(pts):
        return truck.rail_z_m
    local = truck.pose.to_local(pts[:, :2])
    inside = (np.abs(local[:, 0]) <= truck.length_m / 2) & (
        np.abs(local[:, 1]) <= truck.width_m / 2
    )
    seen = pts[inside, 2]
    seen = seen[seen <= truck.rail_z_m + 3.0]
    return max(truck.rail_z_m, float(seen.max())) if len(seen) else truck.rail_z_m
