"""Independent checks of BMSP paths, shared by the planner tests.

They do not use the planners' disk cover: a pose collides when an occupied cell centre lies in
its exact track rectangle, or when the rectangle leaves the grid.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.spatial import cKDTree

from base.geometry import points_in_polygon
from skills.occupancy import OccupancyGrid


def densify(poses: np.ndarray, step_m: float = 0.05) -> np.ndarray:
    """Poses every ``step_m`` or less between consecutive poses (heading by the short way)."""
    out = [poses[:1]]
    for a, b in itertools.pairwise(poses):
        n = max(1, math.ceil(math.hypot(*(b[:2] - a[:2])) / step_m))
        t = (np.arange(1, n + 1) / n)[:, None]
        dh = math.remainder(b[2] - a[2], 2 * math.pi)
        seg = np.hstack([a[:2] + t * (b[:2] - a[:2]), a[2] + t * dh])
        out.append(seg)
    return np.concatenate(out)


def colliding_poses(poses: np.ndarray, grid: OccupancyGrid) -> np.ndarray:
    """Indices of poses whose exact rectangle holds an occupied cell centre or leaves the grid."""
    fp = grid.footprint
    assert fp is not None
    centres = grid.cell_centres()[grid.occupied]
    tree = cKDTree(centres) if len(centres) else None
    reach = math.hypot(fp.length_m, fp.width_m) / 2.0 + fp.margin_m
    x0, y0, x1, y1 = grid.bounds
    bad = []
    for i, p in enumerate(poses):
        corners = fp.corners(p)
        if (
            corners[:, 0].min() < x0
            or corners[:, 0].max() > x1
            or corners[:, 1].min() < y0
            or corners[:, 1].max() > y1
        ):
            bad.append(i)
            continue
        if tree is None:
            continue
        near = tree.query_ball_point(p[:2], reach)
        if near and points_in_polygon(centres[near], corners, tol_m=0.0).any():
            bad.append(i)
    return np.asarray(bad, dtype=int)


def assert_collision_free(poses: np.ndarray, grid: OccupancyGrid) -> None:
    dense = densify(np.asarray(poses, dtype=float))
    bad = colliding_poses(dense, grid)
    assert len(bad) == 0, f"{len(bad)} of {len(dense)} poses collide, first {dense[bad[0]]}"


def curvatures(poses: np.ndarray) -> np.ndarray:
    """|heading change| / distance between consecutive poses; inf for a turn on the spot."""
    p = np.asarray(poses, dtype=float)
    ds = np.hypot(*np.diff(p[:, :2], axis=0).T)
    dh = np.abs(np.remainder(np.diff(p[:, 2]) + np.pi, 2 * np.pi) - np.pi)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(ds > 1e-9, dh / ds, np.where(dh > 1e-9, np.inf, 0.0))
    return k


def assert_turning_radius(poses: np.ndarray, radius_m: float, rel_tol: float = 0.01) -> None:
    k = curvatures(poses)
    assert k.max() <= (1.0 + rel_tol) / radius_m, (
        f"turns with radius {1.0 / k.max():.3f} m < {radius_m} m at step {int(k.argmax())}"
    )
