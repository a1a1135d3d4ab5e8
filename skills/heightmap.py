"""Local heightmaps built from LiDAR points: the terrain estimate the MRSP plans on.

A ``LocalHeightmap`` is a regular grid in the axes of some ``frame`` (a ``Pose2D`` in the map:
``u`` along its heading, ``v`` to its left); the map-aligned grid is the identity frame. Each
cell holds the maximum (or the mean) map height of the points falling in it. Cells without
points are filled from their neighbours by repeated dilation with the *highest* neighbour, so a
hole is never lower than the terrain around it: that over-estimates soil (a bucket plan errs
towards under-filling, never towards overload) and errs towards collisions the checker can see.
Non-finite points are dropped at the door and counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.errors import PlanningError
from base.geometry import FloatArray, Pose2D
from base.grid import GridGeometry
from base.regions import LocalRegion
from skills.machine_port import PointCloud

Reduce = Literal["max", "mean"]
Fill = Literal["max", "min", "mean", "repose", "none"]
Bounds = tuple[float, float, float, float]  # u_min, v_min, u_max, v_max in the frame
IDENTITY = Pose2D(0.0, 0.0, 0.0)


def finite_points(points: ArrayLike | PointCloud) -> tuple[FloatArray, int]:
    """The (N, 3) rows whose coordinates are all finite, and how many rows were dropped.

    A ``PointCloud``'s own ``dropped_invalid`` (points removed upstream) is added to the count.
    """
    upstream = 0
    if isinstance(points, PointCloud):
        upstream = int(points.dropped_invalid)
        points = points.points_map
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return np.zeros((0, 3)), upstream
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise PlanningError(
            f"a point cloud must be an (N, 3) array of x, y, z, got shape {pts.shape}"
        )
    xyz = pts[:, :3]
    if np.isfinite(xyz).all():  # the common case: one cheap pass, no copy
        return xyz, upstream
    ok = np.isfinite(xyz).all(axis=1)
    return xyz[ok], upstream + int((~ok).sum())


@dataclass(frozen=True, eq=False)
class LocalHeightmap:
    """Heights (map z) on a grid in ``frame``; ``heights_m[iv, iu]`` is cell (iu, iv)."""

    frame: Pose2D
    grid: GridGeometry  # in the frame's (u, v) axes
    heights_m: FloatArray  # (nv, nu); NaN only where filling could not reach
    counts: NDArray[np.int64]  # points per cell (0 = filled, not observed)
    n_points: int  # finite points binned into the grid
    dropped_invalid: int  # non-finite points dropped

    @staticmethod
    def from_points(
        points_map: ArrayLike | PointCloud,
        region_or_bounds: LocalRegion | Bounds,
        resolution_m: float = 0.2,
        *,
        frame: Pose2D | None = None,
        reduce: Reduce = "max",
        fill: Fill = "max",
        margin_m: float = 0.0,
        fill_radius_m: float | None = None,
        repose_deg: float = 35.0,
    ) -> LocalHeightmap:
        """Bin ``points_map`` (N, 3) over a region's bounding box (or explicit frame bounds).

        Holes are filled (``fill``) up to ``fill_radius_m`` from an observed cell (all of them
        when None); cells farther from any point stay NaN: unknown, not guessed. ``"repose"``
        fills a hole with the surface falling away from the seen cells at ``repose_deg``, the
        steepest a heap stands: the lowest the unseen soil can be (see ``fill_holes_repose``).
        """
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise PlanningError(
                f"heightmap resolution must be a positive number of metres, got {resolution_m}"
            )
        frame = frame or IDENTITY
        pts, dropped = finite_points(points_map)
        grid = _grid(_bounds(region_or_bounds, frame, margin_m), resolution_m)
        local = frame.to_local(pts[:, :2]) if len(pts) else np.zeros((0, 2))
        iv, iu = grid.cell_of(local)
        inside = grid.in_grid(iv, iu)
        nv, nu = grid.shape
        heights, counts = _reduce(iv[inside] * nu + iu[inside], pts[inside, 2], nu * nv, reduce)
        passes = None if fill_radius_m is None else math.floor(fill_radius_m / resolution_m)
        tan_repose = math.tan(math.radians(repose_deg))
        heights = _filled(heights.reshape(nv, nu), fill, resolution_m, tan_repose, passes)
        return LocalHeightmap(
            frame, grid, heights, counts.reshape(nv, nu), int(inside.sum()), dropped
        )

    # -- geometry of the grid ---------------------------------------------------------------

    @property
    def u0_m(self) -> float:
        """Frame u of the outer corner of cell (0, 0)."""
        return self.grid.origin_xy[0]

    @property
    def v0_m(self) -> float:
        return self.grid.origin_xy[1]

    @property
    def resolution_m(self) -> float:
        return self.grid.resolution_m

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    @property
    def cell_area_m2(self) -> float:
        return self.grid.cell_area_m2

    @property
    def observed(self) -> NDArray[np.bool_]:
        return self.counts > 0

    def centres_map(self) -> FloatArray:
        """Cell centres in the map frame, (nv, nu, 2)."""
        return self.frame.to_map(self.grid.centres())

    def index_of(
        self, points_map: ArrayLike
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """Cell indices (iu, iv) of map points (N, 2+) and whether each falls in the grid."""
        local = self.frame.to_local(np.asarray(points_map, dtype=float)[..., :2])
        iv, iu = self.grid.cell_of(local)
        nv, nu = self.shape
        ok = self.grid.in_grid(iv, iu)
        return np.clip(iu, 0, nu - 1), np.clip(iv, 0, nv - 1), ok

    # -- queries ------------------------------------------------------------------------------

    def height_at(self, points_map: ArrayLike) -> FloatArray:
        """Height of the cell under each map point (N, 2+); NaN outside the grid."""
        iu, iv, ok = self.index_of(points_map)
        return np.where(ok, self.heights_m[iv, iu], np.nan)

    def region_mask(self, region: LocalRegion) -> NDArray[np.bool_]:
        """Cells whose centre lies in ``region``."""
        nv, nu = self.shape
        return region.contains(self.centres_map().reshape(-1, 2)).reshape(nv, nu)

    def highest(self, mask: NDArray[np.bool_] | None = None) -> float:
        h = self._masked(mask)
        return float(np.max(h)) if h.size else math.nan

    def mean(self, mask: NDArray[np.bool_] | None = None) -> float:
        """Area-weighted mean height (each cell counts once, however many points it has)."""
        h = self._masked(mask)
        return float(np.mean(h)) if h.size else math.nan

    def volume_above(self, z_m: float, mask: NDArray[np.bool_] | None = None) -> float:
        """Soil volume (m^3) above height ``z_m`` in the (masked) cells."""
        h = self._masked(mask)
        return float(np.clip(h - z_m, 0.0, None).sum() * self.cell_area_m2)

    def _masked(self, mask: NDArray[np.bool_] | None) -> FloatArray:
        h = self.heights_m if mask is None else self.heights_m[mask]
        return h[np.isfinite(h)]


def _bounds(region_or_bounds: LocalRegion | Bounds, frame: Pose2D, margin_m: float) -> Bounds:
    if isinstance(region_or_bounds, LocalRegion):
        poly = frame.to_local(np.asarray(region_or_bounds.polygon_map, dtype=float))
        if len(poly) == 0:
            raise PlanningError("the region's outline is empty (clipped away by its zone)")
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        b = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    else:
        b = tuple(float(v) for v in region_or_bounds)  # type: ignore[assignment]
        if len(b) != 4 or not all(math.isfinite(v) for v in b) or b[2] <= b[0] or b[3] <= b[1]:
            raise PlanningError(
                f"heightmap bounds must be finite (u_min, v_min, u_max, v_max) "
                f"with max > min, got {region_or_bounds!r}"
            )
    return (b[0] - margin_m, b[1] - margin_m, b[2] + margin_m, b[3] + margin_m)


def _grid(bounds: Bounds, resolution_m: float) -> GridGeometry:
    """The grid of ``resolution_m`` cells from (u_min, v_min) that covers ``bounds``."""
    u_min, v_min, u_max, v_max = bounds
    nu = max(1, math.ceil((u_max - u_min) / resolution_m - 1e-9))
    nv = max(1, math.ceil((v_max - v_min) / resolution_m - 1e-9))
    return GridGeometry((u_min, v_min), resolution_m, (nv, nu))


def _filled(
    heights: FloatArray, fill: Fill, resolution_m: float, tan_repose: float, passes: int | None
) -> FloatArray:
    if fill == "repose":
        return fill_holes_repose(heights, resolution_m, tan_repose, passes)
    if fill != "none":
        return fill_holes(heights, fill, passes)
    return heights


def _reduce(
    flat: NDArray[np.int64], z: FloatArray, n_cells: int, reduce: Reduce
) -> tuple[FloatArray, NDArray[np.int64]]:
    counts = np.bincount(flat, minlength=n_cells).astype(np.int64)
    if reduce == "mean":
        sums = np.bincount(flat, weights=z, minlength=n_cells)
        with np.errstate(invalid="ignore", divide="ignore"):
            heights = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
        return heights, counts
    if reduce != "max":
        raise PlanningError(f"heightmap reduce must be 'max' or 'mean', got {reduce!r}")
    heights = np.full(n_cells, -np.inf)
    np.maximum.at(heights, flat, z)
    heights[counts == 0] = np.nan
    return heights, counts


def fill_holes(
    heights: FloatArray, how: Literal["max", "min", "mean"] = "max", max_passes: int | None = None
) -> FloatArray:
    """Fill NaN cells from their filled 8 neighbours (highest, lowest or mean), pass by pass."""
    h = heights.copy()
    missing = ~np.isfinite(h)
    passes = max_passes if max_passes is not None else sum(h.shape)
    nv, nu = h.shape
    for _ in range(passes):
        if not missing.any() or missing.all():
            break
        known = ~missing
        padded = np.pad(np.where(missing, np.nan, h), 1, constant_values=np.nan)
        stack = np.stack(
            [
                padded[dv : dv + nv, du : du + nu]
                for dv in (0, 1, 2)
                for du in (0, 1, 2)
                if dv != 1 or du != 1
            ]
        )
        seen = np.isfinite(stack)
        grow = missing & seen.any(axis=0)
        if how == "max":
            val = np.where(seen, stack, -np.inf).max(axis=0)
        elif how == "min":
            val = np.where(seen, stack, np.inf).min(axis=0)
        else:
            val = np.where(seen, stack, 0.0).sum(axis=0) / np.maximum(seen.sum(axis=0), 1)
        h[grow] = val[grow]
        missing = ~(known | grow)
    h[missing] = np.nan
    return h


def fill_holes_repose(
    heights: FloatArray, resolution_m: float, tan_repose: float, max_passes: int | None = None
) -> FloatArray:
    """Fill NaN cells with the highest cone ``h_seen - tan_repose * distance`` over seen cells.

    Soil cannot stand steeper than its angle of repose, so a heap's shadow (what the LiDAR does
    not see behind a crest) is at least this high: the estimate never invents soil and, for a
    natural heap, finds most of it. Distances are chamfer distances (8-neighbour steps).
    """
    h = heights.copy()
    seen = np.isfinite(h)
    if seen.all() or not seen.any():
        return h
    nv, nu = h.shape
    passes = max_passes if max_passes is not None else sum(h.shape)
    cur = np.where(seen, h, -np.inf)
    steps = [
        (dv, du, tan_repose * resolution_m * math.hypot(dv - 1, du - 1))
        for dv in (0, 1, 2)
        for du in (0, 1, 2)
        if dv != 1 or du != 1
    ]
    reached = seen.copy()
    for _ in range(passes):
        padded = np.pad(cur, 1, constant_values=-np.inf)
        best = cur.copy()
        for dv, du, drop in steps:
            np.maximum(best, padded[dv : dv + nv, du : du + nu] - drop, out=best)
        best[seen] = h[seen]
        grew = np.isfinite(best) & ~reached
        changed = (best > cur + 1e-12).any()
        cur = best
        reached |= grew
        if not changed:
            break
    out = np.where(reached, cur, np.nan)
    out[seen] = h[seen]
    return out
