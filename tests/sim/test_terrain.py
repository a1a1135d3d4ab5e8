"""Terrain: queries, the cut / deposit / relax contract, conservation, the hard layer, render."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.errors import SimulationError
from base.geometry import Pose2D, rectangle
from base.regions import LocalRegion, RegionShape
from sim.render import render_terrain
from sim.terrain import Terrain

RES = 0.1


def flat(w: float = 10.0, length: float = 8.0, z: float = 0.0) -> Terrain:
    return Terrain.flat(0.0, 0.0, w, length, resolution_m=RES, height_m=z)


def test_flat_grid_and_cell_centres() -> None:
    t = Terrain.flat(-2.0, 1.0, 3.0, 2.0, resolution_m=0.5, height_m=1.5)
    assert t.shape == (4, 6)
    c = t.cell_centres()
    assert c.shape == (24, 2)
    assert tuple(c[0]) == (-1.75, 1.25) and tuple(c[-1]) == (0.75, 2.75)
    assert t.bounds == (-2.0, 1.0, 1.0, 3.0)
    assert t.total_volume_m3(0.0) == pytest.approx(1.5 * 3.0 * 2.0)


def test_height_at_is_bilinear_between_centres() -> None:
    h = np.arange(12.0).reshape(3, 4)  # h = 4 iy + ix
    t = Terrain(h, origin_xy=(0.0, 0.0), resolution_m=1.0)
    pts = np.array([[0.5, 0.5], [1.0, 0.5], [1.25, 1.75], [-5.0, -5.0], [9.0, 9.0]])
    expect = [0.0, 0.5, 4 * 1.25 + 0.75, 0.0, 11.0]
    assert t.height_at(pts) == pytest.approx(expect)
    assert [t.height_at_xy(x, y) for x, y in pts] == pytest.approx(expect)


def test_add_pile_box_and_trapezoid_volumes() -> None:
    t = flat(20.0, 20.0)
    box = t.add_pile(rectangle((5.0, 5.0), 0.0, 4.0, 2.0), 0.5)
    assert box == pytest.approx(4.0 * 2.0 * 0.5, rel=0.02)
    slope = 45.0
    trap = t.add_pile(rectangle((14.0, 14.0), 0.0, 6.0, 6.0), 1.0, side_slope_deg=slope)
    # frustum of a square pyramid: top 4 x 4, bottom 6 x 6, height 1
    frustum = 1.0 / 3.0 * (16 + 36 + math.sqrt(16 * 36))
    assert trap == pytest.approx(frustum, rel=0.03)
    assert np.array_equal(t.ground, np.zeros_like(t.ground)), "design surface kept"
    assert t.stats_in_polygon(rectangle((14.0, 14.0), 0.0, 3.0, 3.0)).max_m == pytest.approx(1.0)


def test_stats_in_polygon_sector_and_region() -> None:
    t = flat(20.0, 20.0)
    t.add_pile(rectangle((10.0, 10.0), 0.0, 4.0, 4.0), 2.0)
    s = t.stats_in_polygon(rectangle((10.0, 10.0), 0.0, 8.0, 8.0), reference_m=0.5)
    assert s.max_m == 2.0
    assert s.mean_m == pytest.approx(2.0 * 16 / 64, rel=1e-6)
    assert s.volume_above_m3 == pytest.approx(1.5 * 16, rel=1e-6)
    assert s.area_m2 == pytest.approx(64.0)
    pose = Pose2D(5.0, 10.0, 0.0)
    sec = t.stats_in_sector(pose, 3.0, 7.0, 0.0, math.radians(40.0))
    assert sec.max_m == 2.0 and 0 < sec.mean_m < 2.0
    area = 0.5 * math.radians(40.0) * (7.0**2 - 3.0**2)
    assert sec.area_m2 == pytest.approx(area, rel=0.03)
    region = LocalRegion.build(
        RegionShape.SECTOR,
        0.0,
        math.radians(40.0),
        3.0,
        7.0,
        pose,
        rectangle((10.0, 10.0), 0.0, 20.0, 20.0),
    )
    reg = t.stats_in_region(region)
    assert reg.cells == sec.cells and reg.max_m == sec.max_m
    empty = t.stats_in_polygon(rectangle((-50.0, -50.0), 0.0, 1.0, 1.0))
    assert empty.cells == 0 and math.isnan(empty.max_m)


def test_cut_lowers_swept_cells_to_the_teeth_path() -> None:
    t = flat(z=1.0)
    before = t.heights.copy()
    removed = t.cut_strip((6.0, 4.0, 0.6), (4.0, 4.0, 0.4), (0.0, 1.0), 1.0, 100.0)
    changed = t.heights != before
    ys = t.cell_centres()[:, 1].reshape(t.shape)
    xs = t.cell_centres()[:, 0].reshape(t.shape)
    assert (np.abs(ys[changed] - 4.0) <= 0.5).all()
    assert ((xs[changed] >= 4.0) & (xs[changed] <= 6.0)).all()
    # lowered to the linearly interpolated teeth height
    expect = 0.4 + (xs[changed] - 4.0) / 2.0 * 0.2
    assert t.heights[changed] == pytest.approx(expect)
    assert removed == pytest.approx((before - t.heights).sum() * RES**2, rel=1e-12)
    assert removed == pytest.approx(2.0 * 1.0 * 0.5, rel=0.06)


def test_cut_stops_when_the_bucket_is_full_in_the_order_met() -> None:
    t = flat(z=1.0)
    before = t.heights.copy()
    removed = t.cut_strip((6.0, 4.0, 0.5), (4.0, 4.0, 0.5), (0.0, 1.0), 1.0, 0.3)
    assert removed == pytest.approx(0.3, rel=1e-12)
    xs = t.cell_centres()[:, 0].reshape(t.shape)
    cut = t.heights < before
    assert xs[cut].min() > 5.0, "soil nearest where the teeth started is taken first"
    assert t.cut_strip((6.0, 4.0, 0.5), (4.0, 4.0, 0.5), (0.0, 1.0), 1.0, 0.0) == 0.0


def test_cut_never_goes_below_the_hard_layer() -> None:
    t = flat(z=1.0)
    t.set_hard_layer(0.3)  # rock 0.3 m under the design surface z = 1.0: at z = 0.7
    assert t.hard_z is not None and float(t.hard_z.max()) == pytest.approx(0.7)
    t.cut_strip((6.0, 4.0, 0.0), (4.0, 4.0, 0.0), (0.0, 1.0), 1.0, 100.0)
    assert float(t.heights.min()) == pytest.approx(0.7)


def test_deposit_forms_a_repose_pile_and_keeps_volume() -> None:
    t = flat(z=0.0)
    added = t.deposit((5.05, 4.05), 1.19, repose_deg=35.0)  # a cell centre: the apex
    assert added == pytest.approx(1.19, rel=1e-12)
    assert t.total_volume_m3(0.0) == pytest.approx(1.19, rel=1e-12)
    gy, gx = np.gradient(t.heights, RES)
    assert float(np.hypot(gx, gy).max()) <= math.tan(math.radians(35.0)) * 1.08
    r = (3 * 1.19 / (math.pi * math.tan(math.radians(35.0)))) ** (1 / 3)
    assert float(t.heights.max()) == pytest.approx(r * math.tan(math.radians(35.0)), rel=0.05)


def test_deposit_into_a_hole_fills_it() -> None:
    t = flat(z=1.0)
    t.cut_strip((6.0, 4.0, 0.0), (4.0, 4.0, 0.0), (0.0, 1.0), 1.0, 100.0)
    hole = 1.0 - t.heights
    t.deposit((5.0, 4.0), 0.5)
    assert float((1.0 - t.heights)[hole > 0].sum()) < float(hole.sum())


def test_deposit_off_the_grid_is_refused() -> None:
    t = flat()
    before = t.heights.copy()
    with pytest.raises(SimulationError, match="outside the terrain"):
        t.deposit((50.0, 4.0), 1.0)
    with pytest.raises(SimulationError, match="non-negative"):
        t.deposit((5.0, 4.0), float("nan"))
    assert np.array_equal(before, t.heights)


def test_relax_moves_material_downhill_and_keeps_volume() -> None:
    t = flat(z=0.0)
    t.add_pile(rectangle((5.0, 4.0), 0.0, 1.0, 1.0), 2.0)  # a steep box
    v0 = t.total_volume_m3()
    iters = t.relax(35.0, max_iter=2000, tol_m=1e-3)
    assert iters < 2000
    assert t.total_volume_m3() == pytest.approx(v0, rel=1e-12)
    step = np.abs(np.diff(t.heights, axis=1)).max()
    assert step <= math.tan(math.radians(35.0)) * RES + 2e-3
    assert float(t.heights.max()) < 2.0


def test_relax_respects_the_hard_layer() -> None:
    h = np.zeros((40, 40))
    h[:, 20:] = 1.0  # a 1 m step of soil ...
    t = Terrain(h, resolution_m=RES, hard_z=np.where(h > 0, 0.8, 0.0))  # ... on rock at 0.8
    t.relax(35.0, max_iter=3000)
    assert (t.heights[:, 20:] >= 0.8 - 1e-12).all()


def test_hard_layer_validation() -> None:
    t = flat(z=0.0)
    with pytest.raises(SimulationError):
        t.set_hard_layer(-1.0)
    t.set_hard_layer(None)
    assert t.hard_z is None


def test_bad_terrain_input() -> None:
    with pytest.raises(SimulationError, match="finite"):
        Terrain(np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(SimulationError, match="2-D"):
        Terrain(np.zeros(5))


def _random_ops(t: Terrain, rng: np.random.Generator, n: int) -> float:
    """Apply n random cuts / deposits / relaxes; return the volume held outside the terrain."""
    x0, y0, x1, y1 = t.bounds
    held = 0.0
    for _ in range(n):
        op = rng.integers(0, 10)
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if op < 5:
            p0 = (x, y, rng.uniform(-1.0, 2.0))
            ang = rng.uniform(-math.pi, math.pi)
            step = rng.uniform(0.0, 1.5)
            p1 = (x + step * math.cos(ang), y + step * math.sin(ang), rng.uniform(-1.0, 2.0))
            lat = (-math.sin(ang + rng.normal(0, 0.3)), math.cos(ang + rng.normal(0, 0.3)))
            n_ = math.hypot(*lat)
            held += t.cut_strip(
                p0, p1, (lat[0] / n_, lat[1] / n_), rng.uniform(0.3, 2.0), rng.uniform(0.0, 2.0)
            )
        elif op < 8 and held > 0:
            v = held * rng.uniform(0.0, 1.0)
            held -= t.deposit((x, y), v, repose_deg=rng.uniform(25.0, 45.0))
        else:
            bbox = (x - 1.0, y - 1.0, x + rng.uniform(0.0, 3.0), y + rng.uniform(0.0, 3.0))
            t.relax(rng.uniform(25.0, 45.0), bbox=bbox, max_iter=20)
    return held


@given(seed=st.integers(0, 2**32 - 1), hard=st.booleans())
def test_soil_is_conserved_under_random_operations(seed: int, hard: bool) -> None:
    rng = np.random.default_rng(seed)
    t = Terrain.flat(0.0, 0.0, 6.0, 5.0, resolution_m=0.1)
    t.add_pile(
        rectangle((3.0, 2.5), rng.uniform(0, 3), 3.0, 2.0),
        rng.uniform(0.2, 1.5),
        side_slope_deg=rng.uniform(20, 60),
    )
    if hard:
        t.set_hard_layer(rng.uniform(0.0, 0.5))
    datum = -5.0
    v0 = t.total_volume_m3(datum)
    held = _random_ops(t, rng, 60)
    assert abs(t.total_volume_m3(datum) + held - v0) <= 1e-9 * v0
    if hard:
        assert t.hard_z is not None and (t.heights >= t.hard_z - 1e-12).all()


def test_soil_is_conserved_over_thousands_of_operations() -> None:
    rng = np.random.default_rng(2024)
    t = Terrain.flat(0.0, 0.0, 8.0, 6.0, resolution_m=0.1)
    t.add_pile(rectangle((4.0, 3.0), 0.3, 4.0, 3.0), 1.0, side_slope_deg=35)
    v0 = t.total_volume_m3(-5.0)
    held = _random_ops(t, rng, 3000)
    assert abs(t.total_volume_m3(-5.0) + held - v0) <= 1e-9 * v0


def test_render_writes_a_png(tmp_path) -> None:
    import matplotlib.image as mpimg

    t = flat(20.0, 10.0)
    t.add_pile(rectangle((10.0, 5.0), 0.3, 6.0, 4.0), 1.0, side_slope_deg=30)
    out = render_terrain(
        t, tmp_path / "t.png", title="pile", polygons=[rectangle((10, 5), 0, 8, 6)]
    )
    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
    assert float(img[..., :3].std()) > 0.05, "not a blank picture"
