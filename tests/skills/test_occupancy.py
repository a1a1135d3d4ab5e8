from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.errors import InputError, PlanningError
from skills.occupancy import Footprint, OccupancyGrid, occupancy_from_points
from tests.skills.bmsp_checks import colliding_poses

FOOTPRINT = (4.45, 3.17)


def ground_cloud(
    rng: np.random.Generator, size_m: float = 20.0, n: int = 40_000, slope: float = 0.0
) -> np.ndarray:
    xy = rng.uniform(0.0, size_m, size=(n, 2))
    z = slope * xy[:, 0] + rng.normal(0.0, 0.01, n)
    return np.column_stack([xy, z])


def box_points(
    rng: np.random.Generator,
    lo: tuple[float, float],
    hi: tuple[float, float],
    top_m: float,
    base_fn=lambda xy: 0.0,
    n: int = 4000,
) -> np.ndarray:
    xy = rng.uniform(lo, hi, size=(n, 2))
    return np.column_stack([xy, np.full(n, top_m) + base_fn(xy)])


def test_a_box_on_flat_ground_is_occupied_and_the_ground_is_not():
    rng = np.random.default_rng(1)
    pts = np.concatenate([ground_cloud(rng), box_points(rng, (8.0, 8.0), (10.0, 10.0), 1.0)])
    grid, stats = occupancy_from_points(pts, origin_xy=(0.0, 0.0), size_m=20.0)
    assert grid.shape == (80, 80)
    assert grid.occupied[33:39, 33:39].all()  # inside the box
    assert not grid.occupied[:20, :20].any()  # flat ground far from it
    assert not grid.is_free((9.0, 9.0)) and grid.is_free((2.0, 2.0))
    assert stats.dropped_invalid == 0 and stats.points_in == len(pts)
    assert stats.cells_step > 0 and abs(stats.ground_z_median_m) < 0.05


def test_nan_and_inf_points_are_dropped_and_counted():
    rng = np.random.default_rng(2)
    pts = ground_cloud(rng, n=5000)
    pts[::10, 2] = np.nan
    pts[5::50, 0] = np.inf
    grid, stats = occupancy_from_points(pts, origin_xy=(0.0, 0.0), size_m=20.0)
    expected = int((~np.isfinite(pts).all(axis=1)).sum())
    assert stats.dropped_invalid == expected > 0
    assert stats.points_in == len(pts) - expected
    assert not grid.occupied.any()


def test_empty_and_all_nan_clouds_raise_clear_errors():
    with pytest.raises(PlanningError, match="point cloud is empty"):
        occupancy_from_points(np.empty((0, 3)), origin_xy=(0.0, 0.0), size_m=10.0)
    with pytest.raises(PlanningError, match="all 7 were NaN/inf"):
        occupancy_from_points(np.full((7, 3), np.nan), origin_xy=(0.0, 0.0), size_m=10.0)
    with pytest.raises(PlanningError, match="inside the"):
        occupancy_from_points([[100.0, 100.0, 0.0]], origin_xy=(0.0, 0.0), size_m=10.0)
    with pytest.raises(InputError, match=r"points_map.*\(N, 3\)"):
        occupancy_from_points(np.zeros((5, 2)), origin_xy=(0.0, 0.0), size_m=10.0)


def test_local_ground_follows_a_gentle_slope():
    rng = np.random.default_rng(3)
    slope = math.tan(math.radians(5.0))  # 1.75 m rise over the 20 m grid
    ground = ground_cloud(rng, slope=slope)
    box = box_points(rng, (12.0, 8.0), (14.0, 10.0), 1.0, base_fn=lambda xy: slope * xy[:, 0])
    pts = np.concatenate([ground, box])
    local, _ = occupancy_from_points(pts, origin_xy=(0.0, 0.0), size_m=20.0)
    assert local.occupied[33:39, 49:55].all()
    assert not local.occupied[:, 70:].any()  # high end of the slope is still ground
    fixed, _ = occupancy_from_points(pts, origin_xy=(0.0, 0.0), size_m=20.0, ground_z=0.0)
    assert fixed.occupied[:, 70:].mean() > 0.98  # against z = 0 it stands too high (the few
    # cells no point fell in are unknown and count as free)


def test_steep_slopes_are_occupied_even_below_the_step_height():
    x = (np.arange(80) + 0.5) * 0.25
    ramp = np.clip((x - 8.0) * math.tan(math.radians(30.0)), 0.0, 0.4)
    heights = np.tile(ramp, (80, 1))
    grid = OccupancyGrid.from_heightmap(heights, max_step_m=0.5, max_slope_deg=20.0)
    assert grid.occupied[:, 33:34].all()  # on the 30 degree ramp
    assert not grid.occupied[:, :30].any() and not grid.occupied[:, 40:].any()


def test_outside_the_grid_is_occupied_for_points_and_poses():
    grid = OccupancyGrid.from_occupied(
        np.zeros((40, 40), bool), origin_xy=(5.0, -5.0), footprint=FOOTPRINT
    )
    assert grid.bounds == (5.0, -5.0, 15.0, 5.0)
    assert not grid.is_free((4.9, 0.0)) and grid.is_free((5.1, 0.0))
    assert grid.pose_free(10.0, 0.0, 0.0)
    assert not grid.pose_free(6.0, 0.0, 0.0)  # the tracks would stick out of the grid
    ix, iy = grid.world_to_cell(np.array([[5.0, -5.0], [5.26, -4.74]]))
    assert ix.tolist() == [0, 1] and iy.tolist() == [0, 1]


def test_footprint_needs_positive_dimensions():
    with pytest.raises(InputError, match="footprint"):
        OccupancyGrid.from_occupied(np.zeros((4, 4), bool), footprint=(0.0, 2.0))
    with pytest.raises(InputError, match="no footprint"):
        OccupancyGrid.from_occupied(np.zeros((4, 4), bool)).footprint_free([[0.5, 0.5, 0.0]])


def test_disk_cover_contains_the_rectangle():
    fp = Footprint(*FOOTPRINT)
    corners = fp.corners((0.0, 0.0, 0.0))
    edge = np.concatenate([np.linspace(corners[i], corners[(i + 1) % 4], 50) for i in range(4)])
    d = np.hypot(edge[:, None, 0] - fp.disk_offsets_m[None, :], edge[:, None, 1])
    assert (d.min(axis=1) <= fp.disk_radius_m + 1e-9).all()


@given(seed=st.integers(0, 10_000), density=st.floats(0.002, 0.05))
def test_a_free_pose_never_has_an_obstacle_in_its_rectangle(seed, density):
    rng = np.random.default_rng(seed)
    occupied = rng.random((80, 80)) < density
    grid = OccupancyGrid.from_occupied(occupied, footprint=FOOTPRINT)
    poses = np.column_stack(
        [rng.uniform(0, 20, 300), rng.uniform(0, 20, 300), rng.uniform(-math.pi, math.pi, 300)]
    )
    free = grid.footprint_free(poses)
    assert len(colliding_poses(poses[free], grid)) == 0
    scalar = [grid.pose_free(*p) for p in poses]
    assert scalar == free.tolist()
