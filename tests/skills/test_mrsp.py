"""MRSP on synthetic terrain: region state, attack point, dig parameters, end conditions.

Point clouds are sampled from analytic heightmaps or from the simulator's ``Terrain`` (data, not
mocks); the volume a dig removes is measured with the simulator's own cut kernel.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import PlanningError
from base.geometry import Pose2D, rectangle
from base.regions import LocalRegion, RegionShape
from base.tasks import DumpMode, DumpSpec, EndCondition, EndMode
from sim.terrain import Terrain
from skills.catalogue import get_machine
from skills.machine_port import BasePose, PointCloud, TruckBed
from skills.mrsp import (
    DROP_OPENING_RAD,
    MAX_CUT_DEPTH_BUCKETS,
    MrspOptions,
    attack_point,
    base_to_level,
    check_end_condition,
    dig_parameters,
    drop_offset_m,
    dump_target,
    level_to_base,
    map_to_level,
    region_state,
)

MODEL = get_machine("cat-320")
WORLD = [[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]]
ORIGIN = BasePose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def sector(beta_deg: float = 70.0) -> LocalRegion:
    return LocalRegion.build(
        RegionShape.SECTOR, 0.0, math.radians(beta_deg), 4.5, 7.0, Pose2D(0.0, 0.0, 0.0), WORLD
    )


def cone(
    x: np.ndarray,
    y: np.ndarray,
    cx: float = 6.0,
    cy: float = 0.5,
    h: float = 1.2,
    slope: float = 0.5,
) -> np.ndarray:
    return np.clip(h - slope * np.hypot(x - cx, y - cy), 0.0, None)


def sample(
    fn,
    rng: np.random.Generator,
    n: int = 60_000,
    noise_m: float = 0.01,
    box: tuple[float, float, float, float] = (0.0, -6.0, 10.0, 6.0),
) -> np.ndarray:
    xy = rng.uniform(box[:2], box[2:], size=(n, 2))
    return np.column_stack([xy, fn(xy[:, 0], xy[:, 1]) + rng.normal(0.0, noise_m, n)])


def random_pile(rng: np.random.Generator, res: float = 0.1) -> Terrain:
    t = Terrain.flat(-2.0, -8.0, 14.0, 16.0, res)
    centre = (rng.uniform(5.0, 6.5), rng.uniform(-1.5, 1.5))
    t.add_pile(
        rectangle(centre, rng.uniform(0, math.pi), rng.uniform(2.5, 4.5), rng.uniform(2.5, 4.5)),
        rng.uniform(0.5, 1.5),
        side_slope_deg=rng.uniform(25.0, 40.0),
    )
    return t


def terrain_cloud(
    t: Terrain, rng: np.random.Generator, n: int = 60_000, noise_m: float = 0.01
) -> np.ndarray:
    x0, y0, x1, y1 = t.bounds
    xy = rng.uniform((x0, y0), (x1, y1), size=(n, 2))
    return np.column_stack([xy, t.height_at(xy) + rng.normal(0.0, noise_m, n)])


def cut_with_sim_kernel(t: Terrain, path_map: np.ndarray, swing_map_rad: float) -> float:
    lateral = (-math.sin(swing_map_rad), math.cos(swing_map_rad))
    return sum(
        t.cut_strip(a, b, lateral, MODEL.bucket_width_m, MODEL.bucket_heaped_m3 * 10)
        for a, b in itertools.pairwise(path_map)
    )


# -- region state ---------------------------------------------------------------------------------


def test_region_state_matches_the_analytic_terrain() -> None:
    rng = np.random.default_rng(1)
    region = sector()
    st_ = region_state(sample(cone, rng), region)
    g = np.mgrid[0:10:0.02, -6:6:0.02].reshape(2, -1).T
    inside = region.contains(g)
    assert st_.highest_m == pytest.approx(1.2, abs=0.06)
    assert st_.average_m == pytest.approx(float(cone(*g[inside].T).mean()), abs=0.02)
    assert math.hypot(st_.highest_xy_map[0] - 6.0, st_.highest_xy_map[1] - 0.5) < 0.3


def test_coverage_says_how_much_of_the_region_the_scan_saw() -> None:
    rng = np.random.default_rng(13)
    pts = sample(cone, rng)
    assert region_state(pts, sector()).coverage > 0.95
    half = pts[pts[:, 1] > 0.0]  # the cab looked away from one side
    st_ = region_state(half, sector())
    assert 0.35 < st_.coverage < 0.65
    edge = half[half[:, 1] > 2.5]  # a sliver of the region only
    flat = edge.copy()
    flat[:, 2] = -0.05
    assert region_state(flat, sector()).coverage < 0.2
    blind = check_end_condition(flat, sector(), EndCondition(EndMode.LOOSE), 0.0)
    assert not blind.done
    assert blind.why_not.startswith("only ") and "of the region is known" in blind.why_not
    loose = check_end_condition(flat, sector(), EndCondition(EndMode.LOOSE), 0.0, min_coverage=0.0)
    assert loose.done and loose.why_not == ""


def test_region_state_is_robust_to_one_outlier_return() -> None:
    rng = np.random.default_rng(2)
    pts = sample(cone, rng)
    spike = np.vstack([pts, [[5.0, -1.0, 9.0]]])
    assert region_state(spike, sector()).highest_m == pytest.approx(1.2, abs=0.06)


def test_empty_cloud_and_empty_region_are_clear_errors() -> None:
    with pytest.raises(PlanningError, match="empty"):
        region_state(np.zeros((0, 3)), sector())
    with pytest.raises(PlanningError, match=r"empty \(3 non-finite"):
        region_state(np.full((3, 3), np.nan), sector())
    far = np.array([[40.0, 40.0, 1.0], [41.0, 40.0, 1.0]])
    with pytest.raises(PlanningError, match="no LiDAR point falls in the sub-task region"):
        region_state(far, sector())


def test_nan_points_dropped_and_counted() -> None:
    rng = np.random.default_rng(3)
    pts = sample(cone, rng, n=20_000)
    bad = pts.copy()
    bad[::100, 2] = np.nan
    bad[1::100, 0] = np.inf
    clean = region_state(pts[np.isfinite(bad).all(axis=1)], sector())
    dirty = region_state(PointCloud(bad.astype(np.float32), 0.0, dropped_invalid=7), sector())
    assert dirty.dropped_invalid == 2 * 200 + 7
    assert dirty.highest_m == pytest.approx(clean.highest_m, abs=1e-5)
    assert dirty.average_m == pytest.approx(clean.average_m, abs=1e-5)


# -- attack point ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "base", [ORIGIN, BasePose(0.4, -0.3, 0.1, 0.02, -0.03, math.radians(8), 0.0)]
)
def test_attack_point_is_offset_beyond_the_highest_point(base: BasePose) -> None:
    rng = np.random.default_rng(4)
    pts = sample(cone, rng)
    region = sector()
    st_ = region_state(pts, region)
    ap = attack_point(pts, region, base, offset_m=0.6, state=st_)
    hl = map_to_level(base, np.array([[*st_.highest_xy_map, st_.highest_m]]))[0]
    # on the line from the base origin through the highest point, 0.6 m beyond it
    assert math.atan2(ap.y_b, ap.x_b) == pytest.approx(math.atan2(hl[1], hl[0]), abs=1e-9)
    assert ap.radius_m == pytest.approx(math.hypot(hl[0], hl[1]) + 0.6, abs=1e-9)
    assert ap.z_map == pytest.approx(st_.average_m, abs=1e-9)
    assert ap.z_b == pytest.approx(st_.average_m - base.z, abs=1e-9)
    assert math.hypot(ap.x_map - 6.0, ap.y_map - 0.5) == pytest.approx(0.6, abs=0.3)


def test_region_stays_fixed_in_the_map_when_the_base_drifts() -> None:
    rng = np.random.default_rng(5)
    pts = sample(cone, rng)
    region = sector()
    drifted = BasePose(0.3, 0.2, 0.0, 0.0, 0.0, math.radians(4.0), 0.0)
    a0 = attack_point(pts, region, ORIGIN)
    a1 = attack_point(pts, region, drifted)
    # the same material is attacked: the highest point is a map-frame fact
    assert region_state(pts, region).highest_xy_map == region_state(pts, region).highest_xy_map
    assert a1.highest_m == a0.highest_m
    local = region.seen_from(drifted.pose2d())
    assert local.alpha_rad == pytest.approx(
        -math.radians(4.0) + math.atan2(region.centroid_map[1] - 0.2, region.centroid_map[0] - 0.3),
        abs=1e-9,
    )
    # the attack point moves with the line from the new base origin, in the map by < offset
    assert math.hypot(a1.x_map - a0.x_map, a1.y_map - a0.y_map) < 0.2


# -- dig parameters -------------------------------------------------------------------------------


def test_dig_parameters_fill_the_bucket_on_a_large_pile() -> None:
    rng = np.random.default_rng(6)
    d = dig_parameters(sample(cone, rng), sector(), ORIGIN, MODEL, target_height_m=0.0)
    assert d.fill_ratio == pytest.approx(1.0, abs=0.05)
    assert d.predicted_volume_m3 == pytest.approx(MODEL.bucket_heaped_m3, rel=0.05)
    assert d.p_d >= 0 and d.p_l > 0 and d.d_l > 0 and abs(d.tilt_rad) <= math.radians(30)
    assert d.candidates > 100


@settings(max_examples=12)
@given(st.integers(min_value=0, max_value=100_000))
def test_predicted_volume_is_what_the_sim_cut_removes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = random_pile(rng)
    d = dig_parameters(terrain_cloud(t, rng), sector(), ORIGIN, MODEL, target_height_m=0.0)
    removed = cut_with_sim_kernel(t, d.teeth_path_level(MODEL.bucket_m, 0.02), d.swing_rad)
    assert removed == pytest.approx(d.predicted_volume_m3, rel=0.06, abs=0.03)
    # and the plan aims at a full bucket, never a heavily overloaded one
    assert d.fill_ratio <= 1.05 + 1e-9


@settings(max_examples=20)
@given(st.integers(min_value=0, max_value=100_000), st.floats(0.0, 0.6))
def test_dig_stays_within_floor_depth_and_reach(seed: int, goal: float) -> None:
    rng = np.random.default_rng(seed)
    t = random_pile(rng, res=0.2)
    pts = terrain_cloud(t, rng, n=30_000)
    try:
        d = dig_parameters(pts, sector(), ORIGIN, MODEL, target_height_m=goal)
    except PlanningError as exc:
        assert "nothing to dig" in str(exc)
        return
    path = d.teeth_path_level(MODEL.bucket_m, 0.05)
    assert path[:, 2].min() >= goal - 0.05 - 1e-9  # floor tolerance documented
    s = np.hypot(path[:, 0], path[:, 1])
    surface = t.height_at(path[:, :2])
    depth = MAX_CUT_DEPTH_BUCKETS * MODEL.bucket_m
    assert (surface - path[:, 2]).max() <= depth + 0.1  # + slack of the estimate
    knots = d.knots_sz(MODEL.bucket_m)
    assert knots[2, 0] >= 4.5 - 1.0 - 1e-9  # drag end: near margin
    assert s.max() <= d.radius_m + 1e-9


def test_penetration_scale_gives_a_shallower_cut() -> None:
    rng = np.random.default_rng(7)
    pts = sample(cone, rng)
    full = dig_parameters(pts, sector(), ORIGIN, MODEL, target_height_m=0.0)
    shallow = dig_parameters(
        pts, sector(), ORIGIN, MODEL, target_height_m=0.0, penetration_scale=0.4
    )
    surf = lambda p: cone(p[:, 0], p[:, 1])  # noqa: E731
    depth = lambda d: float(  # noqa: E731
        (surf(d.teeth_path_level(MODEL.bucket_m)) - d.teeth_path_level(MODEL.bucket_m)[:, 2]).max()
    )
    assert depth(shallow) < depth(full)
    assert depth(shallow) <= 0.4 * MAX_CUT_DEPTH_BUCKETS * MODEL.bucket_m + 0.08
    with pytest.raises(PlanningError, match="penetration_scale"):
        dig_parameters(pts, sector(), ORIGIN, MODEL, target_height_m=0.0, penetration_scale=0.0)


def test_unreachable_region_is_a_clear_error() -> None:
    rng = np.random.default_rng(8)
    pts = sample(lambda x, y: cone(x, y, cx=26.0, cy=0.0), rng, box=(20.0, -4.0, 32.0, 4.0))
    far = LocalRegion.build(
        RegionShape.SECTOR, 0.0, math.radians(40), 22.0, 30.0, ORIGIN.pose2d(), WORLD
    )
    with pytest.raises(PlanningError, match="out of the arm's reach"):
        dig_parameters(pts, far, ORIGIN, MODEL, target_height_m=0.0)


def test_nothing_above_the_goal_is_a_clear_error() -> None:
    rng = np.random.default_rng(9)
    pts = sample(lambda x, y: np.zeros_like(x), rng)
    with pytest.raises(PlanningError, match="nothing to dig"):
        dig_parameters(pts, sector(), ORIGIN, MODEL, target_height_m=0.5)


def test_roll_and_pitch_frames_round_trip() -> None:
    base = BasePose(1.0, 2.0, 0.5, math.radians(3.0), math.radians(-4.0), 1.0, 0.0)
    p = np.array([[5.0, 1.0, -0.3], [2.0, -3.0, 1.0]])
    assert np.allclose(base_to_level(base, level_to_base(base, p)), p)
    # a tilted base sees a level point lower/higher in base_link, never at another distance
    assert np.allclose(np.linalg.norm(level_to_base(base, p), axis=1), np.linalg.norm(p, axis=1))


# -- end conditions (paper 4.1.4) -----------------------------------------------------------------


def flat_with_bump(avg: float, bump: float) -> np.ndarray:
    """A cloud over the sector: flat at ``avg`` with a small (area-negligible) bump of ``bump``."""
    g = np.mgrid[0:8:0.05, -5:5:0.05].reshape(2, -1).T
    z = np.full(len(g), avg)
    near = np.hypot(g[:, 0] - 5.5, g[:, 1]) < 0.12
    z[near] = bump
    return np.column_stack([g, z])


@pytest.mark.parametrize(
    ("avg", "bump", "rigid", "regular", "loose"),
    [
        (-0.02, -0.01, True, True, True),  # everything below g
        (-0.02, 0.05, False, True, True),  # a bump above g but within the margin b = 0.1
        (-0.02, 0.30, False, False, True),  # a bump above g + b, average below
        (0.03, 0.03, False, False, False),  # average above g
    ],
)
def test_end_condition_table(
    avg: float, bump: float, rigid: bool, regular: bool, loose: bool
) -> None:
    pts = flat_with_bump(avg, bump)
    checks = {m: check_end_condition(pts, sector(), EndCondition(m, 0.1), 0.0) for m in EndMode}
    got = {mode: c.done for mode, c in checks.items()}
    assert got == {EndMode.RIGID: rigid, EndMode.REGULAR: regular, EndMode.LOOSE: loose}
    for mode, c in checks.items():  # a miss says which condition and what it saw
        assert c.done or c.why_not.startswith(f"end condition {mode.value} not yet met")


# -- dump targets (paper 4.1.3) -------------------------------------------------------------------

BED = TruckBed("t1", Pose2D(1.0, -6.9, 0.0), 5.2, 2.3, 1.7, 2.9)


def bed_cloud(bed: TruckBed, heap_u: float | None, rng: np.random.Generator) -> np.ndarray:
    """Points on the bed floor, with a load heap centred at bed-frame ``heap_u`` if given."""
    u = rng.uniform(-bed.length_m / 2, bed.length_m / 2, 4000)
    v = rng.uniform(-bed.width_m / 2, bed.width_m / 2, 4000)
    z = np.full_like(u, bed.floor_z_m)
    if heap_u is not None:
        z += np.clip(0.9 - 0.6 * np.hypot(u - heap_u, v), 0.0, None)
    xy = bed.pose.to_map(np.stack([u, v], axis=1))
    return np.column_stack([xy, z + rng.normal(0, 0.01, len(z))])


def in_bed(bed: TruckBed, x: float, y: float, margin: float) -> bool:
    lu, lv = bed.pose.to_local(np.array([[x, y]]))[0]
    return (
        abs(lu) <= bed.length_m / 2 - margin + 1e-9 and abs(lv) <= bed.width_m / 2 - margin + 1e-9
    )


def test_no_truck_spotted_means_wait() -> None:
    assert dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=None) is None


@pytest.mark.parametrize("heap_u", [-1.6, 1.6])
def test_truck_mode_picks_the_lowest_spot_inside_the_bed(heap_u: float) -> None:
    rng = np.random.default_rng(10)
    t = dump_target(
        DumpMode.TRUCK, ORIGIN, MODEL, points_map=bed_cloud(BED, heap_u, rng), truck=BED
    )
    assert t is not None and t.truck_id == "t1" and t.mode is DumpMode.TRUCK
    assert in_bed(BED, t.drop_x_map, t.drop_y_map, 0.3)
    lu = BED.pose.to_local(np.array([[t.drop_x_map, t.drop_y_map]]))[0, 0]
    assert np.sign(lu) == -np.sign(heap_u) and abs(lu - heap_u) > 1.5  # away from the heap
    assert t.spot_height_m == pytest.approx(BED.floor_z_m, abs=0.05)
    # curled, the teeth are level with the pin and over the near rail: clear of it; opened,
    # they are a bucket length below the pin: clear of the floor and the heap this load makes
    assert t.z_map >= BED.rail_z_m + 0.3 - 1e-9
    assert t.z_map - MODEL.bucket_m >= BED.floor_z_m + 0.3 + 0.5
    assert t.clearance_z_m >= BED.rail_z_m + 0.3


def test_truck_mode_lands_the_load_inside_the_bed_for_any_release_opening() -> None:
    t = dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=BED)
    assert t is not None
    for opening in np.radians([20.0, 40.0, 60.0, 90.0]):
        off = drop_offset_m(MODEL, float(opening))
        x = t.x_map + off * math.cos(t.swing_rad)
        y = t.y_map + off * math.sin(t.swing_rad)
        assert in_bed(BED, x, y, 0.3 - 1e-6)
    # the nominal release lands on the chosen spot
    off = drop_offset_m(MODEL, DROP_OPENING_RAD)
    assert (
        t.x_map + off * math.cos(t.swing_rad),
        t.y_map + off * math.sin(t.swing_rad),
    ) == pytest.approx((t.drop_x_map, t.drop_y_map), abs=1e-9)


def test_truck_mode_goes_where_the_load_is_low_and_refuses_a_heaped_bed() -> None:
    rng = np.random.default_rng(11)
    pts = bed_cloud(BED, None, rng)
    front = BED.pose.to_local(pts[:, :2])[:, 0] > 0.0
    pts[front, 2] = BED.rail_z_m + 0.2  # the front half heaped above the rails
    t = dump_target(DumpMode.TRUCK, ORIGIN, MODEL, points_map=pts, truck=BED)
    assert t is not None
    assert BED.pose.to_local(np.array([[t.drop_x_map, t.drop_y_map]]))[0, 0] < 0.0
    # the sweep of the opening bucket clears the heap next to the spot
    assert t.z_map >= BED.rail_z_m + 0.2 + 0.3 - 1e-9
    pts[:, 2] = BED.rail_z_m + 1.5  # heaped high everywhere: no safe spot
    with pytest.raises(PlanningError, match=r"truck 't1'.*reachable"):
        dump_target(DumpMode.TRUCK, ORIGIN, MODEL, points_map=pts, truck=BED)


def test_unreachable_or_tiny_truck_bed_is_a_clear_error() -> None:
    far = TruckBed("far", Pose2D(30.0, 0.0, 0.0), 5.2, 2.3, 1.7, 2.9)
    with pytest.raises(PlanningError, match=r"truck 'far'.*reachable"):
        dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=far)
    tiny = TruckBed("tiny", BED.pose, 0.4, 0.4, 1.7, 2.9)
    with pytest.raises(PlanningError, match="no room clear of the rails"):
        dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=tiny)
    narrow = TruckBed("narrow", Pose2D(0.0, -7.0, 0.0), 5.2, 0.9, 1.7, 2.9)  # side-on, 0.9 m
    with pytest.raises(PlanningError, match="clear of the rails"):
        dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=narrow)


def test_truck_mode_never_loads_past_the_maximum_payload() -> None:
    loaded = TruckBed(
        "t1", BED.pose, 5.2, 2.3, 1.7, 2.9, payload_t=22.5, rated_payload_t=20.0, max_payload_t=24.0
    )
    assert dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=loaded, bucket_load_t=1.4)
    with pytest.raises(PlanningError, match=r"'t1' is full: 22\.5 t aboard plus 2\.1 t"):
        dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=loaded, bucket_load_t=2.1)


def test_fixed_mode_is_a_point_in_the_base_frame() -> None:
    spec = DumpSpec(DumpMode.FIXED, point_base_m=(0.5, -6.5, 4.0))
    turned = BasePose(5.0, 5.0, 0.0, 0.0, 0.0, math.radians(90.0), 0.0)
    targets = [dump_target(spec, base, MODEL) for base in (ORIGIN, turned)]
    assert all(t is not None for t in targets)
    a, b = targets
    assert a is not None and b is not None
    assert (a.x_b, a.y_b, a.z_b) == pytest.approx((b.x_b, b.y_b, b.z_b))
    assert (a.drop_x_map, a.drop_y_map) == pytest.approx((0.5, -6.5))
    assert a.z_b >= 4.0
    # the same base-frame point moves with the base in the map
    assert (b.drop_x_map, b.drop_y_map) == pytest.approx((11.5, 5.5))


def test_fixed_point_too_low_is_raised_to_clear_the_ground() -> None:
    rng = np.random.default_rng(12)
    ground = sample(lambda x, y: np.zeros_like(x), rng, box=(-2.0, -9.0, 4.0, -4.0))
    t = dump_target(
        DumpSpec(DumpMode.FIXED, point_base_m=(0.5, -6.5, 0.5)), ORIGIN, MODEL, points_map=ground
    )
    assert t is not None and t.z_b >= MODEL.bucket_m + 0.3 - 0.05


def test_floating_mode_takes_the_plan_point_in_the_map() -> None:
    base = BasePose(2.0, 1.0, 0.2, 0.0, 0.0, math.radians(-30.0), 0.0)
    t = dump_target(DumpMode.FLOATING, base, MODEL, plan_point_map=(5.0, -4.0, 4.5))
    assert t is not None and (t.drop_x_map, t.drop_y_map) == pytest.approx((5.0, -4.0))
    assert t.z_map >= 4.5
    spec = DumpSpec(DumpMode.FLOATING, points_map_m=((30.0, 0.0, 4.0), (5.0, -4.0, 4.5)))
    near = dump_target(spec, base, MODEL)  # the spec's point nearest the base
    assert near is not None and (near.drop_x_map, near.drop_y_map) == pytest.approx((5.0, -4.0))
    with pytest.raises(PlanningError, match="out of reach"):
        dump_target(DumpMode.FLOATING, base, MODEL, plan_point_map=(40.0, 0.0, 4.0))
    with pytest.raises(PlanningError, match="plan_point_map"):
        dump_target(DumpMode.FLOATING, base, MODEL)


def test_material_against_a_trench_end_wall_is_dug_with_a_deeper_cut_and_a_note() -> None:
    """The last region of a trench dug backwards, as the default site's run left it (points
    recorded from that run, ``data/trench_end_wall.npz``): a wedge up to 0.37 m thick against
    the end wall nearest the base. Every drag toward the base runs into the wall, so no dig
    keeps the usual depth limit; the MRSP then allows a cut one bucket length deep (it cuts into
    the wall) and says so."""
    from pathlib import Path

    model = get_machine("xcmg-xe490dk")
    data = np.load(Path(__file__).parent / "data" / "trench_end_wall.npz")
    pts, base = data["points_map"], BasePose(*(float(v) for v in data["base"]), stamp_s=0.0)
    trench = ((-80.0, 59.25), (-70.0, 59.25), (-70.0, 60.75), (-80.0, 60.75))
    region = LocalRegion.build(
        RegionShape.RECTANGLE, 0.0, 1.5, 6.5, 8.5, Pose2D(-63.5, 60.0, -math.pi), trench
    )
    state = region_state(pts, region)
    assert state.highest_m > -2.0 + 0.3  # the wedge: the end condition does not hold
    with pytest.raises(PlanningError, match="depth limits"):
        dig_parameters(
            pts,
            region,
            base,
            model,
            target_height_m=-2.0,
            max_cut_depth_m=MAX_CUT_DEPTH_BUCKETS * model.bucket_m,
        )
    d = dig_parameters(pts, region, base, model, target_height_m=-2.0)
    assert "cut depth raised to 1.80 m" in d.note and "wall" in d.note
    # the teeth pass under the highest point near the trench floor, never below the floor
    path = d.teeth_path_level(model.bucket_m)
    peak = map_to_level(base, np.array([[*state.highest_xy_map, state.highest_m]]))[0]
    under = np.abs(np.hypot(path[:, 0], path[:, 1]) - math.hypot(peak[0], peak[1])) < 0.1
    assert under.any() and path[under, 2].min() <= peak[2] - 0.3
    assert path[:, 2].min() >= d.floor_z_b - 1e-6
    # the usual digs carry no note
    plain = dig_parameters(
        sample(cone, np.random.default_rng(4)), sector(), ORIGIN, MODEL, target_height_m=0.0
    )
    assert plain.note == ""


# -- options ------------------------------------------------------------------------------------


def test_options_are_frozen_keyword_only_and_checked() -> None:
    opts = MrspOptions(contain_bucket=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.offset_m = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        MrspOptions(0.5)  # type: ignore[misc]
    with pytest.raises(PlanningError, match="penetration_scale"):
        MrspOptions(penetration_scale=0.0)
    with pytest.raises(TypeError, match=r"unknown MRSP option.*'offset'.*valid: offset_m"):
        opts.updated(offset=1.0)
    assert opts.updated(penetration_scale=0.5) == MrspOptions(
        contain_bucket=False, penetration_scale=0.5
    )


def test_options_and_keywords_plan_the_same_dig() -> None:
    pts = sample(cone, np.random.default_rng(5))
    by_name = dig_parameters(
        pts, sector(), ORIGIN, MODEL, target_height_m=0.0, penetration_scale=0.6
    )
    by_options = dig_parameters(
        pts,
        sector(),
        ORIGIN,
        MODEL,
        target_height_m=0.0,
        options=MrspOptions(penetration_scale=0.6),
    )
    full = dig_parameters(pts, sector(), ORIGIN, MODEL, target_height_m=0.0)
    assert by_name == by_options
    assert by_name.p_d <= full.p_d + 1e-9 and by_name != full
