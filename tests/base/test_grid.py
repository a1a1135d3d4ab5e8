"""GridGeometry, the cell layout the terrain, heightmap, occupancy grid and terrain memory share."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.grid import GridGeometry
from sim.terrain import Terrain
from skills.heightmap import LocalHeightmap
from skills.occupancy import OccupancyGrid
from skills.terrain_memory import TerrainMemory

coords = st.floats(-50.0, 50.0, allow_nan=False)
grids = st.builds(
    GridGeometry,
    st.tuples(coords, coords),
    st.sampled_from([0.05, 0.1, 0.2, 0.25, 0.5]),
    st.tuples(st.integers(1, 40), st.integers(1, 40)),
)


@given(grids)
def test_every_centre_lies_in_its_own_cell(grid: GridGeometry) -> None:
    centres = grid.centres()
    iy, ix = grid.cell_of(centres)
    ny, nx = grid.shape
    assert (iy == np.arange(ny)[:, None]).all() and (ix == np.arange(nx)[None, :]).all()
    assert grid.in_grid(iy, ix).all() and grid.contains(centres).all()


@given(grids, st.tuples(coords, coords, coords, coords))
def test_window_holds_exactly_the_centres_in_the_box(grid: GridGeometry, box: tuple) -> None:
    x0, x1 = sorted(box[:2])
    y0, y1 = sorted(box[2:])
    rows, cols = grid.window(x0, y0, x1, y1)
    c = grid.centres()
    inside = (c[..., 0] >= x0) & (c[..., 0] <= x1) & (c[..., 1] >= y0) & (c[..., 1] <= y1)
    picked = np.zeros(grid.shape, dtype=bool)
    picked[rows, cols] = True
    # cell centres within a rounding error of the box edge may fall either way
    r = grid.resolution_m
    edge = (
        (np.abs(c[..., 0] - x0) < 1e-9 * r + 1e-9)
        | (np.abs(c[..., 0] - x1) < 1e-9 * r + 1e-9)
        | (np.abs(c[..., 1] - y0) < 1e-9 * r + 1e-9)
        | (np.abs(c[..., 1] - y1) < 1e-9 * r + 1e-9)
    )
    assert ((picked == inside) | edge).all()


def test_points_outside_fall_outside() -> None:
    grid = GridGeometry((-1.0, 2.0), 0.5, (4, 6))
    assert grid.bounds == (-1.0, 2.0, 2.0, 4.0)
    assert grid.size_m == (3.0, 2.0)
    iy, ix = grid.cell_of(np.array([[-1.01, 2.5], [1.99, 3.99], [2.0, 3.0], [0.0, 1.99]]))
    assert grid.in_grid(iy, ix).tolist() == [False, True, False, False]
    with pytest.raises(ValueError, match="resolution"):
        GridGeometry((0.0, 0.0), 0.0, (2, 2))


def test_the_four_grids_share_it() -> None:
    terrain = Terrain.flat(-2.0, -3.0, 4.0, 6.0, 0.1)
    assert terrain.grid == GridGeometry((-2.0, -3.0), 0.1, (60, 40))
    hm = LocalHeightmap.from_points(np.array([[0.0, 0.0, 1.0]]), (-1.0, -1.0, 1.0, 1.0), 0.5)
    assert hm.grid == GridGeometry((-1.0, -1.0), 0.5, (4, 4))
    occ = OccupancyGrid.from_occupied(np.zeros((3, 5)), origin_xy=(1.0, 2.0), resolution_m=0.25)
    assert occ.grid == GridGeometry((1.0, 2.0), 0.25, (3, 5))
    mem = TerrainMemory([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]], margin_m=0.0)
    assert mem.grid == GridGeometry((0.0, 0.0), 0.1, (10, 20))
    for g in (terrain.grid, hm.grid, occ.grid, mem.grid):
        assert np.allclose(g.centres()[0, 0], np.array(g.origin_xy) + g.resolution_m / 2)
