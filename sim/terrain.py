"""The site's terrain: a heightmap with the original/design surface beside it and a hard layer.

Cells are square (``resolution_m``, default 0.1 m); cell ``(iy, ix)`` has its centre at
``origin_xy + ((ix + 0.5) res, (iy + 0.5) res)`` and arrays are ``(ny, nx)``, row ``iy`` along y.
Heights are map z in metres. Soil is in bank cubic metres everywhere (no swell), so volumes
moved by ``cut_strip`` / ``deposit`` / ``relax`` add up exactly; see ``docs/soil-model.md``.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.errors import SimulationError
from base.geometry import Pose2D, points_in_polygon, wrap_angles
from base.grid import GridGeometry
from sim import soil_ops

if TYPE_CHECKING:
    from base.regions import LocalRegion

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class RegionStats:
    """Heights inside a region: the paper's highest point h and average height a (section 4.1.4)."""

    max_m: float  # NaN when the region holds no cell
    mean_m: float
    volume_above_m3: float  # soil above the reference height
    area_m2: float
    cells: int


class Terrain:
    """A heightmap over the site with the design surface (``ground``) and an optional hard layer."""

    def __init__(
        self,
        heights: ArrayLike,
        *,
        origin_xy: tuple[float, float] = (0.0, 0.0),
        resolution_m: float = 0.1,
        ground: ArrayLike | None = None,
        hard_z: ArrayLike | None = None,
    ) -> None:
        h = np.array(heights, dtype=np.float64, order="C")
        if h.ndim != 2 or min(h.shape) < 2:
            raise SimulationError(
                f"terrain heights must be a 2-D array of at least 2 x 2 cells, got shape {h.shape}"
            )
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise SimulationError(f"terrain resolution must be positive, got {resolution_m}")
        if not np.isfinite(h).all():
            raise SimulationError("terrain heights must be finite")
        self.heights = h
        self.ground = h.copy() if ground is None else np.array(ground, dtype=np.float64)
        self.hard_z: FloatArray | None = None if hard_z is None else np.array(hard_z, float)
        for name, arr in (("ground", self.ground), ("hard_z", self.hard_z)):
            if arr is not None and arr.shape != h.shape:
                raise SimulationError(f"terrain {name} has shape {arr.shape}, heights {h.shape}")
        self.grid = GridGeometry(origin_xy, resolution_m, h.shape)
        self.version = 0
        self._listeners: list[Callable[[slice, slice], None]] = []

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def flat(
        cls,
        x0: float,
        y0: float,
        width_m: float,
        length_m: float,
        resolution_m: float = 0.1,
        height_m: float = 0.0,
    ) -> Terrain:
        """A level site ``width_m`` along x by ``length_m`` along y from corner (x0, y0)."""
        nx = max(2, round(width_m / resolution_m))
        ny = max(2, round(length_m / resolution_m))
        return cls(
            np.full((ny, nx), float(height_m)), origin_xy=(x0, y0), resolution_m=resolution_m
        )

    def copy(self) -> Terrain:
        return Terrain(
            self.heights,
            origin_xy=self.origin_xy,
            resolution_m=self.resolution_m,
            ground=self.ground,
            hard_z=self.hard_z,
        )

    def add_pile(
        self,
        polygon_map: ArrayLike,
        height_m: float,
        *,
        side_slope_deg: float | None = None,
        update_ground: bool = False,
    ) -> float:
        """Add a pile on ``polygon_map``: a box, or a trapezoid with sides at ``side_slope_deg``.

        The pile's footprint is the polygon; with a side slope its height at a cell is
        ``min(height_m, tan(slope) * distance to the polygon edge)``. ``ground`` (the design
        surface) stays unless ``update_ground``. Returns the volume added (m^3).
        """
        poly = np.asarray(polygon_map, dtype=float)
        mask = self.mask_polygon(poly)
        if side_slope_deg is None or side_slope_deg >= 90.0:
            add = np.where(mask, float(height_m), 0.0)
        else:
            centres = self.grid.centres()
            dist = _distance_to_edges(centres[mask], poly)
            add = np.zeros_like(self.heights)
            add[mask] = np.minimum(float(height_m), math.tan(math.radians(side_slope_deg)) * dist)
        self._changing(slice(None), slice(None))
        before = self.heights.copy()
        self.heights += add
        if update_ground:
            self.ground += add
        return float((self.heights - before).sum()) * self.cell_area_m2

    def set_hard_layer(self, depth_m: float | None) -> None:
        """Rock ``depth_m`` under the design surface (``None`` removes it); digging stalls on it."""
        if depth_m is None:
            self.hard_z = None
            return
        if not (math.isfinite(depth_m) and depth_m >= 0.0):
            raise SimulationError(f"hard layer depth must be a non-negative number, got {depth_m}")
        self.hard_z = self.ground - float(depth_m)
        if (self.heights < self.hard_z - 1e-9).any():
            raise SimulationError("hard layer would lie above the current surface somewhere")

    # -- geometry -------------------------------------------------------------------------------

    @property
    def origin_xy(self) -> tuple[float, float]:
        return self.grid.origin_xy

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
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the grid's outer edges."""
        return self.grid.bounds

    def contains_xy(self, x: float, y: float, margin_m: float = 0.0) -> bool:
        x0, y0, x1, y1 = self.bounds
        return x0 + margin_m <= x <= x1 - margin_m and y0 + margin_m <= y <= y1 - margin_m

    def contains(self, xy: ArrayLike) -> BoolArray:
        return self.grid.contains(xy)

    def cell_centres(self) -> FloatArray:
        """All cell centres, (ny * nx, 2), in the row-major order of ``heights.ravel()``."""
        return self.grid.centres().reshape(-1, 2)

    def window(self, x_min: float, y_min: float, x_max: float, y_max: float) -> tuple[slice, slice]:
        """Row and column slices of the cells whose centres lie in the box (may be empty)."""
        return self.grid.window(x_min, y_min, x_max, y_max)

    # -- point queries --------------------------------------------------------------------------

    def height_at(self, xy: ArrayLike) -> FloatArray:
        """Bilinear height between cell centres at points (N, 2+) or one point; clamped at edges."""
        p = np.asarray(xy, dtype=float)
        return bilinear(self.heights, self.origin_xy, self.resolution_m, p[..., 0], p[..., 1])

    def height_at_xy(self, x: float, y: float) -> float:
        """``height_at`` for one point in plain float math (the 100 Hz loop uses it)."""
        ny, nx = self.heights.shape
        r = self.resolution_m
        fx = min(max((x - self.origin_xy[0]) / r - 0.5, 0.0), nx - 1.0)
        fy = min(max((y - self.origin_xy[1]) / r - 0.5, 0.0), ny - 1.0)
        ix, iy = min(int(fx), nx - 2), min(int(fy), ny - 2)
        wx, wy = fx - ix, fy - iy
        h = self.heights
        return float(
            (h[iy, ix] * (1 - wx) + h[iy, ix + 1] * wx) * (1 - wy)
            + (h[iy + 1, ix] * (1 - wx) + h[iy + 1, ix + 1] * wx) * wy
        )

    def cell_height_or_nan(self, x: float, y: float) -> float:
        """Height of the cell containing (x, y), NaN off the grid (one call in the 100 Hz loop)."""
        r = self.resolution_m
        ix = int((x - self.origin_xy[0]) // r)
        iy = int((y - self.origin_xy[1]) // r)
        ny, nx = self.heights.shape
        if 0 <= ix < nx and 0 <= iy < ny:
            return float(self.heights[iy, ix])
        return math.nan

    def hard_at(self, x: float, y: float) -> float:
        """Hard-layer height of the cell containing (x, y); ``-inf`` without a hard layer."""
        if self.hard_z is None:
            return -math.inf
        iy, ix = self.cell_index(x, y)
        return float(self.hard_z[iy, ix])

    def cell_index(self, x: float, y: float) -> tuple[int, int]:
        ny, nx = self.heights.shape
        r = self.resolution_m
        ix = min(max(int((x - self.origin_xy[0]) // r), 0), nx - 1)
        iy = min(max(int((y - self.origin_xy[1]) // r), 0), ny - 1)
        return iy, ix

    # -- region queries -------------------------------------------------------------------------

    def mask_polygon(self, polygon_map: ArrayLike) -> BoolArray:
        """Cells whose centre lies inside the polygon (even-odd rule), (ny, nx) bool."""
        poly = np.asarray(polygon_map, dtype=float)
        mask = np.zeros(self.heights.shape, dtype=bool)
        if len(poly) < 3:
            return mask
        iy, ix = self.window(
            float(poly[:, 0].min()),
            float(poly[:, 1].min()),
            float(poly[:, 0].max()),
            float(poly[:, 1].max()),
        )
        centres = self.grid.centres(iy, ix)
        if centres.size:
            mask[iy, ix] = points_in_polygon(centres, poly)
        return mask

    def mask_fn(
        self, fn: Callable[[FloatArray], ArrayLike], *, bbox: Sequence[float] | None = None
    ) -> BoolArray:
        """Cells whose centre satisfies ``fn(points (N, 2)) -> (N,) bool`` (only in ``bbox``)."""
        mask = np.zeros(self.heights.shape, dtype=bool)
        iy, ix = self.window(*bbox) if bbox is not None else (slice(None), slice(None))
        centres = self.grid.centres(iy, ix)
        if centres.size:
            sub = np.asarray(fn(centres.reshape(-1, 2)), dtype=bool)
            mask[iy, ix] = sub.reshape(centres.shape[:2])
        return mask

    def mask_sector(
        self, pose: Pose2D, r_min_m: float, r_max_m: float, alpha_rad: float, beta_rad: float
    ) -> BoolArray:
        """Cells in the annulus sector ``|bearing - alpha| <= beta / 2`` of ``pose``'s frame."""

        def inside(p: FloatArray) -> BoolArray:
            loc = pose.to_local(p)
            rho = np.hypot(loc[:, 0], loc[:, 1])
            bearing = wrap_angles(np.arctan2(loc[:, 1], loc[:, 0]) - alpha_rad)
            return (rho >= r_min_m) & (rho <= r_max_m) & (np.abs(bearing) <= beta_rad / 2.0)

        bbox = (pose.x - r_max_m, pose.y - r_max_m, pose.x + r_max_m, pose.y + r_max_m)
        return self.mask_fn(inside, bbox=bbox)

    def stats(self, mask: BoolArray, reference_m: float = 0.0) -> RegionStats:
        """Highest point, mean height and volume above ``reference_m`` of the masked cells."""
        if mask.shape != self.heights.shape:
            raise SimulationError(f"mask shape {mask.shape} does not match terrain {self.shape}")
        h = self.heights[mask]
        if h.size == 0:
            return RegionStats(math.nan, math.nan, 0.0, 0.0, 0)
        vol = float(np.maximum(h - reference_m, 0.0).sum()) * self.cell_area_m2
        return RegionStats(
            float(h.max()), float(h.mean()), vol, h.size * self.cell_area_m2, int(h.size)
        )

    def stats_in_polygon(self, polygon_map: ArrayLike, reference_m: float = 0.0) -> RegionStats:
        return self.stats(self.mask_polygon(polygon_map), reference_m)

    def stats_in_sector(
        self,
        pose: Pose2D,
        r_min_m: float,
        r_max_m: float,
        alpha_rad: float,
        beta_rad: float,
        reference_m: float = 0.0,
    ) -> RegionStats:
        return self.stats(
            self.mask_sector(pose, r_min_m, r_max_m, alpha_rad, beta_rad), reference_m
        )

    def stats_in_region(self, region: LocalRegion, reference_m: float = 0.0) -> RegionStats:
        """Stats over the cells ``region.contains`` (exact region, clipped to its zone)."""
        poly = np.asarray(region.polygon_map, dtype=float)
        if len(poly) < 3:
            return RegionStats(math.nan, math.nan, 0.0, 0.0, 0)
        pad = self.resolution_m
        bbox = (
            poly[:, 0].min() - pad,
            poly[:, 1].min() - pad,
            poly[:, 0].max() + pad,
            poly[:, 1].max() + pad,
        )
        return self.stats(self.mask_fn(region.contains, bbox=bbox), reference_m)

    def total_volume_m3(self, reference_m: float = 0.0) -> float:
        """Signed volume between the surface and ``reference_m`` over the whole grid."""
        return float((self.heights - reference_m).sum()) * self.cell_area_m2

    # -- soil operations ------------------------------------------------------------------------

    def add_listener(self, fn: Callable[[slice, slice], None]) -> None:
        """``fn(rows, cols)`` runs before every change of ``heights[rows, cols]`` (the world keeps
        an undo journal so pending LiDAR scans see the terrain as it was when observed)."""
        self._listeners.append(fn)

    def _changing(self, rows: slice, cols: slice) -> None:
        for fn in self._listeners:
            fn(rows, cols)
        self.version += 1

    def cut_strip(
        self,
        p0: Sequence[float],
        p1: Sequence[float],
        lateral_xy: Sequence[float],
        width_m: float,
        capacity_m3: float,
    ) -> float:
        """Remove what the teeth sweep from ``p0`` to ``p1`` (map x, y, z); return m^3 removed.

        See ``soil_ops.strip_cut`` and ``docs/soil-model.md``: cells whose centre is in the strip
        of ``width_m`` across ``lateral_xy`` (a unit vector perpendicular to the swing plane) and
        above the interpolated teeth height are lowered to it, at most ``capacity_m3`` in total.
        """
        if capacity_m3 <= 0.0:
            return 0.0
        hw = 0.5 * width_m
        lx, ly = lateral_xy[0] * hw, lateral_xy[1] * hw
        xs = (p0[0] + lx, p0[0] - lx, p1[0] + lx, p1[0] - lx)
        ys = (p0[1] + ly, p0[1] - ly, p1[1] + ly, p1[1] - ly)
        iy, ix = self.window(min(xs), min(ys), max(xs), max(ys))
        win = self.heights[iy, ix]
        if win.size == 0 or float(win.max()) <= min(p0[2], p1[2]):
            return 0.0
        cx, cy = self.grid.axes(iy, ix)
        hard = None if self.hard_z is None else self.hard_z[iy, ix]
        self._changing(iy, ix)
        removed = soil_ops.strip_cut(
            win,
            hard,
            cx,
            cy,
            (p0[0], p0[1], p0[2]),
            (p1[0], p1[1], p1[2]),
            (lateral_xy[0], lateral_xy[1]),
            hw,
            capacity_m3 / self.cell_area_m2,
        )
        return removed * self.cell_area_m2

    def deposit(
        self, xy: Sequence[float], volume_m3: float, repose_deg: float = 35.0, *, relax: bool = True
    ) -> float:
        """Pour ``volume_m3`` at ``xy``: a repose cone on the surface, then let loose soil settle.

        Returns the volume added (equal to ``volume_m3`` to rounding). A pile reaching the grid's
        edge stays inside it (the edge acts as a wall).
        """
        x, y = float(xy[0]), float(xy[1])
        if not (math.isfinite(volume_m3) and volume_m3 >= 0.0):
            raise SimulationError(f"deposit volume must be a non-negative number, got {volume_m3}")
        if not self.contains_xy(x, y):
            raise SimulationError(
                f"deposit point ({x:.2f}, {y:.2f}) is outside the terrain "
                f"{_fmt_bounds(self.bounds)}"
            )
        if volume_m3 == 0.0:
            return 0.0
        tan = math.tan(math.radians(repose_deg))
        return deposit_cone(
            self.heights,
            self.origin_xy,
            self.resolution_m,
            x,
            y,
            volume_m3,
            tan,
            relax=relax,
            hard_z=self.hard_z,
            on_change=self._changing,
        )

    def relax(
        self,
        repose_deg: float = 35.0,
        *,
        bbox: Sequence[float] | None = None,
        max_iter: int = 500,
        tol_m: float = 1e-4,
    ) -> int:
        """Slide soil steeper than ``repose_deg`` downhill (over ``bbox`` or everywhere).

        Keeps volume; never digs below the hard layer. Returns the iterations used.
        """
        iy, ix = self.window(*bbox) if bbox is not None else (slice(None), slice(None))
        win = self.heights[iy, ix]
        if win.size == 0:
            return 0
        self._changing(iy, ix)
        step = math.tan(math.radians(repose_deg)) * self.resolution_m
        lowest = None if self.hard_z is None else self.hard_z[iy, ix]
        return soil_ops.relax_window(win, lowest, step, max_iter=max_iter, tol_m=tol_m)

    # -- output ---------------------------------------------------------------------------------

    def digest(self) -> str:
        """SHA-256 of the heights (bit-exact comparisons of runs)."""
        return hashlib.sha256(np.ascontiguousarray(self.heights).tobytes()).hexdigest()


def deposit_cone(
    heights: FloatArray,
    origin_xy: tuple[float, float],
    resolution_m: float,
    x: float,
    y: float,
    volume_m3: float,
    tan_repose: float,
    *,
    relax: bool = True,
    hard_z: FloatArray | None = None,
    on_change: Callable[[slice, slice], None] | None = None,
) -> float:
    """Pour a repose cone into ``heights`` at (x, y) (shared by the terrain and truck beds).

    ``on_change(rows, cols)`` is called with the window about to change, before it changes.
    """
    area = resolution_m * resolution_m
    ny, nx = heights.shape
    radius = 1.5 * soil_ops.cone_radius_m(volume_m3, tan_repose) + 2.0 * resolution_m
    while True:
        iy, ix, cx, cy = _disc_window(heights.shape, origin_xy, resolution_m, x, y, radius)
        win = heights[iy, ix]
        added, touches = soil_ops.cone_fill(win, cx, cy, x, y, volume_m3 / area, tan_repose)
        whole = iy == slice(0, ny) and ix == slice(0, nx)
        if not touches or whole:
            break
        radius *= 2.0
    if on_change is not None:
        on_change(iy, ix)
    before = float(win.sum())
    win += added
    if relax:
        # only the fresh soil may slide: the surface under it is the limit of what a cell gives
        lowest = win - added
        if hard_z is not None:
            lowest = np.maximum(lowest, hard_z[iy, ix])
        soil_ops.relax_window(win, lowest, tan_repose * resolution_m, max_iter=60, tol_m=1e-3)
    return (float(win.sum()) - before) * area


def _disc_window(
    shape: tuple[int, ...],
    origin_xy: tuple[float, float],
    res: float,
    x: float,
    y: float,
    radius: float,
) -> tuple[slice, slice, FloatArray, FloatArray]:
    ny, nx = shape
    ix0 = max(0, math.floor((x - radius - origin_xy[0]) / res))
    ix1 = min(nx, math.ceil((x + radius - origin_xy[0]) / res) + 1)
    iy0 = max(0, math.floor((y - radius - origin_xy[1]) / res))
    iy1 = min(ny, math.ceil((y + radius - origin_xy[1]) / res) + 1)
    cx = origin_xy[0] + (np.arange(ix0, ix1) + 0.5) * res
    cy = origin_xy[1] + (np.arange(iy0, iy1) + 0.5) * res
    return slice(iy0, iy1), slice(ix0, ix1), cx.astype(np.float64), cy.astype(np.float64)


def bilinear(
    h: FloatArray, origin_xy: tuple[float, float], res: float, x: ArrayLike, y: ArrayLike
) -> FloatArray:
    """Bilinear interpolation of a cell-centred grid, clamped to the outer cell centres.

    Written for speed (the LiDAR samples tens of thousands of points per scan): in-place ops,
    ``take`` instead of fancy indexing, float clipping only.
    """
    ny, nx = h.shape
    inv = 1.0 / res
    fx = np.array(x, dtype=float)
    fx *= inv
    fx -= origin_xy[0] * inv + 0.5
    np.clip(fx, 0.0, nx - 1.0, out=fx)
    fy = np.array(y, dtype=float)
    fy *= inv
    fy -= origin_xy[1] * inv + 0.5
    np.clip(fy, 0.0, ny - 1.0, out=fy)
    ix = fx.astype(np.intp)
    iy = fy.astype(np.intp)
    np.minimum(ix, nx - 2, out=ix)
    np.minimum(iy, ny - 2, out=iy)
    fx -= ix
    fy -= iy
    iy *= nx
    iy += ix
    flat = h.ravel()
    h00 = flat.take(iy)
    h01 = flat.take(iy + 1)
    h10 = flat.take(iy + nx)
    h11 = flat.take(iy + (nx + 1))
    h01 -= h00
    h01 *= fx
    h01 += h00
    h11 -= h10
    h11 *= fx
    h11 += h10
    h11 -= h01
    h11 *= fy
    h11 += h01
    return h11


def _distance_to_edges(points: FloatArray, poly: FloatArray) -> FloatArray:
    """Distance from points (N, 2) to the nearest edge of a closed polygon."""
    best = np.full(len(points), np.inf)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        ab = b - a
        denom = float(ab @ ab) or 1e-12
        t = np.clip(((points - a) @ ab) / denom, 0.0, 1.0)
        d = np.hypot(*(points - (a + t[:, None] * ab)).T)
        best = np.minimum(best, d)
    return best


def _fmt_bounds(b: tuple[float, float, float, float]) -> str:
    return f"x {b[0]:.1f}..{b[2]:.1f}, y {b[1]:.1f}..{b[3]:.1f}"
