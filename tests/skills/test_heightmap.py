"""Local heightmaps from point clouds: binning, hole filling, invalid points, queries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.errors import PlanningError
from base.geometry import Pose2D
from base.regions import LocalRegion, RegionShape
from skills.heightmap import LocalHeightmap, fill_holes, finite_points
from skills.machine_port import PointCloud


def plane_cloud(rng: np.random.Generator, n: int, slope: float = 0.1) -> np.ndarray:
    xy = rng.uniform(0.0, 4.0, size=(n, 2))
    return np.column_stack([xy, 1.0 + slope * xy[:, 0]])


def test_max_and_mean_per_cell() -> None:
    pts = np.array([[0.05, 0.05, 1.0], [0.15, 0.15, 3.0], [0.3, 0.05, 2.0]])
    hm_max = LocalHeightmap.from_points(pts, (0.0, 0.0, 0.4, 0.2), 0.2, fill="none")
    hm_mean = LocalHeightmap.from_points(pts, (0.0, 0.0, 0.4, 0.2), 0.2, reduce="mean", fill="none")
    assert hm_max.shape == (1, 2)
    assert hm_max.heights_m[0].tolist() == [3.0, 2.0]
    assert hm_mean.heights_m[0].tolist() == [2.0, 2.0]
    assert hm_max.counts[0].tolist() == [2, 1]
    assert hm_max.n_points == 3


def test_holes_filled_with_highest_neighbour() -> None:
    h = np.array([[1.0, np.nan, 3.0], [np.nan, np.nan, np.nan], [0.0, np.nan, 0.5]])
    out = fill_holes(h, "max")
    assert np.isfinite(out).all()
    assert out[0, 1] == 3.0 and out[1, 1] == 3.0 and out[2, 1] == 0.5
    # never below the observed cells around it
    assert out[1, 0] == 1.0


def test_all_empty_grid_stays_nan() -> None:
    assert np.isnan(fill_holes(np.full((3, 3), np.nan), "max")).all()


def test_non_finite_points_dropped_and_counted() -> None:
    pts = np.array([[0.1, 0.1, 1.0], [np.nan, 0.1, 1.0], [0.1, np.inf, 2.0], [0.3, 0.1, -np.inf]])
    kept, dropped = finite_points(pts)
    assert len(kept) == 1 and dropped == 3
    hm = LocalHeightmap.from_points(
        PointCloud(pts.astype(np.float32), 0.0, dropped_invalid=2), (0.0, 0.0, 0.4, 0.4), 0.2
    )
    assert hm.dropped_invalid == 5
    assert hm.n_points == 1


def test_bad_shapes_and_bounds_are_clear_errors() -> None:
    with pytest.raises(PlanningError, match=r"\(N, 3\)"):
        finite_points(np.zeros((4, 2)))
    with pytest.raises(PlanningError, match="bounds"):
        LocalHeightmap.from_points(np.zeros((1, 3)), (1.0, 0.0, 0.0, 1.0))
    with pytest.raises(PlanningError, match="resolution"):
        LocalHeightmap.from_points(np.zeros((1, 3)), (0.0, 0.0, 1.0, 1.0), resolution_m=0.0)


def test_region_bounds_mask_and_queries() -> None:
    rng = np.random.default_rng(3)
    pts = plane_cloud(rng, 20000, slope=0.0)
    region = LocalRegion.build(
        RegionShape.RECTANGLE,
        0.0,
        2.0,
        1.0,
        3.0,
        Pose2D(0.0, 2.0, 0.0),
        [[-10, -10], [10, -10], [10, 10], [-10, 10]],
    )
    hm = LocalHeightmap.from_points(pts, region, 0.25, reduce="mean")
    mask = hm.region_mask(region)
    assert mask.sum() == pytest.approx(region.area_m2 / hm.cell_area_m2, rel=0.05)
    assert hm.mean(mask) == pytest.approx(1.0, abs=1e-9)
    assert hm.volume_above(0.0, mask) == pytest.approx(region.area_m2, rel=0.05)
    assert np.isnan(hm.height_at(np.array([[100.0, 100.0]])))[0]


def test_rotated_frame_keeps_heights() -> None:
    rng = np.random.default_rng(4)
    pts = plane_cloud(rng, 40000, slope=0.2)
    frame = Pose2D(2.0, 2.0, math.radians(35.0))
    hm = LocalHeightmap.from_points(pts, (-1.0, -1.0, 1.0, 1.0), 0.1, frame=frame, reduce="mean")
    centres = hm.centres_map()
    expect = 1.0 + 0.2 * centres[..., 0]
    assert np.nanmax(np.abs(hm.heights_m - expect)) < 0.2 * 0.1  # within half a cell of slope


@given(st.integers(min_value=0, max_value=10_000), st.floats(0.05, 0.5))
def test_filled_map_never_below_its_observed_minimum(seed: int, res: float) -> None:
    rng = np.random.default_rng(seed)
    pts = plane_cloud(rng, 50, slope=0.3)
    hm = LocalHeightmap.from_points(pts, (0.0, 0.0, 4.0, 4.0), res)
    observed = hm.heights_m[hm.observed]
    assert np.isfinite(hm.heights_m).all()
    assert hm.heights_m.min() >= observed.min() - 1e-12
    assert hm.heights_m.max() <= observed.max() + 1e-12
    assert hm.counts.sum() == hm.n_points == 50
