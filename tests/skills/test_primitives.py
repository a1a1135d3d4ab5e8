"""Dig and dump primitives: time parametrisation inside joint limits, phases, roll/pitch
compensation, and the pre-send checker."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import KinematicsError, PlanningError
from base.geometry import Pose2D
from base.regions import LocalRegion, RegionShape
from base.tasks import DumpMode, DumpSpec
from skills.catalogue import JOINTS, get_machine
from skills.kinematics import forward
from skills.machine_port import BasePose, JointTrajectory, TruckBed
from skills.mrsp import DigParams, base_to_level, dig_parameters, dump_target, level_to_map
from skills.primitives import (
    Segment,
    arm_points_map,
    check_trajectory,
    dig_trajectory,
    dump_trajectory,
    joint_segment,
    time_parametrize,
)

MODEL = get_machine("cat-320")
RATE = np.array([MODEL.joint(j).rate_rad_s for j in JOINTS])
ACCEL = np.array([MODEL.joint(j).accel_rad_s2 for j in JOINTS])
ORIGIN = BasePose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
HOME = np.radians([0.0, 25.0, -95.0, -60.0])
WORLD = [[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]]


def params(**kw: float) -> DigParams:
    base = dict(
        x_b=6.2,
        y_b=0.8,
        z_b=0.3,
        p_d=0.3,
        p_l=0.4,
        d_l=1.5,
        tilt_rad=0.0,
        predicted_volume_m3=1.2,
        fill_ratio=1.0,
        floor_z_b=-0.05,
        clear_z_b=1.4,
    )
    base.update(kw)
    return DigParams(**base)  # type: ignore[arg-type]


def assert_within_limits(traj: JointTrajectory) -> None:
    dt = np.diff(traj.times_s)
    fd_v = np.diff(traj.positions_rad, axis=0) / dt[:, None]
    assert (np.abs(fd_v) <= RATE * 1.001).all()
    assert (np.abs(traj.velocities_rad_s) <= RATE * 1.001).all()
    acc = np.diff(traj.velocities_rad_s, axis=0) / dt[:, None]
    assert (np.abs(acc) <= ACCEL * 1.05).all()
    for j, name in enumerate(JOINTS):
        lim = MODEL.joint(name)
        assert traj.positions_rad[:, j].min() >= lim.lo_rad - 1e-9
        assert traj.positions_rad[:, j].max() <= lim.hi_rad + 1e-9


def test_dig_has_the_paper_phases_sampled_at_100_hz() -> None:
    traj = dig_trajectory(MODEL, params(), ORIGIN, HOME)
    names = [p[0] for p in traj.phases]
    assert names == ["approach", "penetrate", "drag", "curl", "lift"]
    assert np.allclose(np.diff(traj.times_s)[:-1], 0.01)
    assert np.diff(traj.times_s)[-1] <= 0.01 + 1e-12
    assert np.allclose(traj.positions_rad[0], HOME, atol=1e-6)
    assert np.allclose(traj.velocities_rad_s[[0, -1]], 0.0, atol=1e-9)
    cut = traj.may_cut
    assert cut is not None
    a0, a1 = traj.phases[0][1:]
    assert not cut[a0 : a1 + 1].any() and cut[a1 + 1 :].all()
    assert_within_limits(traj)


def test_dig_teeth_follow_the_planned_cut_and_end_curled_level() -> None:
    p = params()
    traj = dig_trajectory(MODEL, p, ORIGIN, HOME)
    teeth, _ = arm_points_map(MODEL, traj.positions_rad, ORIGIN)
    _, first, last = next(ph for ph in traj.phases if ph[0] == "drag")
    knots = p.knots_sz(MODEL.bucket_m)
    s = np.hypot(teeth[first : last + 1, 0], teeth[first : last + 1, 1])
    # phase boundaries fall between 100 Hz samples, where the arm is (almost) at rest
    assert s[0] == pytest.approx(knots[1, 0], abs=1e-3)
    assert s[-1] == pytest.approx(knots[2, 0], abs=1e-3)
    assert np.allclose(teeth[first : last + 1, 2], knots[1, 1], atol=1e-6)  # tilt 0: level drag
    # after the curl the bucket-pin-to-teeth line stays level through the lift (nothing leaks)
    _, l0, l1 = next(ph for ph in traj.phases if ph[0] == "lift")
    for q in traj.positions_rad[l0 : l1 + 1]:
        assert forward(MODEL, q).pitch_rad == pytest.approx(-math.pi, abs=1e-6)


@pytest.mark.parametrize(("roll_deg", "pitch_deg"), [(3.0, 0.0), (0.0, -4.0), (2.5, 3.5)])
def test_roll_and_pitch_are_compensated_so_the_cut_is_level_in_the_map(
    roll_deg: float, pitch_deg: float
) -> None:
    base = BasePose(
        10.0, -3.0, 0.4, math.radians(roll_deg), math.radians(pitch_deg), math.radians(30.0), 0.0
    )
    p = params()
    traj = dig_trajectory(MODEL, p, base, HOME)
    teeth, _ = arm_points_map(MODEL, traj.positions_rad, base)
    _, first, last = next(ph for ph in traj.phases if ph[0] == "drag")
    planned_z = p.knots_sz(MODEL.bucket_m)[1, 1] + base.z
    assert np.allclose(teeth[first : last + 1, 2], planned_z, atol=1e-6)
    # and the planned drag line in the map is where the teeth go
    want = level_to_map(base, p.teeth_path_level(MODEL.bucket_m))
    got = teeth[first : last + 1]
    d = np.min(np.linalg.norm(got[:, None, :] - want[None, :, :], axis=2), axis=1)
    assert d.max() < 0.03
    # the curled bucket is level in the map, not in the tilted base frame
    q = traj.positions_rad[next(ph for ph in traj.phases if ph[0] == "lift")[2]]
    pts = forward(MODEL, q)
    lv = base_to_level(base, np.stack([pts.bucket_pin, pts.teeth]))
    assert lv[0, 2] == pytest.approx(lv[1, 2], abs=1e-3)


def test_dig_on_real_plan_respects_limits() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform([0, -6], [10, 6], size=(60_000, 2))
    z = np.clip(1.2 - 0.5 * np.hypot(xy[:, 0] - 6.0, xy[:, 1] - 0.5), 0.0, None)
    region = LocalRegion.build(
        RegionShape.SECTOR, 0.0, math.radians(70), 4.5, 7.0, Pose2D(0, 0, 0), WORLD
    )
    p = dig_parameters(np.column_stack([xy, z]), region, ORIGIN, MODEL, target_height_m=0.0)
    traj = dig_trajectory(MODEL, p, ORIGIN, HOME)
    assert_within_limits(traj)
    check_trajectory(MODEL, traj)


@settings(max_examples=30)
@given(
    st.floats(5.0, 7.2),
    st.floats(-1.0, 1.0),
    st.floats(-0.05, 0.8),
    st.floats(0.0, 0.7),
    st.floats(0.2, 0.7),
    st.floats(0.3, 2.0),
    st.floats(-0.4, 0.4),
    st.floats(0.3, 1.0),
)
def test_dig_trajectories_respect_every_joint_limit(
    r: float,
    bearing: float,
    z: float,
    p_d: float,
    p_l: float,
    d_l: float,
    tilt: float,
    speed: float,
) -> None:
    p = params(
        x_b=r * math.cos(bearing),
        y_b=r * math.sin(bearing),
        z_b=z,
        p_d=p_d,
        p_l=p_l,
        d_l=d_l,
        tilt_rad=tilt,
        clear_z_b=z + 0.5,
    )
    try:
        traj = dig_trajectory(MODEL, p, ORIGIN, HOME, speed=speed)
    except KinematicsError as exc:  # an unreachable dig is refused with a reason, never sent
        assert "out of the arm's reach" in str(exc)
        return
    assert_within_limits(traj)
    check_trajectory(MODEL, traj)


@settings(max_examples=40)
@given(
    st.lists(st.tuples(*[st.floats(-1.0, 1.0)] * 4), min_size=2, max_size=5), st.floats(0.2, 1.0)
)
def test_joint_space_chains_respect_limits(
    waypoints: list[tuple[float, ...]], speed: float
) -> None:
    lo = np.array([MODEL.joint(j).lo_rad for j in JOINTS])
    hi = np.array([MODEL.joint(j).hi_rad for j in JOINTS])
    qs = [lo + (np.asarray(w) + 1) / 2 * (hi - lo) for w in waypoints]
    segs = [joint_segment(f"s{i}", a, b) for i, (a, b) in enumerate(itertools.pairwise(qs))]
    if all(np.allclose(a, b) for a, b in itertools.pairwise(qs)):
        with pytest.raises(PlanningError, match="nothing moves"):
            time_parametrize(MODEL, segs)
        return
    traj = time_parametrize(MODEL, segs, speed=speed)
    assert_within_limits(traj)
    assert np.allclose(traj.positions_rad[-1], qs[-1], atol=1e-9)


def test_curved_path_is_slowed_by_its_curvature() -> None:
    """A tight swing circle must respect acceleration through q'' as well as q'."""

    def circle(u: np.ndarray) -> np.ndarray:
        th = 2 * math.pi * u
        return np.stack(
            [
                0.8 * np.sin(th),
                0.3 + 0.2 * np.cos(th),
                np.full_like(u, -1.5),
                np.full_like(u, -1.0),
            ],
            axis=1,
        )

    traj = time_parametrize(MODEL, [Segment("circle", circle)])
    assert_within_limits(traj)


# -- the checker ----------------------------------------------------------------------------------


def test_checker_names_the_joint_and_the_limit() -> None:
    traj = dig_trajectory(MODEL, params(), ORIGIN, HOME)
    pos = traj.positions_rad.copy()
    pos[100, 1] = math.radians(80.0)
    with pytest.raises(KinematicsError, match=r"boom 80\.0 deg .* outside \[-50, 62\]"):
        check_trajectory(MODEL, replace(traj, positions_rad=pos))
    fast = replace(traj, times_s=traj.times_s * 0.3, velocities_rad_s=traj.velocities_rad_s / 0.3)
    with pytest.raises(KinematicsError, match="limit"):
        check_trajectory(MODEL, fast)
    nan = traj.positions_rad.copy()
    nan[5, 2] = np.nan
    with pytest.raises(PlanningError, match="NaN"):
        check_trajectory(MODEL, replace(traj, positions_rad=nan))
    with pytest.raises(PlanningError, match="increase"):
        check_trajectory(MODEL, replace(traj, times_s=traj.times_s[::-1].copy()))


def test_checker_allows_the_bucket_under_ground_only_while_digging() -> None:
    traj = dig_trajectory(MODEL, params(), ORIGIN, HOME)
    ground = lambda xy: np.full(len(xy), 0.35)  # noqa: E731  (the cut is at 0.0 .. 0.3)
    check_trajectory(MODEL, traj, ground, base=ORIGIN)
    assert traj.may_cut is not None
    never = replace(traj, may_cut=np.zeros_like(traj.may_cut))
    with pytest.raises(PlanningError, match=r"under the terrain .* may not cut"):
        check_trajectory(MODEL, never, ground, base=ORIGIN)


def test_unreachable_dig_is_a_kinematics_error() -> None:
    with pytest.raises(KinematicsError, match="out of the arm's reach"):
        dig_trajectory(MODEL, params(x_b=12.0, y_b=0.0), ORIGIN, HOME)
    with pytest.raises(PlanningError, match="4 finite angles"):
        dig_trajectory(MODEL, params(), ORIGIN, [0.0, np.nan, 0.0, 0.0])


# -- dump -----------------------------------------------------------------------------------------

BED = TruckBed("t1", Pose2D(1.0, -6.9, 0.0), 5.2, 2.3, 1.7, 2.9)


def after_dig() -> np.ndarray:
    return dig_trajectory(MODEL, params(), ORIGIN, HOME).positions_rad[-1]


def test_dump_phases_limits_and_the_bucket_opens_over_the_target() -> None:
    target = dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=BED)
    assert target is not None
    traj = dump_trajectory(MODEL, target, ORIGIN, after_dig())
    assert [p[0] for p in traj.phases] == ["lift", "swing", "open", "return"]
    assert_within_limits(traj)
    teeth, pin = arm_points_map(MODEL, traj.positions_rad, ORIGIN)
    pitch = np.array([forward(MODEL, q).pitch_rad for q in traj.positions_rad])
    _, o0, o1 = next(p for p in traj.phases if p[0] == "open")
    # curled level (nothing leaks) until the opening starts
    assert np.allclose(np.cos(pitch[: o0 - 5]), -1.0, atol=1e-3)
    # the pin stands at the target while the bucket opens, to 90 deg from curled
    assert np.allclose(pin[o0 : o1 + 1], [target.x_map, target.y_map, target.z_map], atol=2e-3)
    assert math.cos(pitch[o1] + math.pi / 2) == pytest.approx(1.0, abs=1e-4)
    # where the bucket centre is while the load can leave (20..90 deg open): inside the bed
    opening = pitch[o0 : o1 + 1] + math.pi
    centre = 0.5 * (teeth[o0 : o1 + 1] + pin[o0 : o1 + 1])
    leaving = opening >= math.radians(20.0) - 1e-6
    for x, y in centre[leaving, :2]:
        assert abs(x - BED.pose.x) <= BED.length_m / 2 - 0.3 + 1e-3
        assert abs(y - BED.pose.y) <= BED.width_m / 2 - 0.3 + 1e-3
    # and the whole swing clears the rails
    _, s0, _ = next(p for p in traj.phases if p[0] == "swing")
    assert teeth[s0:, 2].min() >= BED.rail_z_m + 0.3 - 1e-6


def test_dump_trajectory_checked_against_the_truck_and_terrain() -> None:
    target = dump_target(DumpMode.TRUCK, ORIGIN, MODEL, truck=BED)
    assert target is not None
    traj = dump_trajectory(MODEL, target, ORIGIN, after_dig())

    def site(xy: np.ndarray) -> np.ndarray:  # flat ground with the truck box on it
        lu = xy[:, 0] - BED.pose.x
        lv = xy[:, 1] - BED.pose.y
        over = (np.abs(lu) <= 4.3) & (np.abs(lv) <= 1.3)
        return np.where(over, BED.rail_z_m, 0.0)

    check_trajectory(MODEL, traj, site, base=ORIGIN, clearance_m=0.25)
    low = dump_trajectory(MODEL, target, ORIGIN, after_dig())
    with pytest.raises(PlanningError, match="under the terrain"):
        check_trajectory(MODEL, low, lambda xy: np.full(len(xy), 6.0), base=ORIGIN)


@pytest.mark.parametrize("mode", [DumpMode.FIXED, DumpMode.FLOATING])
def test_dump_to_fixed_and_floating_points(mode: DumpMode) -> None:
    base = BasePose(2.0, 1.0, 0.0, math.radians(2.0), math.radians(-2.0), 0.3, 0.0)
    if mode is DumpMode.FIXED:
        target = dump_target(DumpSpec(mode, point_base_m=(0.5, -6.0, 4.0)), base, MODEL)
    else:
        target = dump_target(
            mode, base, MODEL, plan_point_map=(*tuple(base.pose2d().point_to_map(0.5, -6.0)), 4.0)
        )
    assert target is not None
    traj = dump_trajectory(MODEL, target, base, after_dig())
    assert_within_limits(traj)
    _, pin = arm_points_map(MODEL, traj.positions_rad, base)
    _, o0, o1 = next(p for p in traj.phases if p[0] == "open")
    assert np.allclose(pin[o0 : o1 + 1], [target.x_map, target.y_map, target.z_map], atol=2e-3)
