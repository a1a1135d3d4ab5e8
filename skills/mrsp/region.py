"""What the LiDAR shows of a sub-task region: the paper's h and a (section 4.1.4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from base.errors import PlanningError
from base.geometry import FloatArray
from base.regions import LocalRegion
from skills.heightmap import LocalHeightmap, finite_points
from skills.machine_port import PointCloud


@dataclass(frozen=True)
class RegionState:
    """Heights of the material in a sub-task region (paper 4.1.4's h and a)."""

    highest_m: float
    average_m: float
    n_points: int
    dropped_invalid: int
    highest_xy_map: tuple[float, float] = (math.nan, math.nan)
    coverage: float = math.nan  # share of the region's 0.1 m cells the points saw


def region_points(
    points_map: ArrayLike | PointCloud, region: LocalRegion
) -> tuple[FloatArray, int]:
    """Finite points inside ``region`` and how many non-finite points were dropped.

    Raises ``PlanningError`` for an empty cloud or a region no point falls in.
    """
    pts, dropped = finite_points(points_map)
    if len(pts) == 0:
        extra = f" ({dropped} non-finite points dropped)" if dropped else ""
        raise PlanningError(f"the point cloud is empty{extra}: nothing to plan the region on")
    poly = np.asarray(region.polygon_map, dtype=float)
    if len(poly):
        lo, hi = poly.min(axis=0) - 1e-6, poly.max(axis=0) + 1e-6
        box = (
            (pts[:, 0] >= lo[0])
            & (pts[:, 0] <= hi[0])
            & (pts[:, 1] >= lo[1])
            & (pts[:, 1] <= hi[1])
        )
        pts = pts[box]
    inside = pts[region.contains(pts)] if len(pts) else pts
    if len(inside) == 0:
        raise PlanningError(
            f"no LiDAR point falls in the sub-task region (centre "
            f"{region.centroid_map[0]:.1f}, {region.centroid_map[1]:.1f}); "
            f"the region is occluded or outside the scan"
        )
    return inside, dropped


def region_state(
    points_map: ArrayLike | PointCloud, region: LocalRegion, *, resolution_m: float = 0.1
) -> RegionState:
    """Highest and area-average height of the material in ``region`` (paper 4.1.4's h and a).

    ``h`` is the highest point (per-cell maxima), except that no cell may stand above its
    highest neighbour: a lone spike (dust, a bird) is not a heap, while a ridge one cell wide
    (what a bucket strip leaves at its edge) still counts. ``a`` is the mean over observed cells
    of their mean height: each cell weighs its area, not its point count, which LiDAR makes
    uneven.
    """
    inside, dropped = region_points(points_map, region)
    hm = LocalHeightmap.from_points(inside, region, resolution_m, reduce="max", fill="none")
    mean = LocalHeightmap.from_points(inside, region, resolution_m, reduce="mean", fill="none")
    seen = hm.counts > 0
    top = np.where(seen, hm.heights_m, -np.inf)
    h = np.minimum(top, neighbour_max(top))
    if not np.isfinite(h).any():  # a single observed cell: nothing to compare it with
        h = top
    iv, iu = np.unravel_index(int(np.argmax(h)), h.shape)
    centre = hm.frame.to_map(
        np.array([[hm.u0_m + (iu + 0.5) * hm.resolution_m, hm.v0_m + (iv + 0.5) * hm.resolution_m]])
    )[0]
    cells = hm.region_mask(region)
    coverage = float((seen & cells).sum() / max(int(cells.sum()), 1))
    return RegionState(
        float(h[iv, iu]),
        float(mean.heights_m[seen].mean()),
        len(inside),
        dropped,
        (float(centre[0]), float(centre[1])),
        min(coverage, 1.0),
    )


def neighbour_max(grid: FloatArray) -> FloatArray:
    """Highest of the 8 neighbours of every cell (-inf outside the grid)."""
    nv, nu = grid.shape
    p = np.pad(grid, 1, constant_values=-np.inf)
    out = np.full_like(grid, -np.inf)
    for dv in (0, 1, 2):
        for du in (0, 1, 2):
            if dv != 1 or du != 1:
                np.maximum(out, p[dv : dv + nv, du : du + nu], out=out)
    return out
