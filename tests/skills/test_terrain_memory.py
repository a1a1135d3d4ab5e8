"""The terrain memory: LiDAR cells take the latest scan, the bucket carves what it took."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from skills.terrain_memory import TerrainMemory

ZONE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]])


def grid_points(h: float, x0=0.0, x1=4.0, y0=0.0, y1=2.0, step=0.05):
    xs, ys = np.meshgrid(np.arange(x0, x1, step) + step / 2, np.arange(y0, y1, step) + step / 2)
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, h)])


def test_latest_scan_wins_and_unseen_cells_are_unknown():
    mem = TerrainMemory(ZONE, margin_m=0.0)
    assert len(mem.points()) == 0
    mem.integrate(grid_points(0.5, x1=2.0))
    assert 0.4 < mem.known_fraction < 0.6
    mem.integrate(grid_points(0.2, x1=1.0))
    pts = mem.points()
    assert np.allclose(pts[pts[:, 0] < 1.0, 2], 0.2) and np.allclose(pts[pts[:, 0] > 1.05, 2], 0.5)


def test_points_outside_the_zone_are_ignored():
    mem = TerrainMemory(ZONE, margin_m=0.0)
    assert mem.integrate(grid_points(1.0, x0=10.0, x1=12.0)) == 0
    assert mem.integrate(np.array([[1.0, 1.0, np.nan]])) == 0


def test_carve_lowers_the_strip_to_the_teeth_until_the_bucket_is_full():
    mem = TerrainMemory(ZONE, margin_m=0.0)
    mem.integrate(grid_points(0.5))
    path = np.array([[3.5, 1.0, 0.0], [0.5, 1.0, 0.0]])  # 3 m drag at 0.5 m depth
    full = mem.carve(path, width_m=1.0)
    assert full == pytest.approx(3.0 * 1.0 * 0.5, rel=0.15)
    mem2 = TerrainMemory(ZONE, margin_m=0.0)
    mem2.integrate(grid_points(0.5))
    assert mem2.carve(path, width_m=1.0, volume_m3=0.5) == pytest.approx(0.5)
    h = mem2.heights
    # carved in path order: the start of the drag (x ~ 3.5) is down, its end (x ~ 0.5) is not
    col = lambda x: int(x / mem2.res)  # noqa: E731
    assert np.nanmin(h[:, col(3.4)]) == pytest.approx(0.0) and np.nanmin(h[:, col(0.6)]) == 0.5


@given(st.floats(0.0, 2.0), st.floats(0.1, 1.5))
def test_carve_never_raises_and_never_goes_below_the_teeth(z, width):
    mem = TerrainMemory(ZONE, margin_m=0.0)
    mem.integrate(grid_points(1.0))
    before = mem.heights.copy()
    mem.carve(np.array([[3.8, 0.3, z], [0.2, 1.7, z]]), width_m=width)
    assert (mem.heights <= before + 1e-12).all()
    assert (mem.heights >= min(z, 1.0) - 1e-12).all()
