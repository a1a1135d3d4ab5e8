"""Local task regions (paper section 3.1): sector or rectangle in the base frame of a route point.

A region is defined by its centre swing angle ``alpha_rad``, its angle range (sector) or width
(rectangle) ``beta``, and its near and remote distances ``r_min_m`` / ``r_max_m``, relative to the
``anchor`` pose (the route point). It is additionally clipped to a convex polygon in the map frame
(the task zone, or one column of it), so it never reaches outside the zone. Because membership is
decided in the map frame, the region stays fixed while the base drifts; ``seen_from`` recomputes
its local parameters from the current base pose before each dig-dump cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.geometry import (
    FloatArray,
    Point,
    Pose2D,
    annulus_sector,
    as_points,
    clip_polygon,
    points_in_polygon,
    polygon_area,
    rectangle,
    wrap_angles,
)


class RegionShape(str, Enum):
    SECTOR = "sector"
    RECTANGLE = "rectangle"


@dataclass(frozen=True)
class LocalParams:
    """A region's parameters as seen from some base pose."""

    alpha_rad: float
    half_angle_rad: float
    r_near_m: float
    r_far_m: float


@dataclass(frozen=True)
class LocalRegion:
    """One material-removal sub-task region, anchored in the map frame."""

    shape: RegionShape
    alpha_rad: float
    beta: float
    r_min_m: float
    r_max_m: float
    anchor: Pose2D
    clip_map: tuple[Point, ...]
    polygon_map: tuple[Point, ...]

    @staticmethod
    def build(
        shape: RegionShape,
        alpha_rad: float,
        beta: float,
        r_min_m: float,
        r_max_m: float,
        anchor: Pose2D,
        clip_map: ArrayLike,
    ) -> LocalRegion:
        """Make a region and its clipped outline polygon."""
        clip = np.asarray(clip_map, dtype=float)
        local = shape_polygon(shape, alpha_rad, beta, r_min_m, r_max_m)
        poly = clip_polygon(anchor.to_map(local), clip)
        return LocalRegion(
            shape, alpha_rad, beta, r_min_m, r_max_m, anchor, as_points(clip), as_points(poly)
        )

    @staticmethod
    def from_local_outline(
        shape: RegionShape,
        alpha_rad: float,
        beta: float,
        r_min_m: float,
        r_max_m: float,
        anchor: Pose2D,
        clip_map: ArrayLike,
        outline_local: ArrayLike,
    ) -> LocalRegion:
        """Make a region whose clipped outline the caller already computed in the anchor frame."""
        return LocalRegion(
            shape,
            alpha_rad,
            beta,
            r_min_m,
            r_max_m,
            anchor,
            as_points(np.asarray(clip_map, dtype=float)),
            as_points(anchor.to_map(np.asarray(outline_local, dtype=float))),
        )

    @property
    def area_m2(self) -> float:
        return abs(polygon_area(self.polygon_map))

    @property
    def centroid_map(self) -> Point:
        p = np.asarray(self.polygon_map)
        return (
            (float(p[:, 0].mean()), float(p[:, 1].mean()))
            if len(p)
            else (self.anchor.x, self.anchor.y)
        )

    def contains(self, points_map: ArrayLike, tol_m: float = 1e-9) -> NDArray[np.bool_]:
        """Which map-frame points (N, 2+) lie in the region (exact, not the outline polygon)."""
        pts = np.asarray(points_map, dtype=float)
        local = self.anchor.to_local(pts[..., :2])
        x, y = local[..., 0], local[..., 1]
        if self.shape is RegionShape.SECTOR:
            rho = np.hypot(x, y)
            bearing = wrap_angles(np.arctan2(y, x) - self.alpha_rad)
            ok = (rho >= self.r_min_m - tol_m) & (rho <= self.r_max_m + tol_m)
            ok &= np.abs(bearing) <= self.beta / 2.0 + tol_m / max(self.r_min_m, 1e-6)
        else:
            c, s = math.cos(self.alpha_rad), math.sin(self.alpha_rad)
            along, across = c * x + s * y, -s * x + c * y
            ok = (along >= self.r_min_m - tol_m) & (along <= self.r_max_m + tol_m)
            ok &= np.abs(across) <= self.beta / 2.0 + tol_m
        # the clip polygon only for the points the shape keeps (the same mask, less work)
        keep = np.array(ok, dtype=bool).reshape(-1)
        flat = pts[..., :2].reshape(-1, 2)
        keep[keep] = points_in_polygon(flat[keep], self.clip_map, tol_m=tol_m)
        return keep.reshape(np.shape(ok))

    def seen_from(self, base: Pose2D) -> LocalParams:
        """Local parameters of this (map-fixed) region from the current base pose."""
        poly = base.to_local(np.asarray(self.polygon_map))
        cx, cy = base.to_local(np.asarray([self.centroid_map]))[0, :2]
        alpha = math.atan2(cy, cx)
        bearings = wrap_angles(np.arctan2(poly[:, 1], poly[:, 0]) - alpha)
        dist = np.hypot(poly[:, 0], poly[:, 1])
        return LocalParams(
            alpha, float(np.abs(bearings).max()), float(dist.min()), float(dist.max())
        )


def shape_polygon(
    shape: RegionShape, alpha: float, beta: float, r_min: float, r_max: float
) -> FloatArray:
    if shape is RegionShape.SECTOR:
        return annulus_sector(r_min, r_max, alpha, beta)
    along = (r_min + r_max) / 2.0
    centre = (along * math.cos(alpha), along * math.sin(alpha))
    return rectangle(centre, alpha, r_max - r_min, beta)
