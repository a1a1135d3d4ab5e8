"""MRSP and the dig/dump primitives in a loop on the simulator (no behaviour tree yet).

observe -> region state / end condition -> attack point -> dig parameters -> dig trajectory ->
run until the handle is done -> dump target (truck mode) -> dump trajectory, until the regular
end condition holds. The LiDAR is mounted 22 deg down instead of the default 15 deg: at 15 deg the
Cat 320's cab LiDAR sees no ground closer than about 4.8 m, and the band starts at 4.5 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from base.geometry import Pose2D, rectangle
from base.regions import LocalRegion, RegionShape
from base.tasks import DumpMode, DumpSpec, EndCondition, EndMode
from sim.lidar import LidarConfig
from sim.machine import SimMachine
from sim.terrain import Terrain
from sim.truck import SimTruck, TruckSpec
from sim.world import World
from skills.catalogue import get_machine
from skills.machine_port import HandleStatus, JointTrajectory, PointCloud
from skills.mrsp import (
    DumpTarget,
    base_to_level,
    dig_parameters,
    dump_target,
    level_to_map,
    region_state,
)
from skills.primitives import dig_trajectory, dump_trajectory

MODEL = get_machine("cat-320")
HEAPED = MODEL.bucket_heaped_m3
GOAL_M = 0.0
END = EndCondition(EndMode.REGULAR, 0.1)
LIDAR = LidarConfig(tilt_deg=22.0)
WORLD_CLIP = [[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]]
REGION = LocalRegion.build(
    RegionShape.SECTOR, 0.0, math.radians(50.0), 4.5, 7.0, Pose2D(0.0, 0.0, 0.0), WORLD_CLIP
)
SEEDS = (0, 1, 2, 3)
MAX_CYCLES = 30


@dataclass
class PileRun:
    fills_m3: list[float] = field(default_factory=list)
    predicted_m3: list[float] = field(default_factory=list)
    dump_targets: list[str] = field(default_factory=list)
    payload_t: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    coverage: list[float] = field(default_factory=list)
    done: bool = False
    sensed: tuple[float, float] = (math.nan, math.nan)
    world: World | None = None


def pile_world(seed: int) -> tuple[World, SimMachine, SimTruck]:
    rng = np.random.default_rng(seed)
    t = Terrain.flat(-8.0, -14.0, 24.0, 26.0, 0.1)
    centre = (rng.uniform(5.3, 6.2), rng.uniform(-0.8, 0.8))
    t.add_pile(
        rectangle(centre, rng.uniform(0, math.pi), rng.uniform(3.5, 5.0), rng.uniform(3.5, 5.0)),
        rng.uniform(0.8, 1.3),
        side_slope_deg=rng.uniform(30.0, 40.0),
    )
    w = World(t, seed=seed)
    m = w.add_excavator("ex1", MODEL, Pose2D(0.0, 0.0, 0.0), lidar=LIDAR)
    truck = w.add_truck("t1", TruckSpec.tipper_20t(), Pose2D(2.7, -7.0, 0.0))
    return w, m, truck


def run_to_end(
    w: World, m: SimMachine, traj: JointTrajectory, grab_at_s: float | None = None
) -> tuple[HandleStatus, str | None, PointCloud | None]:
    """Run a trajectory to its end; optionally keep the scan ``grab_at_s`` into it."""
    h = m.start_joint_trajectory(traj)
    start = w.time_s
    grabbed = None
    while not h.status.done:
        w.advance(0.1)
        if grab_at_s is not None and grabbed is None and w.time_s - start >= grab_at_s:
            grabbed = m.observe().cloud
    return h.status, h.reason, grabbed


def dig_dump_loop(seed: int) -> PileRun:
    w, m, truck = pile_world(seed)
    out = PileRun(world=w)
    bed_cloud: PointCloud | None = None  # the last scan taken while facing the truck
    for _ in range(MAX_CYCLES):
        w.advance(0.1)
        obs = m.observe()
        assert obs.cloud is not None
        st = region_state(obs.cloud, REGION)
        out.sensed = (st.highest_m, st.average_m)
        out.coverage.append(st.coverage)
        if st.coverage > 0.9 and END.holds(st.highest_m, st.average_m, GOAL_M):
            out.done = True
            break
        d = dig_parameters(obs.cloud, REGION, obs.base, MODEL, target_height_m=GOAL_M)
        status, reason, _ = run_to_end(w, m, dig_trajectory(MODEL, d, obs.base, obs.joints))
        if status is not HandleStatus.SUCCEEDED:
            out.failures.append(f"dig: {reason}")
            break
        out.fills_m3.append(m.bucket_m3)
        out.predicted_m3.append(d.predicted_volume_m3)
        obs = m.observe()
        target = dump_target(
            DumpMode.TRUCK,
            obs.base,
            MODEL,
            points_map=bed_cloud,
            truck=truck.bed(),
            bucket_load_t=obs.bucket_load_m3 * w.soil.density_t_m3,
        )
        assert target is not None
        # back facing the region's centre, so the next scan sees all of it
        face = REGION.seen_from(obs.base.pose2d()).alpha_rad
        traj = dump_trajectory(MODEL, target, obs.base, obs.joints, return_swing_rad=face)
        back = traj.times_s[next(p for p in traj.phases if p[0] == "return")[1]] + 0.5
        status, reason, bed_cloud = run_to_end(w, m, traj, grab_at_s=back)
        if status is not HandleStatus.SUCCEEDED:
            out.failures.append(f"dump: {reason}")
            break
        assert m.last_dump is not None
        out.dump_targets.append(m.last_dump.target)
        out.payload_t.append(truck.payload_t())
    return out


@pytest.fixture(scope="module")
def runs() -> dict[int, PileRun]:
    return {seed: dig_dump_loop(seed) for seed in SEEDS}


@pytest.mark.parametrize("seed", SEEDS)
def test_loop_clears_a_sector_to_the_regular_end_condition(
    runs: dict[int, PileRun], seed: int
) -> None:
    r = runs[seed]
    assert r.failures == []
    assert r.done, f"end condition not reached in {MAX_CYCLES} cycles, sensed h, a = {r.sensed}"
    assert END.holds(*r.sensed, GOAL_M)
    assert r.coverage[-1] > 0.9  # the scan that ended it saw (almost) all the region
    assert r.world is not None
    t = r.world.terrain
    truth = t.stats_in_region(REGION)
    # the truth: the average is below the goal; above g + b only slivers the 0.1 m cells keep
    # and the LiDAR cannot resolve (strip edges), a few litres at most
    mask = t.mask_fn(REGION.contains, bbox=(-10.0, -10.0, 10.0, 10.0))
    h = t.heights[mask]
    assert truth.mean_m < GOAL_M
    assert np.clip(h - (GOAL_M + END.margin_m), 0.0, None).sum() * t.cell_area_m2 < 0.005
    assert (h > GOAL_M + END.margin_m).mean() < 0.01


@pytest.mark.parametrize("seed", SEEDS)
def test_every_load_goes_into_the_truck_and_soil_is_conserved(
    runs: dict[int, PileRun], seed: int
) -> None:
    r = runs[seed]
    assert r.world is not None
    assert r.dump_targets and all(tg == "truck:t1" for tg in r.dump_targets)
    truck = r.world.trucks["t1"]
    # payload never drops; clean-up passes over a region's last centimetres may bring nothing
    assert np.all(np.diff(r.payload_t) >= 0) and r.payload_t[-1] > r.payload_t[0]
    assert np.mean(np.diff(r.payload_t) > 0) > 0.7
    assert max(r.payload_t) <= truck.spec.max_payload_t
    assert truck.load_m3() == pytest.approx(sum(r.fills_m3), rel=1e-9)
    budget = r.world.soil_budget()
    assert abs(budget["relative_error"]) < 1e-9
    assert budget["spill_m3"] == 0.0


def test_mean_fill_of_full_bucket_digs_is_within_15_percent_of_heaped(
    runs: dict[int, PileRun],
) -> None:
    fills = np.concatenate([r.fills_m3 for r in runs.values()])
    predicted = np.concatenate([r.predicted_m3 for r in runs.values()])
    full = predicted >= 0.95 * HEAPED  # the planner found a bucketful on the attack line
    assert full.sum() >= 10
    assert abs(fills[full].mean() / HEAPED - 1.0) <= 0.15
    assert fills.max() <= HEAPED + 1e-9  # never overloaded
    # and over every cycle (the clean-up passes too) the prediction is what the sim cuts
    assert fills.sum() / predicted.sum() == pytest.approx(1.0, abs=0.15)


# -- the other dump modes, roll/pitch, waiting for a truck ------------------------------------


def one_dig(w: World, m: SimMachine) -> None:
    w.advance(0.1)
    obs = m.observe()
    d = dig_parameters(obs.cloud, REGION, obs.base, MODEL, target_height_m=GOAL_M)  # type: ignore[arg-type]
    status, reason, _ = run_to_end(w, m, dig_trajectory(MODEL, d, obs.base, obs.joints))
    assert status is HandleStatus.SUCCEEDED, reason
    assert m.bucket_m3 > 0.5 * HEAPED


def dump_with(w: World, m: SimMachine, target: DumpTarget) -> None:
    obs = m.observe()
    status, reason, _ = run_to_end(w, m, dump_trajectory(MODEL, target, obs.base, obs.joints))
    assert status is HandleStatus.SUCCEEDED, reason


@pytest.mark.parametrize("mode", [DumpMode.FIXED, DumpMode.FLOATING])
def test_fixed_and_floating_dumps_land_where_asked(mode: DumpMode) -> None:
    w, m, _ = pile_world(5)
    one_dig(w, m)
    obs = m.observe()
    load = m.bucket_m3
    if mode is DumpMode.FIXED:
        target = dump_target(
            DumpSpec(mode, point_base_m=(-1.0, 6.5, 2.0)), obs.base, MODEL, points_map=obs.cloud
        )
    else:
        target = dump_target(
            DumpSpec(mode, points_map_m=((30.0, 30.0, 2.0), (-1.5, 6.5, 2.0))),
            obs.base,
            MODEL,
            points_map=obs.cloud,
        )
    assert target is not None
    dump_with(w, m, target)
    event = m.last_dump
    assert event is not None and event.target == "terrain"
    assert event.volume_m3 == pytest.approx(load)
    assert math.hypot(event.x - target.drop_x_map, event.y - target.drop_y_map) < 0.35
    assert m.bucket_m3 == 0.0


def test_truck_mode_waits_while_no_truck_is_spotted_then_loads_it() -> None:
    w, m, truck = pile_world(6)
    one_dig(w, m)
    truck.depart()
    obs = m.observe()
    assert dump_target(DumpMode.TRUCK, obs.base, MODEL, truck=None) is None  # nothing spotted
    w.advance(2.0)  # waiting, bucket full
    assert m.bucket_m3 > 0.0
    truck.set_pose(Pose2D(2.7, -7.0, 0.0))
    obs = m.observe()
    target = dump_target(DumpMode.TRUCK, obs.base, MODEL, truck=truck.bed())
    assert target is not None and target.truck_id == "t1"
    dump_with(w, m, target)
    assert m.last_dump is not None and m.last_dump.target == "truck:t1"
    assert truck.load_m3() > 0.5 * HEAPED


def test_cut_is_level_in_the_map_on_a_tilted_base() -> None:
    """The base stands on a ramp (4 % along x, 2 % along y): planned level, the drag cuts level."""
    t = Terrain.flat(-8.0, -14.0, 24.0, 26.0, 0.1)
    cx = t.cell_centres()
    t.heights += (0.04 * cx[:, 0] + 0.02 * cx[:, 1]).reshape(t.shape)
    t.add_pile(rectangle((6.0, 0.0), 0.0, 4.5, 4.5), 1.0, side_slope_deg=35.0)
    w = World(t, seed=9)
    m = w.add_excavator("ex1", MODEL, Pose2D(0.0, 0.0, 0.0), lidar=LIDAR)
    w.advance(0.1)
    obs = m.observe()
    assert abs(obs.base.pitch_rad) > math.radians(2.0) and abs(obs.base.roll_rad) > 0.01
    d = dig_parameters(
        obs.cloud,
        REGION,
        obs.base,
        MODEL,  # type: ignore[arg-type]
        target_height_m=0.6,
    )
    assert d.tilt_rad == 0.0
    status, reason, _ = run_to_end(w, m, dig_trajectory(MODEL, d, obs.base, obs.joints))
    assert status is HandleStatus.SUCCEEDED, reason
    p1, p2 = d.knots_sz(MODEL.bucket_m)[1:3]
    s = np.linspace(p2[0] + 0.2, p1[0] - 0.2, 8)
    line = np.stack(
        [s * math.cos(d.swing_rad), s * math.sin(d.swing_rad), np.full_like(s, p1[1])], axis=1
    )
    want = level_to_map(obs.base, line)
    assert np.ptp(want[:, 2]) < 1e-9  # planned level in the map
    got = t.height_at(want[:, :2])
    assert np.abs(got - want[:, 2]).max() < 0.03  # and cut level, where planned
    # without the compensation the same plan would have cut a slope, 0.2 m off at 5 m
    uncompensated = level_to_map(obs.base, base_to_level(obs.base, line))
    assert np.abs(uncompensated[:, 2] - want[:, 2]).max() > 0.15
