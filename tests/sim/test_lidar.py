"""The Mid-100-like LiDAR: geometry of returns, field of view, trucks, noise, dropout, laziness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from base.errors import SimulationError
from base.geometry import Pose2D, rectangle
from sim.lidar import LidarConfig, SurfaceSampler, scan, sensor_rotation
from sim.terrain import Terrain
from sim.truck import SimTruck, TruckSpec
from sim.world import World

ORIGIN = (0.0, 0.0, 4.0)


def site() -> Terrain:
    t = Terrain.flat(-10.0, -30.0, 60.0, 60.0)
    t.add_pile(rectangle((12.0, 0.0), 0.0, 8.0, 8.0), 1.5, side_slope_deg=35.0)
    return t


def sensor_frame(points: np.ndarray, rot: np.ndarray) -> np.ndarray:
    return (points.astype(float) - np.array(ORIGIN)) @ rot


def test_returns_lie_on_the_surface_and_in_the_field_of_view() -> None:
    t = site()
    cfg = LidarConfig(range_noise_m=0.0)
    rot = sensor_rotation(0.0, math.radians(cfg.tilt_deg), 0.3)
    pts = scan(SurfaceSampler(t), ORIGIN, rot, cfg, np.random.default_rng(0))
    assert pts.dtype == np.float32 and pts.shape[1] == 3 and len(pts) > 0.5 * cfg.points_per_scan
    err = pts[:, 2] - t.height_at(pts[:, :2].astype(float))
    assert float(np.abs(err).max()) < 0.05 and float(np.percentile(np.abs(err), 99)) < 0.01
    local = sensor_frame(pts, rot)
    az = np.degrees(np.arctan2(local[:, 1], local[:, 0]))
    el = np.degrees(np.arctan2(local[:, 2], np.hypot(local[:, 0], local[:, 1])))
    # the columns are vertical fans in the map, so a tilted sensor's corners bend by < 1 degree
    assert np.abs(az).max() <= cfg.h_fov_deg / 2 + 1.0
    assert np.abs(el).max() <= cfg.v_fov_deg / 2 + 1.0
    rng_m = np.linalg.norm(pts - np.array(ORIGIN, dtype=np.float32), axis=1)
    assert rng_m.min() >= cfg.min_range_m - 1e-3 and rng_m.max() <= cfg.max_range_m + 1e-3
    on_pile = (np.abs(pts[:, 0] - 12.0) < 1.5) & (np.abs(pts[:, 1]) < 1.5)  # the flat top
    assert on_pile.sum() > 100 and np.allclose(pts[on_pile, 2], 1.5, atol=0.02)


def test_a_hill_hides_what_is_behind_it() -> None:
    t = Terrain.flat(-10.0, -30.0, 60.0, 60.0)
    t.add_pile(rectangle((10.0, 0.0), 0.0, 2.0, 30.0), 3.5)  # a wall 3.5 m high
    cfg = LidarConfig(range_noise_m=0.0, h_fov_deg=30.0)
    pts = scan(
        SurfaceSampler(t),
        ORIGIN,
        sensor_rotation(0.0, math.radians(10), 0.0),
        cfg,
        np.random.default_rng(0),
    )
    behind = pts[:, 0] > 11.5
    shadow = behind & (pts[:, 0] < 11.0 + 2.0 * (3.5 - 0.0) / (4.0 - 3.5))
    assert shadow.sum() == 0, "the ground right behind the wall is in its shadow"
    assert (pts[:, 0] < 11.0).any()


def test_truck_beds_are_seen() -> None:
    t = site()
    truck = SimTruck("t1", TruckSpec(), Pose2D(8.0, -9.0, 0.2), ground_fn=t.height_at_xy)
    bp = truck.bed_pose()
    truck.deposit(bp.x, bp.y, 2.0, 35.0)
    cfg = LidarConfig(range_noise_m=0.0)
    rot = sensor_rotation(0.0, math.radians(35), math.atan2(-9.0, 8.0))
    high = (0.0, 0.0, 8.0)  # from a cab at 4 m the rails hide the bed floor
    pts = scan(SurfaceSampler(t, [truck]), high, rot, cfg, np.random.default_rng(0))
    # well inside the rails: a ray meeting a rail's inner face is placed within a sample of it
    local = np.array([truck.bed_local(x, y) for x, y in pts[:, :2].astype(float)])
    inner = (np.abs(local[:, 0]) < 2.3) & (np.abs(local[:, 1]) < 0.85)
    assert inner.sum() > 30
    tops = np.array([truck.surface_z_at(x, y) for x, y in pts[inner, :2].astype(float)])
    assert float(np.percentile(np.abs(pts[inner, 2] - tops), 90)) < 0.1
    assert float(pts[inner, 2].max()) > truck.floor_z_m + 0.3, "the heap in the bed shows"


def test_noise_dropout_and_determinism() -> None:
    t = Terrain.flat(-10.0, -30.0, 60.0, 60.0)
    rot = sensor_rotation(0.0, math.radians(15), 0.0)
    surf = SurfaceSampler(t)
    noisy = scan(surf, ORIGIN, rot, LidarConfig(), np.random.default_rng(1))
    again = scan(surf, ORIGIN, rot, LidarConfig(), np.random.default_rng(1))
    assert np.array_equal(noisy, again)
    rng_m = np.linalg.norm(noisy - np.array(ORIGIN, np.float32), axis=1)
    sin_el = (ORIGIN[2] - noisy[:, 2]) / rng_m
    # z error = range error x sin(elevation); the range error is N(0, 2 cm)
    assert float(np.std(noisy[:, 2] / sin_el)) == pytest.approx(0.02, rel=0.15)
    full = scan(surf, ORIGIN, rot, LidarConfig(), np.random.default_rng(2))
    dropped = scan(surf, ORIGIN, rot, LidarConfig(dropout=0.3), np.random.default_rng(2))
    assert len(dropped) / len(full) == pytest.approx(0.7, abs=0.03)


def test_config_is_validated() -> None:
    with pytest.raises(SimulationError, match="dropout"):
        LidarConfig(dropout=1.5)
    with pytest.raises(SimulationError, match="max_range_m"):
        LidarConfig(min_range_m=50.0)


def test_lazy_scan_sees_the_terrain_as_observed(cat320) -> None:
    def world() -> tuple[World, object]:
        w = World(site(), seed=4)
        return w, w.add_excavator("ex1", cat320, Pose2D(0.0, 0.0, 0.0))

    eager_w, eager_m = world()
    eager_w.advance(0.2)
    expected = eager_m.observe().cloud.points_map.copy()
    lazy_w, lazy_m = world()
    lazy_w.advance(0.2)
    cloud = lazy_m.observe().cloud
    assert not cloud.evaluated
    for k in range(30):  # dig a hole in view before anyone reads the points
        x = 8.0 + 0.05 * k
        lazy_w.terrain.cut_strip((x, 0.0, -1.0), (x + 0.05, 0.0, -1.0), (0.0, 1.0), 1.3, 10.0)
    lazy_w.advance(0.3)
    assert np.array_equal(cloud.points_map, expected)
    fresh = lazy_m.observe().cloud.points_map
    assert fresh.shape != expected.shape or not np.array_equal(fresh, expected)


def test_eager_mode_scans_every_frame(cat320) -> None:
    w = World(site(), seed=4)
    m = w.add_excavator("ex1", cat320, Pose2D(0.0, 0.0, 0.0), lidar=LidarConfig(eager=True))
    w.advance(0.1)
    assert m.sensors.cached_cloud()[1].evaluated


def test_pending_scan_journal_stays_short_while_the_executive_keeps_observing(demo) -> None:
    from sim.scripted import cycle_trajectory

    w, m, truck = demo
    h = m.start_joint_trajectory(cycle_trajectory(w, m, truck, depth_m=0.5))
    longest = 0
    obs = m.observe()  # like a blackboard always holding the last one
    while h.status.value == "RUNNING":
        w.advance(0.1)
        obs = m.observe()
        longest = max(longest, w._pending.journal_length)
    assert obs.cloud is not None and not obs.cloud.evaluated
    assert longest <= 2 * w._pending.trim_every


def test_pending_scan_sees_the_truck_as_observed() -> None:
    from sim.scripted import demo_world

    def looking_at_the_truck():  # type: ignore[no-untyped-def]
        w, m, truck = demo_world(seed=9)
        m.base.yaw = -math.pi / 2  # set directly: a fixture
        m.base.fit(w.terrain, force=True)
        w.advance(0.1)
        return w, m, truck

    _, m_now, _ = looking_at_the_truck()
    expected = m_now.observe().cloud.points_map
    assert (expected[:, 2] > 1.5).sum() > 1000, "the truck is in view"
    _, m, truck = looking_at_the_truck()
    cloud = m.observe().cloud
    bp = truck.bed_pose()
    truck.deposit(bp.x, bp.y, 3.0, 35.0)  # and the truck moves off, before anyone looks
    truck.set_pose(Pose2D(truck.pose.x + 3.0, truck.pose.y, 0.0))
    assert not cloud.evaluated
    assert np.array_equal(cloud.points_map, expected)
