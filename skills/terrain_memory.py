"""What the excavator knows of the ground in its task zone, fused from two sensors.

A cab-mounted LiDAR cannot see the floor of a deep, narrow cut (the near wall hides it, as it
hides the far part of a 2 m deep trench from a machine standing 6 m back). Real autonomous
excavators therefore keep a terrain map that the bucket updates too: wherever the teeth swept
while digging, the ground can be no higher than the teeth. ``TerrainMemory`` keeps one height
per cell over the zone:

* ``integrate(points)``: cells the LiDAR sees now take the highest point in them (the latest
  scan wins), except that a cell the bucket has carved never reads higher than the carve: soil
  only comes back into a cut where it is dumped, and dumps go outside the zone, while a LiDAR
  hit on a cut's wall face lands centimetres inside the cut and would read as a ridge;
* ``carve(teeth_path, width_m, volume_m3)``: cells under the teeth's swept strip drop to the
  teeth height, in path order, until the carved volume reaches what the bucket holds (a full
  bucket stops taking soil, so the rest of its path carved nothing); cells never seen take the
  teeth height too (an upper bound);
* ``points()``: the known cells as (x, y, z) points, which the MRSP takes like a LiDAR scan.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.geometry import points_in_polygon
from base.grid import GridGeometry

FloatArray = NDArray[np.float64]
# LiDAR noise a carved cell may read above its carve
CARVE_TOLERANCE_M = 0.05


class TerrainMemory:
    def __init__(
        self, polygon_map: ArrayLike, *, resolution_m: float = 0.1, margin_m: float = 0.5
    ) -> None:
        poly = np.asarray(polygon_map, dtype=float)
        lo = poly.min(axis=0) - margin_m
        hi = poly.max(axis=0) + margin_m
        res = float(resolution_m)
        shape = (math.ceil((hi[1] - lo[1]) / res), math.ceil((hi[0] - lo[0]) / res))
        self.grid = GridGeometry((lo[0], lo[1]), res, shape)
        self.heights = np.full(shape, np.nan)
        self.carved = np.full(shape, np.inf)  # lowest height the bucket cut each cell to
        self.centres = self.grid.centres()
        self.inside = points_in_polygon(self.centres.reshape(-1, 2), poly, tol_m=margin_m).reshape(
            shape
        )

    @property
    def res(self) -> float:
        return self.grid.resolution_m

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    def _cells(
        self, xy: FloatArray
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        iy, ix = self.grid.cell_of(xy)
        ok = self.grid.in_grid(iy, ix)
        ok[ok] &= self.inside[iy[ok], ix[ok]]
        return iy, ix, ok

    def integrate(self, points_map: ArrayLike, origin_xy: ArrayLike | None = None) -> int:
        """Take the cells the scan sees; returns how many cells it updated.

        With the sensor's ``origin_xy``, each point counts half a cell further along its ray:
        a hit on a wall facing the sensor then lands in the cell behind the face (the block the
        wall belongs to), not in the floor cell in front of it, while a hit on a floor or a top
        moves by only half a cell.
        """
        pts = np.asarray(points_map, dtype=float).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if origin_xy is not None and len(pts):
            ray = pts[:, :2] - np.asarray(origin_xy, dtype=float)[None, :2]
            norm = np.hypot(ray[:, 0], ray[:, 1])
            pts = pts.copy()
            pts[:, :2] += ray * (0.5 * self.res / np.maximum(norm, 1e-9))[:, None]
        iy, ix, ok = self._cells(pts)
        if not ok.any():
            return 0
        top = np.full(self.shape, -np.inf)
        np.maximum.at(top, (iy[ok], ix[ok]), pts[ok, 2])
        seen = np.isfinite(top)
        self.heights[seen] = np.minimum(top[seen], self.carved[seen] + CARVE_TOLERANCE_M)
        return int(seen.sum())

    def carve(self, teeth_map: ArrayLike, width_m: float, volume_m3: float | None = None) -> float:
        """Lower the cells under the teeth's path (T, 3), in order, to the teeth height, until
        ``volume_m3`` has been carved (None: the whole path). Returns the carved volume.

        Each step of the path sweeps the horizontal strip ``width_m`` wide centred on it, the
        teeth height interpolated along it: the simulator's cut model (docs/soil-model.md).
        """
        path = _densify(np.asarray(teeth_map, dtype=float).reshape(-1, 3), self.res)
        cell_area = self.res * self.res
        limit = math.inf if volume_m3 is None else max(0.0, float(volume_m3))
        carved = 0.0
        for a, b in itertools.pairwise(path):
            window = self._strip(a, b, width_m / 2.0)
            if window is None:
                continue
            sl, under, z, v = window
            h, carved_cells = self.heights[sl], self.carved[sl]
            unseen = under & ~np.isfinite(h)
            h[unseen] = z[unseen]
            # only cells well inside the strip are surely cut (the actual path may differ from
            # the planned one by centimetres): only they cap later LiDAR readings
            sure = under & (np.abs(v) <= width_m / 2.0 - self.res / 2.0)
            np.minimum(carved_cells, np.where(sure, z, np.inf), out=carved_cells)
            above = under & (h > z)
            if not above.any():
                continue
            take = float((h[above] - z[above]).sum()) * cell_area
            if carved + take > limit:
                frac = (limit - carved) / take
                h[above] -= frac * (h[above] - z[above])
                # a partial pass: the carve bound is where the ground now is
                partial = above & sure
                carved_cells[partial] = h[partial]
                return limit
            h[above] = z[above]
            carved += take
        return carved

    def _strip(
        self, a: FloatArray, b: FloatArray, half_w: float
    ) -> tuple[tuple[slice, slice], NDArray[np.bool_], FloatArray, FloatArray] | None:
        d = b[:2] - a[:2]
        length = math.hypot(d[0], d[1])
        if length < 1e-9:
            return None
        lo = np.minimum(a[:2], b[:2]) - half_w
        hi = np.maximum(a[:2], b[:2]) + half_w
        (x0, y0), res = self.grid.origin_xy, self.res
        i0 = max(0, int((lo[1] - y0) / res))
        i1 = min(self.shape[0], int((hi[1] - y0) / res) + 1)
        j0 = max(0, int((lo[0] - x0) / res))
        j1 = min(self.shape[1], int((hi[0] - x0) / res) + 1)
        if i0 >= i1 or j0 >= j1:
            return None
        sl = (slice(i0, i1), slice(j0, j1))
        rel = self.centres[sl] - a[:2]
        u = (rel[..., 0] * d[0] + rel[..., 1] * d[1]) / length
        v = (rel[..., 1] * d[0] - rel[..., 0] * d[1]) / length
        under = (u >= 0.0) & (u < length) & (np.abs(v) <= half_w) & self.inside[sl]
        z = a[2] + (b[2] - a[2]) * np.clip(u / length, 0.0, 1.0)
        return sl, under, z, v

    def points(self) -> FloatArray:
        """Known cells as (N, 3) points (cell centres at their heights)."""
        known = np.isfinite(self.heights)
        return np.column_stack([self.centres[known], self.heights[known]])

    @property
    def known_fraction(self) -> float:
        inside = self.inside.sum()
        return float((np.isfinite(self.heights) & self.inside).sum() / inside) if inside else 0.0


def _densify(path: FloatArray, step_m: float) -> FloatArray:
    """The path with extra points so no step is longer than ``step_m`` (carving keeps order)."""
    if len(path) < 2:
        return path
    seg = np.diff(path, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step_m).astype(int))
    if (n == 1).all():
        return path
    parts = [path[:1]]
    for a, d, k in zip(path[:-1], seg, n, strict=True):
        parts.append(a + (np.arange(1, k + 1) / k)[:, None] * d)
    return np.concatenate(parts)
