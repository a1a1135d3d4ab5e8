"""The geometry of a regular grid of square cells, shared by every grid in digsite.

The terrain (``sim.terrain``), the local heightmap (``skills.heightmap``), the occupancy grid
(``skills.occupancy``) and the terrain memory (``skills.terrain_memory``) all lay cells the same
way: cell ``(i, j)`` (row ``i`` along y, column ``j`` along x, arrays ``(ny, nx)``) covers
``origin + (j, i) * resolution`` to one resolution further, its centre half a cell in. For the
local heightmap x, y are the axes (u, v) of its frame. Indices from coordinates are floored, so
a point on a cell edge belongs to the cell above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class GridGeometry:
    """Where the cells of an ``(ny, nx)`` grid lie: origin (outer corner of cell (0, 0)),
    resolution and shape."""

    origin_xy: tuple[float, float]
    resolution_m: float
    shape: tuple[int, int]  # (ny rows along y, nx columns along x)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise ValueError(f"grid resolution must be positive, got {self.resolution_m}")
        ny, nx = self.shape
        object.__setattr__(self, "origin_xy", (float(self.origin_xy[0]), float(self.origin_xy[1])))
        object.__setattr__(self, "resolution_m", float(self.resolution_m))
        object.__setattr__(self, "shape", (int(ny), int(nx)))

    @property
    def cell_area_m2(self) -> float:
        return self.resolution_m * self.resolution_m

    @property
    def size_m(self) -> tuple[float, float]:
        """(x extent, y extent)."""
        ny, nx = self.shape
        return nx * self.resolution_m, ny * self.resolution_m

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the grid's outer edges."""
        ny, nx = self.shape
        x0, y0 = self.origin_xy
        return x0, y0, x0 + nx * self.resolution_m, y0 + ny * self.resolution_m

    def axes(
        self, rows: slice = slice(None), cols: slice = slice(None)
    ) -> tuple[FloatArray, FloatArray]:
        """Cell-centre x of the columns ``cols`` and y of the rows ``rows``."""
        ny, nx = self.shape
        r = self.resolution_m
        xs, ys = range(nx)[cols], range(ny)[rows]
        cx = self.origin_xy[0] + (np.arange(xs.start, xs.stop) + 0.5) * r
        cy = self.origin_xy[1] + (np.arange(ys.start, ys.stop) + 0.5) * r
        return cx.astype(np.float64), cy.astype(np.float64)

    def centres(self, rows: slice = slice(None), cols: slice = slice(None)) -> FloatArray:
        """Cell centres (x, y) of the window, (rows, cols, 2)."""
        cx, cy = self.axes(rows, cols)
        gx, gy = np.meshgrid(cx, cy)
        return np.stack([gx, gy], axis=-1)

    def cell_of(self, xy: ArrayLike) -> tuple[IntArray, IntArray]:
        """(row, column) of the cells holding points ``xy`` (..., 2+); may be out of the grid."""
        p = np.asarray(xy, dtype=float)
        ix = np.floor((p[..., 0] - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        iy = np.floor((p[..., 1] - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        return iy, ix

    def in_grid(self, iy: IntArray, ix: IntArray) -> NDArray[np.bool_]:
        """Which (row, column) indices lie in the grid."""
        ny, nx = self.shape
        return (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)

    def contains(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """Which points (..., 2+) lie in the grid's bounds (edges included)."""
        p = np.asarray(xy, dtype=float)
        x0, y0, x1, y1 = self.bounds
        return (p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0) & (p[..., 1] <= y1)

    def window(self, x_min: float, y_min: float, x_max: float, y_max: float) -> tuple[slice, slice]:
        """Row and column slices of the cells whose centres lie in the box (may be empty)."""
        ny, nx = self.shape
        r = self.resolution_m
        x0, y0 = self.origin_xy
        ix0 = max(0, math.ceil((x_min - x0) / r - 0.5))
        ix1 = min(nx - 1, math.floor((x_max - x0) / r - 0.5))
        iy0 = max(0, math.ceil((y_min - y0) / r - 0.5))
        iy1 = min(ny - 1, math.floor((y_max - y0) / r - 0.5))
        return slice(iy0, max(iy0, iy1 + 1)), slice(ix0, max(ix0, ix1 + 1))
