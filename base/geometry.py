"""Planar geometry shared by planners, skills and the simulator (pure numpy).

Poses follow REP-103: x forward, y left, heading counter-clockwise from the map x axis.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Point = tuple[float, float]


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(a: ArrayLike) -> FloatArray:
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the map frame."""

    x: float
    y: float
    heading_rad: float

    def to_local(self, points: ArrayLike) -> FloatArray:
        """Map-frame points (N, 2+) to this pose's frame (x forward, y left); extra columns kept."""
        p = np.asarray(points, dtype=float)
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        dx, dy = p[..., 0] - self.x, p[..., 1] - self.y
        out = p.copy()
        out[..., 0] = c * dx + s * dy
        out[..., 1] = -s * dx + c * dy
        return out

    def to_map(self, points: ArrayLike) -> FloatArray:
        """Points in this pose's frame (N, 2+) to the map frame; extra columns kept."""
        p = np.asarray(points, dtype=float)
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        out = p.copy()
        out[..., 0] = self.x + c * p[..., 0] - s * p[..., 1]
        out[..., 1] = self.y + s * p[..., 0] + c * p[..., 1]
        return out

    def point_to_map(self, x: float, y: float) -> Point:
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return (self.x + c * x - s * y, self.y + s * x + c * y)

    def compose(self, x: float, y: float, dheading: float = 0.0) -> Pose2D:
        """The pose at local offset (x, y) turned by ``dheading``."""
        px, py = self.point_to_map(x, y)
        return Pose2D(px, py, wrap_angle(self.heading_rad + dheading))

    def distance(self, other: Pose2D) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)


def polygon_area(poly: ArrayLike) -> float:
    """Area (m^2, unsigned) of a polygon given as (N, 2); 0 for fewer than 3 corners."""
    p = np.asarray(poly, dtype=float)
    if len(p) < 3:
        return 0.0
    return float(shapely.area(shapely.polygons(p[:, :2])))


def points_in_polygon(
    points: ArrayLike, poly: ArrayLike, tol_m: float | None = None
) -> NDArray[np.bool_]:
    """Which points (..., 2+) lie in the polygon (N, 2), vectorised (``shapely.contains_xy``).

    With ``tol_m`` None, the interior only; with a distance, inside-or-on the polygon grown by
    ``tol_m`` (shrunk for a negative one) with mitred corners: for a convex polygon, points up
    to ``tol_m`` outside every edge's line.
    """
    pts = np.asarray(points, dtype=float)
    if np.asarray(poly).shape[0] < 3:
        return np.zeros(pts.shape[:-1], dtype=bool)
    shape = _prepared(_key(poly), tol_m)
    x, y = pts[..., 0], pts[..., 1]
    if tol_m is None:
        return np.asarray(shapely.contains_xy(shape, x, y), dtype=bool)
    return np.asarray(shapely.intersects_xy(shape, x, y), dtype=bool)


def _key(poly: ArrayLike) -> tuple[tuple[float, float], ...]:
    if isinstance(poly, tuple):
        return poly
    return tuple(map(tuple, np.asarray(poly, dtype=float)[:, :2].tolist()))


@functools.lru_cache(maxsize=512)
def _prepared(poly: tuple[tuple[float, float], ...], tol_m: float | None) -> shapely.Geometry:
    """The polygon (grown by ``tol_m``), prepared for many point queries."""
    shape = shapely.Polygon(poly)
    if tol_m:
        shape = shapely.buffer(shape, tol_m, join_style="mitre", mitre_limit=1e6)
    shapely.prepare(shape)
    return shape


def clip_polygon(subject: ArrayLike, clip: ArrayLike) -> FloatArray:
    """Sutherland-Hodgman: ``subject`` (any simple polygon) clipped by convex CCW ``clip``.

    Vectorised per clip edge: each vertex emits the edge crossing from its predecessor (if the
    two lie on different sides) and then itself (if inside), in order. Not ``shapely``'s
    intersection: that drops the repeated corners this emits (an annulus sector from r = 0
    clipped to a band gives its apex three times), and ``LocalRegion.centroid_map`` is the mean
    of these corners, so every region's bearing, and with it every dig, would change.
    """
    out = np.asarray(subject, dtype=float).reshape(-1, 2)
    corners = np.asarray(clip, dtype=float).tolist()
    for k, (ax, ay) in enumerate(corners):
        bx, by = corners[(k + 1) % len(corners)]
        if len(out) == 0:
            break
        sp = (bx - ax) * (out[:, 1] - ay) - (by - ay) * (out[:, 0] - ax)
        inside = sp >= 0
        if inside.all():
            continue
        prev = np.concatenate([out[-1:], out[:-1]])
        sq = np.concatenate([sp[-1:], sp[:-1]])
        cross = inside != (sq >= 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(cross, sq / (sq - sp), 0.0)
        hit = prev + t[:, None] * (out - prev)
        pair = np.empty((len(out), 2, 2))
        pair[:, 0], pair[:, 1] = hit, out
        keep = np.empty((len(out), 2), dtype=bool)
        keep[:, 0], keep[:, 1] = cross, inside
        out = pair[keep]
    return out.reshape(-1, 2)


def rectangle(centre: Point, heading_rad: float, length_m: float, width_m: float) -> FloatArray:
    """Corners (CCW) of a rectangle centred at ``centre`` with its length along ``heading_rad``."""
    pose = Pose2D(centre[0], centre[1], heading_rad)
    hl, hw = length_m / 2.0, width_m / 2.0
    return pose.to_map(np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]]))


def annulus_sector(
    r_min: float, r_max: float, alpha: float, beta: float, step_rad: float = math.radians(3.0)
) -> FloatArray:
    """Polygon (CCW, local frame) of the annulus sector |bearing - alpha| <= beta/2."""
    n = max(2, math.ceil(beta / step_rad) + 1)
    a = np.linspace(alpha - beta / 2.0, alpha + beta / 2.0, n)
    outer = np.stack([r_max * np.cos(a), r_max * np.sin(a)], axis=1)
    inner = np.stack([r_min * np.cos(a[::-1]), r_min * np.sin(a[::-1])], axis=1)
    return np.concatenate([outer, inner])


def as_points(seq: Sequence[Sequence[float]] | NDArray[np.float64]) -> tuple[Point, ...]:
    """A hashable, JSON-friendly tuple of (x, y) floats."""
    if isinstance(seq, np.ndarray):
        return tuple(map(tuple, seq[:, :2].tolist()))
    return tuple((float(p[0]), float(p[1])) for p in seq)
