"""Occupancy grids for base moves: from a LiDAR point cloud, or from a height map.

A cell is occupied when the terrain in it stands more than ``max_step_m`` above the local ground
or slopes more than ``max_slope_deg``. The machine's track rectangle is covered by ``K`` equal
disks along its length, so a footprint check is ``K`` look-ups in one pre-inflated boolean grid
(``inflated``): a pose is free when no disk centre falls in an inflated cell. The inflation is
conservative: it adds half a cell diagonal for the quantisation of the disk centre, so a pose
the grid calls free never has an occupied cell centre inside its rectangle, and half a cell
more so that planners which check poses every ``check_step_m`` (half a cell) along a path with
a turning radius above the disks' offset also keep the poses between the checks clear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from base.errors import InputError, PlanningError
from base.grid import GridGeometry

BoolGrid = NDArray[np.bool_]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Footprint:
    """The track rectangle (centred on the base pose, long side along the heading), disk cover."""

    length_m: float
    width_m: float
    margin_m: float = 0.0  # extra clearance kept around the rectangle

    @property
    def disk_count(self) -> int:
        # about two disks per width keeps the bulge past the rectangle's sides under ~0.2 W
        return max(1, math.ceil(2.0 * self.length_m / self.width_m))

    @property
    def disk_offsets_m(self) -> FloatArray:
        """Disk centres along the heading axis, relative to the base pose."""
        k = self.disk_count
        seg = self.length_m / k
        return np.asarray(-self.length_m / 2.0 + seg / 2.0 + seg * np.arange(k), dtype=float)

    @property
    def disk_radius_m(self) -> float:
        half_seg = self.length_m / (2.0 * self.disk_count)
        return math.hypot(half_seg, self.width_m / 2.0) + self.margin_m

    @property
    def inner_radius_m(self) -> float:
        """Radius of the largest disk inside the rectangle, about the base pose."""
        return min(self.length_m, self.width_m) / 2.0 + self.margin_m

    def corners(self, pose: ArrayLike) -> FloatArray:
        """Corners (4, 2), counter-clockwise, of the rectangle at ``pose`` = (x, y, heading)."""
        x, y, h = (float(v) for v in np.asarray(pose, dtype=float)[:3])
        c, s = math.cos(h), math.sin(h)
        hl, hw = self.length_m / 2.0 + self.margin_m, self.width_m / 2.0 + self.margin_m
        local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
        return np.column_stack(
            [x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]]
        )


def as_footprint(
    footprint: Footprint | tuple[float, float] | None, margin_m: float = 0.0
) -> Footprint | None:
    if footprint is None or isinstance(footprint, Footprint):
        return footprint
    length_m, width_m = (float(v) for v in footprint)
    if not (length_m > 0.0 and width_m > 0.0):
        raise InputError(
            "footprint must have a positive length and width",
            field="footprint",
            valid="(length_m, width_m) > 0",
        )
    return Footprint(length_m, width_m, margin_m)


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2-D grid in the map frame: cell (iy, ix) covers ``origin + (ix, iy) * resolution``.

    ``occupied`` holds the obstacle cells; ``clearance_m`` the distance from each cell centre to
    the nearest obstacle cell centre (the grid border counts as an obstacle); ``inflated`` the
    cells where a footprint disk centre would touch an obstacle. Outside the grid is occupied.
    """

    origin_xy: tuple[float, float]
    resolution_m: float
    occupied: BoolGrid
    footprint: Footprint | None = None
    clearance_m: FloatArray = field(default=None, repr=False)  # type: ignore[arg-type]
    inflated: BoolGrid = field(default=None, repr=False)  # type: ignore[arg-type]
    grid: GridGeometry = field(init=False, repr=False)

    def __post_init__(self) -> None:
        occ = np.ascontiguousarray(self.occupied, dtype=bool)
        if occ.ndim != 2 or occ.size == 0:
            raise InputError("occupied must be a non-empty (ny, nx) array", field="occupied")
        if not self.resolution_m > 0.0:
            raise InputError("resolution must be positive", field="resolution_m", valid="> 0")
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "origin_xy", (float(self.origin_xy[0]), float(self.origin_xy[1])))
        object.__setattr__(self, "grid", GridGeometry(self.origin_xy, self.resolution_m, occ.shape))
        if self.clearance_m is None:
            padded = np.pad(~occ, 1, constant_values=False)
            dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * self.resolution_m
            object.__setattr__(self, "clearance_m", dist)
        if self.inflated is None:
            object.__setattr__(self, "inflated", self._inflate())

    def _inflate(self) -> BoolGrid:
        if self.footprint is None:
            return self.occupied.copy()
        quantisation_m = self.resolution_m / math.sqrt(2.0)
        sweep_m = self.resolution_m / 2.0
        return self.clearance_m <= self.footprint.disk_radius_m + quantisation_m + sweep_m

    @property
    def check_step_m(self) -> float:
        """Spacing at which planners check poses along a path (see the module docstring)."""
        return self.resolution_m / 2.0

    # -- construction ----------------------------------------------------------------------

    @classmethod
    def from_occupied(
        cls,
        occupied: ArrayLike,
        *,
        origin_xy: tuple[float, float] = (0.0, 0.0),
        resolution_m: float = 0.25,
        footprint: Footprint | tuple[float, float] | None = None,
        margin_m: float = 0.0,
    ) -> OccupancyGrid:
        """A grid from an obstacle mask (tests, benchmarks, maps from elsewhere)."""
        return cls(
            origin_xy,
            resolution_m,
            np.asarray(occupied, dtype=bool),
            as_footprint(footprint, margin_m),
        )

    @classmethod
    def from_heightmap(
        cls,
        heights_m: ArrayLike,
        *,
        origin_xy: tuple[float, float] = (0.0, 0.0),
        resolution_m: float = 0.25,
        ground_z: float | None = 0.0,
        max_step_m: float = 0.5,
        max_slope_deg: float = 20.0,
        footprint: Footprint | tuple[float, float] | None = None,
        margin_m: float = 0.0,
        ground_window_m: float = 10.0,
    ) -> OccupancyGrid:
        """A grid from a terrain height map (ny, nx), every cell observed."""
        z = np.asarray(heights_m, dtype=float)
        if z.ndim != 2 or not np.isfinite(z).all():
            raise InputError("height map must be a finite (ny, nx) array", field="heights_m")
        ground = _local_ground(z, resolution_m, ground_z, ground_window_m)
        occ, _, _ = _classify(z, ground, resolution_m, max_step_m, max_slope_deg)
        return cls.from_occupied(
            occ,
            origin_xy=origin_xy,
            resolution_m=resolution_m,
            footprint=footprint,
            margin_m=margin_m,
        )

    def with_footprint(
        self, footprint: Footprint | tuple[float, float] | None, margin_m: float = 0.0
    ) -> OccupancyGrid:
        """The same obstacles inflated for another footprint (the distance transform is kept)."""
        return OccupancyGrid(
            self.origin_xy,
            self.resolution_m,
            self.occupied,
            as_footprint(footprint, margin_m),
            self.clearance_m,
        )

    # -- geometry --------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    @property
    def size_m(self) -> tuple[float, float]:
        return self.grid.size_m

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) in the map frame."""
        return self.grid.bounds

    def world_to_cell(self, xy: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(ix, iy) of the cells holding map points ``xy`` (..., 2); may be out of range."""
        iy, ix = self.grid.cell_of(xy)
        return ix.astype(np.intp, copy=False), iy.astype(np.intp, copy=False)

    def cell_centres(self) -> FloatArray:
        """Map (x, y) of every cell centre, (ny, nx, 2)."""
        return self.grid.centres()

    def in_bounds(self, ix: NDArray[np.intp], iy: NDArray[np.intp]) -> NDArray[np.bool_]:
        return self.grid.in_grid(iy, ix)

    def _lookup(self, grid: BoolGrid, xy: ArrayLike) -> NDArray[np.bool_]:
        ix, iy = self.world_to_cell(xy)
        inside = self.in_bounds(ix, iy)
        hit = np.ones(ix.shape, dtype=bool)
        hit[inside] = grid[iy[inside], ix[inside]]
        return hit

    def is_free(self, xy: ArrayLike) -> NDArray[np.bool_] | bool:
        """Whether map points (2,) or (..., 2) lie in unoccupied cells inside the grid."""
        free = ~self._lookup(self.occupied, xy)
        return bool(free) if free.ndim == 0 else free

    # -- footprint checks ------------------------------------------------------------------

    def _require_footprint(self) -> Footprint:
        if self.footprint is None:
            raise InputError(
                "this occupancy grid has no footprint to check poses with",
                field="footprint",
                valid="(length_m, width_m) of the tracks",
            )
        return self.footprint

    def disk_centres(self, poses: ArrayLike) -> FloatArray:
        """Footprint disk centres of poses (..., 3): (..., K, 2)."""
        fp = self._require_footprint()
        p = np.asarray(poses, dtype=float)
        off = fp.disk_offsets_m
        c, s = np.cos(p[..., 2:3]), np.sin(p[..., 2:3])
        return np.stack([p[..., 0:1] + c * off, p[..., 1:2] + s * off], axis=-1)

    def footprint_free(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Whether each pose (..., 3) keeps its track rectangle off obstacles and the border."""
        hit = self._lookup(self.inflated, self.disk_centres(poses))
        return np.asarray(~hit.any(axis=-1), dtype=bool)

    def pose_free(self, x: float, y: float, heading_rad: float) -> bool:
        """Scalar ``footprint_free`` for per-state callbacks (OMPL): K look-ups, no arrays."""
        fp = self._require_footprint()
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        ox, oy = self.origin_xy
        inv = 1.0 / self.resolution_m
        ny, nx = self.inflated.shape
        grid = self.inflated
        for off in fp.disk_offsets_m.tolist():
            ix = math.floor((x + c * off - ox) * inv)
            iy = math.floor((y + s * off - oy) * inv)
            if ix < 0 or iy < 0 or ix >= nx or iy >= ny or grid[iy, ix]:
                return False
        return True

    def centre_clear(self) -> BoolGrid:
        """Cells where a base pose of any heading could possibly be free (an admissible mask).

        A free pose keeps obstacle cell centres outside the rectangle, so outside the disk of the
        rectangle's inner radius; the cell centre may be half a diagonal from the pose.
        """
        fp = self._require_footprint()
        return np.asarray(self.clearance_m > fp.inner_radius_m - self.resolution_m / math.sqrt(2.0))


@dataclass(frozen=True)
class OccupancyStats:
    """What went into a grid built from points, for logs and for the behaviour's feedback."""

    points_in: int
    dropped_invalid: int
    points_outside: int
    cells_observed: int
    cells_step: int
    cells_slope: int
    cells_occupied: int
    ground_z_median_m: float


def occupancy_from_points(
    points_map: ArrayLike,
    *,
    origin_xy: tuple[float, float],
    size_m: float | tuple[float, float],
    resolution_m: float = 0.25,
    ground_z: float | None = None,
    max_step_m: float = 0.5,
    max_slope_deg: float = 20.0,
    footprint: Footprint | tuple[float, float] | None = None,
    margin_m: float = 0.0,
    ground_window_m: float = 10.0,
    unknown_is_free: bool = True,
) -> tuple[OccupancyGrid, OccupancyStats]:
    """Build an occupancy grid from map-frame points (N, 3).

    NaN/inf points are dropped and counted. The local ground is ``ground_z`` when given, else
    a grey opening of the per-cell lowest points over ``ground_window_m`` (it removes mounds
    narrower than the window; larger ones are still caught by their slope). Raises
    ``PlanningError`` when no finite point falls in the grid.
    """
    pts = _finite_points(points_map)
    dropped = _as_array(points_map).shape[0] - pts.shape[0]
    if pts.shape[0] == 0:
        raise PlanningError(_empty_message(dropped))
    sx, sy = (float(size_m), float(size_m)) if np.isscalar(size_m) else map(float, size_m)  # type: ignore[arg-type]
    nx, ny = max(1, math.ceil(sx / resolution_m)), max(1, math.ceil(sy / resolution_m))
    cells = GridGeometry(origin_xy, resolution_m, (ny, nx))
    iy, ix = cells.cell_of(pts)
    inside = cells.in_grid(iy, ix)
    if not inside.any():
        raise PlanningError(
            f"none of the {pts.shape[0]} finite cloud points lies inside the "
            f"{sx:g} x {sy:g} m grid at {origin_xy}: no terrain to plan on"
        )
    zmin, zmax, observed = _cell_extremes(iy[inside] * nx + ix[inside], pts[inside, 2], ny, nx)
    zmin, zmax = _fill_unobserved(zmin, observed), _fill_unobserved(zmax, observed)
    ground = _local_ground(
        ndimage.median_filter(zmin, size=3), resolution_m, ground_z, ground_window_m
    )
    occ, step, slope = _classify(zmax, ground, resolution_m, max_step_m, max_slope_deg)
    step &= observed
    # a slope is only measured between observed cells: unobserved cells copy their nearest
    # observed neighbour, and where two such copies meet (a trench floor's and the ground's in
    # the blind zone round the machine) the copies would make a cliff that is not there
    slope &= ndimage.binary_erosion(
        observed, structure=ndimage.generate_binary_structure(2, 1), border_value=1
    )
    occ = step | slope if unknown_is_free else step | slope | ~observed
    grid = OccupancyGrid.from_occupied(
        occ, origin_xy=origin_xy, resolution_m=resolution_m, footprint=footprint, margin_m=margin_m
    )
    stats = OccupancyStats(
        int(inside.sum()),
        int(dropped),
        int((~inside).sum()),
        int(observed.sum()),
        int(step.sum()),
        int(slope.sum()),
        int(occ.sum()),
        float(np.median(ground[observed])),
    )
    return grid, stats


# -- helpers -------------------------------------------------------------------------------------


def _as_array(points_map: ArrayLike) -> FloatArray:
    pts = np.asarray(points_map, dtype=float)
    if pts.size == 0:
        return pts.reshape(0, 3)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise InputError(
            f"point cloud has shape {pts.shape}",
            field="points_map",
            valid="an (N, 3) array of map-frame x, y, z",
        )
    return pts


def _finite_points(points_map: ArrayLike) -> FloatArray:
    pts = _as_array(points_map)[:, :3]
    return pts[np.isfinite(pts).all(axis=1)]


def _empty_message(dropped: int) -> str:
    if dropped:
        return (
            f"point cloud has no finite points: all {dropped} were NaN/inf and dropped; "
            "cannot build an occupancy grid"
        )
    return "point cloud is empty: cannot build an occupancy grid (is the LiDAR publishing?)"


def _cell_extremes(
    flat: NDArray[np.intp], z: FloatArray, ny: int, nx: int
) -> tuple[FloatArray, FloatArray, BoolGrid]:
    zmin = np.full(ny * nx, np.inf)
    zmax = np.full(ny * nx, -np.inf)
    np.minimum.at(zmin, flat, z)
    np.maximum.at(zmax, flat, z)
    observed = np.isfinite(zmax)
    return zmin.reshape(ny, nx), zmax.reshape(ny, nx), observed.reshape(ny, nx)


def _fill_unobserved(values: FloatArray, observed: BoolGrid) -> FloatArray:
    """Each unobserved cell takes the value of the nearest observed one."""
    if observed.all():
        return values
    idx = ndimage.distance_transform_edt(~observed, return_distances=False, return_indices=True)
    return values[idx[0], idx[1]]


def _local_ground(
    z_low: FloatArray, resolution_m: float, ground_z: float | None, window_m: float
) -> FloatArray:
    if ground_z is not None:
        return np.full(z_low.shape, float(ground_z))
    size = max(3, round(window_m / resolution_m) | 1)
    return ndimage.grey_opening(z_low, size=(size, size), mode="nearest")


def _classify(
    z_top: FloatArray,
    ground: FloatArray,
    resolution_m: float,
    max_step_m: float,
    max_slope_deg: float,
) -> tuple[BoolGrid, BoolGrid, BoolGrid]:
    """(occupied, too high above ground, too steep) for a top-surface height map."""
    step = (z_top - ground) > max_step_m
    if min(z_top.shape) >= 2:
        gy, gx = np.gradient(z_top, resolution_m)
        slope = np.degrees(np.arctan(np.hypot(gx, gy))) > max_slope_deg
    else:
        slope = np.zeros(z_top.shape, dtype=bool)
    return step | slope, step, slope
