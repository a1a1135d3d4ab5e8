"""Point-in-polygon and areas (shapely 2) against the half-plane definition, as properties."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from base.geometry import points_in_polygon, polygon_area, rectangle


def half_plane_distance(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Largest distance of each point outside an edge line of a convex CCW polygon (< 0 inside)."""
    out = np.full(len(points), -np.inf)
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        d = b - a
        n = np.array([d[1], -d[0]]) / math.hypot(*d)  # outward normal of a CCW edge
        out = np.maximum(out, (points - a) @ n)
    return out


rects = st.tuples(
    st.floats(-20, 20),
    st.floats(-20, 20),
    st.floats(-math.pi, math.pi),
    st.floats(0.5, 10),
    st.floats(0.5, 10),
)


@given(rects, st.sampled_from([None, 0.0, 0.05, 0.3, -0.1]), st.integers(0, 2**31))
def test_membership_is_the_half_plane_test_grown_by_the_tolerance(rect, tol, seed) -> None:
    cx, cy, heading, length, width = rect
    corners = rectangle((cx, cy), heading, length, width)
    pts = np.random.default_rng(seed).uniform(-1, 1, (2000, 2)) * 8.0 + (cx, cy)
    dist = half_plane_distance(pts, corners)
    got = points_in_polygon(pts, corners, tol_m=tol)
    limit = 0.0 if tol is None else tol
    clear = np.abs(dist - limit) > 1e-9  # points on the (grown) edge may fall either way
    assert (got[clear] == (dist[clear] < limit if tol is None else dist[clear] <= limit)).all()
    assert math.isclose(polygon_area(corners), length * width, rel_tol=1e-12)
    # unsigned: the clockwise outline has the same area
    assert math.isclose(polygon_area(corners[::-1]), length * width, rel_tol=1e-12)
