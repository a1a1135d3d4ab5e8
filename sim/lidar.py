"""A Livox Mid-100-like LiDAR: 98.4 x 38.4 degree field of view, 10 Hz, terrain and trucks.

Rays are not marched one by one. The scan is a fan of vertical columns (map azimuths through
the sensor, each tilted with the sensor); along each column the surface (terrain, with truck tops
pasted in) is sampled at increasing horizontal range ``r_k`` and turned into the slope
``s_k = (h_k - z_sensor) / r_k`` of the line of sight. A ray of elevation ``e`` first meets the
surface at the first ``k`` where ``atan(s_k) >= e``, i.e. where the running maximum of ``s``
reaches it. The rows of a column are evenly spaced in elevation, so the number of rows hit by
sample ``k`` is arithmetic, and ``np.repeat`` of its increments gives every ray's hit sample for
all columns at once; a linear crossing between samples ``k - 1`` and ``k`` gives the range.
Range noise is Gaussian along the ray, dropout removes points at random, both from the frame's
own counter-based generator.

The machine's own arm and other excavators are not in the scan (a real driver filters the arm).
"""

from __future__ import annotations

import contextlib
import math
import weakref
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from base.errors import SimulationError
from sim.base import rotation_rows
from sim.terrain import bilinear
from skills.machine_port import PointCloud

if TYPE_CHECKING:
    from sim.terrain import Terrain
    from sim.truck import SimTruck, TruckSpec

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LidarConfig:
    """Sensor model. Angles in degrees (as data sheets give them), distances in metres."""

    rate_hz: float = 10.0
    h_fov_deg: float = 98.4
    v_fov_deg: float = 38.4
    points_per_scan: int = 20000
    columns: int = 128  # azimuth columns; rows = points_per_scan / columns
    tilt_deg: float = 15.0  # pitched down from the cab's horizontal
    yaw_deg: float = 0.0  # turned left from the cab's forward direction
    min_range_m: float = 1.0  # Mid-100: 1 m minimum detection range
    max_range_m: float = 40.0  # sim cut-off (Mid-100: 90 m at 10 % reflectivity)
    range_noise_m: float = 0.02  # Mid-100: 2 cm (1 sigma) random range error
    dropout: float = 0.0  # probability that a return is lost
    range_step_m: float = 0.1  # surface sampling step near the sensor
    rows_per_step: float = 2.0  # far away, one surface sample per this many row spacings
    eager: bool = False  # scan every frame while stepping (benchmarks)

    def __post_init__(self) -> None:
        checks = (
            ("rate_hz", self.rate_hz > 0),
            ("h_fov_deg", 0 < self.h_fov_deg < 180),
            ("v_fov_deg", 0 < self.v_fov_deg < 180),
            ("points_per_scan", self.points_per_scan >= self.columns),
            ("columns", self.columns >= 1),
            ("max_range_m", self.max_range_m > self.min_range_m > 0),
            ("range_noise_m", self.range_noise_m >= 0),
            ("dropout", 0 <= self.dropout < 1),
            ("range_step_m", self.range_step_m > 0),
            ("rows_per_step", self.rows_per_step > 0),
        )
        for name, ok in checks:
            if not ok or not math.isfinite(float(getattr(self, name))):
                raise SimulationError(f"LidarConfig.{name} = {getattr(self, name)!r} is invalid")

    @property
    def rows(self) -> int:
        return max(1, self.points_per_scan // self.columns)

    def range_samples(self) -> FloatArray:
        """Horizontal sample ranges: ``range_step_m`` apart, farther out ``rows_per_step`` times
        the rays' vertical spacing (finer sampling would find nothing the rays could resolve)."""
        ang = math.radians(self.v_fov_deg) / self.rows * self.rows_per_step
        r = [self.min_range_m * 0.5]
        while r[-1] < self.max_range_m:
            r.append(r[-1] + max(self.range_step_m, r[-1] * ang))
        return np.asarray(r)


@dataclass(frozen=True, eq=False)
class TruckSurface:
    """A truck as a scan sees it, frozen at one moment (a pending scan must not see it move)."""

    spec: TruckSpec
    x: float
    y: float
    heading_rad: float
    floor_z_m: float
    rail_z_m: float
    load: FloatArray

    @staticmethod
    def of(truck: SimTruck) -> TruckSurface:
        p = truck.pose
        return TruckSurface(
            truck.spec, p.x, p.y, p.heading_rad, truck.floor_z_m, truck.rail_z_m, truck.load.copy()
        )


class SurfaceSampler:
    """Height of everything a ray can hit at map points: terrain with truck tops pasted in.

    The trucks are snapshotted when the sampler is made; the terrain is read live (the world's
    undo journal puts it back to the moment of observation for a pending scan).
    """

    def __init__(self, terrain: Terrain, trucks: Sequence[SimTruck] = ()) -> None:
        self.terrain = terrain
        self.trucks = [TruckSurface.of(t) for t in trucks if t.on_site]

    def __call__(self, x: FloatArray, y: FloatArray) -> FloatArray:
        t = self.terrain
        h = bilinear(t.heights, t.origin_xy, t.resolution_m, x, y)
        for truck in self.trucks:
            _paste_truck(h, truck, x, y)
        return h


def _paste_truck(h: FloatArray, truck: TruckSurface, x: FloatArray, y: FloatArray) -> None:
    s = truck.spec
    c, sn = math.cos(truck.heading_rad), math.sin(truck.heading_rad)
    dx, dy = x - truck.x, y - truck.y
    lx, ly = c * dx + sn * dy, -sn * dx + c * dy
    inside = (np.abs(lx) <= s.length_m / 2) & (np.abs(ly) <= s.width_m / 2)
    if not inside.any():
        return
    lx, ly = lx[inside], ly[inside]
    bx = lx - s.bed_offset_m
    top = np.full(lx.shape, truck.rail_z_m)
    hl = s.bed_length_m / 2 - s.rail_width_m
    hw = s.bed_width_m / 2 - s.rail_width_m
    in_bed = (np.abs(bx) < hl) & (np.abs(ly) < hw)
    if in_bed.any():
        ny, nx = truck.load.shape
        r = s.bed_resolution_m
        ix = np.clip(((bx[in_bed] + s.bed_length_m / 2) // r).astype(np.intp), 0, nx - 1)
        iy = np.clip(((ly[in_bed] + s.bed_width_m / 2) // r).astype(np.intp), 0, ny - 1)
        top[in_bed] = truck.floor_z_m + truck.load[iy, ix]
    h[inside] = np.maximum(h[inside], top)


def sensor_rotation(roll: float, pitch: float, yaw: float) -> FloatArray:
    """Rz(yaw) Ry(pitch) Rx(roll) as a 3 x 3 array (``sim.base.rotation_rows``)."""
    return np.array(rotation_rows(roll, pitch, yaw)).reshape(3, 3)


def scan(
    surface: Callable[[FloatArray, FloatArray], FloatArray],
    origin: Sequence[float],
    rotation: FloatArray,
    config: LidarConfig,
    rng: np.random.Generator,
    r_samples: FloatArray | None = None,
) -> NDArray[np.float32]:
    """One scan from a sensor at ``origin`` (map) with orientation ``rotation`` (sensor to map).

    Returns the returns as (N, 3) float32 map points.
    """
    ox, oy, oz = (float(v) for v in origin)
    r_k = config.range_samples() if r_samples is None else r_samples
    col_az, e0, de = _pattern(config, rotation, rng)
    ca, sa = np.cos(col_az), np.sin(col_az)
    sx = ox + ca[:, None] * r_k[None, :]
    sy = oy + sa[:, None] * r_k[None, :]
    rel = surface(sx.ravel(), sy.ravel()).reshape(sx.shape)
    rel -= oz
    col, k, slope = _first_hits(rel, r_k, e0, de, config.rows)
    r_hit = _crossing(rel, r_k, col, k, slope)
    rng_m = r_hit * np.sqrt(1.0 + slope * slope)
    ok = (rng_m >= config.min_range_m) & (rng_m <= config.max_range_m)
    if config.dropout > 0.0:
        ok &= rng.random(len(ok)) >= config.dropout
    r_hit, slope, col, rng_m = r_hit[ok], slope[ok], col[ok], rng_m[ok]
    if config.range_noise_m > 0.0:
        r_hit = r_hit * (1.0 + config.range_noise_m * rng.standard_normal(len(r_hit)) / rng_m)
    out = np.empty((len(r_hit), 3), dtype=np.float32)
    out[:, 0] = ox + ca[col] * r_hit
    out[:, 1] = oy + sa[col] * r_hit
    out[:, 2] = oz + slope * r_hit
    return out


def _pattern(
    config: LidarConfig, rotation: FloatArray, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray, float]:
    """Map azimuth of each column and the map elevation of its first row, plus the row spacing.

    Each column is the vertical fan through its centre ray as the sensor is turned (so roll and
    pitch of the base tilt the field of view); the grid is shifted by a random fraction of a
    column and a row every frame, so coverage fills in like the Mid-100's non-repetitive pattern.
    """
    cols, rows = config.columns, config.rows
    jx, jy = rng.random(2)
    h, v = math.radians(config.h_fov_deg), math.radians(config.v_fov_deg)
    az = -h / 2 + (np.arange(cols) + jx) * (h / cols) + math.radians(config.yaw_deg)
    d = rotation[:, 0:1] * np.cos(az)[None, :] + rotation[:, 1:2] * np.sin(az)[None, :]
    col_az = np.arctan2(d[1], d[0])
    centre_el = np.arcsin(np.clip(d[2], -1.0, 1.0))
    de = v / rows
    return col_az, centre_el - v / 2 + jy * de, de


def _first_hits(
    rel: FloatArray, r_k: FloatArray, e0: FloatArray, de: float, rows: int
) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """Column, sample index and slope of every ray that meets the surface.

    Along a column the line of sight to sample k has slope ``rel_k / r_k``; its running maximum,
    as an angle, counts how many rows (elevations ``e0 + i de``) have met the surface by sample
    k. Where that count steps up, the rows in between hit at that sample (``np.repeat``).
    """
    n_col, k_n = rel.shape
    m = np.maximum.accumulate(rel / r_k[None, :], axis=1)
    q = np.floor((np.arctan(m) - e0[:, None]) / de) + 1.0
    np.clip(q, 0.0, float(rows), out=q)
    qi = q.astype(np.intp)
    dq = np.diff(qi, axis=1, prepend=0)
    k = np.repeat(np.tile(np.arange(k_n), n_col), dq.ravel())
    per_col = qi[:, -1]
    col = np.repeat(np.arange(n_col), per_col)
    first = np.cumsum(per_col) - per_col
    row = np.arange(len(col)) - np.repeat(first, per_col)
    slope = np.tan(e0[col] + row * de)
    return col, k, slope


def _crossing(
    rel: FloatArray, r_k: FloatArray, col: NDArray[np.intp], k: NDArray[np.intp], slope: FloatArray
) -> FloatArray:
    """Horizontal range where each ray crosses the surface between samples k - 1 and k."""
    k0 = np.maximum(k - 1, 0)
    r0, r1 = r_k[k0], r_k[k]
    h0, h1 = rel[col, k0], rel[col, k]
    # ray z = r * slope; surface z = h0 + (r - r0) g between the samples
    g = (h1 - h0) / np.maximum(r1 - r0, 1e-12)
    denom = slope - g
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.abs(denom) > 1e-12, (h0 - g * r0) / denom, r1)
    return np.where(k > 0, np.clip(r, r0, r1), r_k[0])


class LazyPointCloud(PointCloud):
    """A ``PointCloud`` whose ray casting runs on first access of ``points_map``.

    The world evaluates every still-referenced lazy cloud before it changes the terrain or a
    truck, so a cloud always shows the scene as it was when it was observed.
    """

    def __init__(self, stamp_s: float, producer: Callable[[], NDArray[np.float32]]) -> None:
        object.__setattr__(self, "stamp_s", stamp_s)
        object.__setattr__(self, "dropped_invalid", 0)
        object.__setattr__(self, "_producer", producer)
        object.__setattr__(self, "_points", None)

    _points: NDArray[np.float32] | None
    _producer: Callable[[], NDArray[np.float32]] | None

    @property
    def points_map(self) -> NDArray[np.float32]:
        pts = self._points
        if pts is None:
            assert self._producer is not None
            pts = self._producer()
            pts.setflags(write=False)
            object.__setattr__(self, "_points", pts)
            object.__setattr__(self, "_producer", None)
        return pts

    @property
    def evaluated(self) -> bool:
        return self._points is not None

    def evaluate(self) -> None:
        _ = self.points_map


class PendingScans:
    """Lazy clouds handed out and not yet evaluated, and the terrain's undo journal since then.

    Before a terrain window changes, its old heights are journalled (only while some lazy cloud
    is pending); evaluating a cloud temporarily puts the journalled windows back, so the scan
    sees the terrain as it was when the cloud was observed, then restores the present. Clouds
    are held weakly: one nobody keeps is never evaluated, and journal entries older than the
    oldest pending cloud are dropped. Should the journal still grow past ``max_journal``
    entries, and before a checkpoint, the pending clouds are evaluated (``flush``).
    """

    max_journal = 5000
    trim_every = 256

    def __init__(self, heights_of: Callable[[], FloatArray]) -> None:
        self._heights_of = heights_of
        self._clouds: weakref.WeakSet[LazyPointCloud] = weakref.WeakSet()
        self._journal: list[tuple[slice, slice, FloatArray]] = []
        self._base = 0  # journal index of self._journal[0]

    def lazy_cloud(
        self, stamp_s: float, produce: Callable[[], NDArray[np.float32]]
    ) -> LazyPointCloud:
        """A cloud that runs ``produce`` on first access, against the terrain of this moment."""
        mark = self._base + len(self._journal)
        me: list[weakref.ref[LazyPointCloud]] = []  # weak: no cycle keeps a dropped cloud

        def run() -> NDArray[np.float32]:
            with self._terrain_as_of(mark):
                pts = produce()
            cloud = me[0]() if me else None
            if cloud is not None:
                self._clouds.discard(cloud)
            return pts

        cloud = LazyPointCloud(stamp_s, run)
        object.__setattr__(cloud, "_mark", mark)
        me.append(weakref.ref(cloud))
        self._clouds.add(cloud)
        return cloud

    def terrain_changing(self, rows: slice, cols: slice) -> None:
        if not self._clouds:
            self._base += len(self._journal)
            self._journal.clear()
            return
        self._journal.append((rows, cols, self._heights_of()[rows, cols].copy()))
        if len(self._journal) % self.trim_every == 0:
            self._trim()
            if len(self._journal) > self.max_journal:
                self.flush()

    def _trim(self) -> None:
        marks = [getattr(c, "_mark", self._base) for c in self._clouds]
        oldest = min(marks, default=self._base + len(self._journal))
        drop = oldest - self._base
        if drop > 0:
            del self._journal[:drop]
            self._base = oldest

    def flush(self) -> None:
        for cloud in list(self._clouds):
            cloud.evaluate()
        self._clouds.clear()
        self._base += len(self._journal)
        self._journal.clear()

    @property
    def journal_length(self) -> int:
        return len(self._journal)

    @contextlib.contextmanager
    def _terrain_as_of(self, mark: int) -> Iterator[None]:
        patches = self._journal[max(0, mark - self._base) :]
        if not patches:
            yield
            return
        h = self._heights_of()
        now = [h[r, c].copy() for r, c, _ in patches]
        for r, c, old in reversed(patches):
            h[r, c] = old
        try:
            yield
        finally:
            for (r, c, _), cur in zip(patches, now, strict=True):
                h[r, c] = cur
