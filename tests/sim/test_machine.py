"""SimMachine through the Machine port: following, edge checks, failures, base, sensors, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from base.errors import SimulationError
from base.geometry import Pose2D
from sim.scripted import joint_move, run_cycle
from sim.terrain import Terrain
from sim.world import World
from skills.machine_port import BasePath, HandleStatus, JointTrajectory, Machine


def move_to(model, q0, q1, frac=0.7, may_cut=False, label="move") -> JointTrajectory:
    p, v = joint_move(model, np.asarray(q0, float), np.asarray(q1, float), frac, 0.01)
    return JointTrajectory(
        np.arange(len(p)) * 0.01, p, v, (("move", 0, len(p) - 1),), np.full(len(p), may_cut), label
    )


def run(world: World, handle, timeout_s: float = 60.0) -> None:
    end = world.time_s + timeout_s
    while handle.status is HandleStatus.RUNNING and world.time_s < end:
        world.advance(0.1)


def flat_world(cat320, **kw) -> tuple[World, object]:
    t = Terrain.flat(-15.0, -15.0, 30.0, 30.0)
    w = World(t, seed=3)
    return w, w.add_excavator("ex1", cat320, Pose2D(0.0, 0.0, 0.0), **kw)


def test_sim_machine_is_a_machine(demo) -> None:
    _, m, _ = demo
    assert isinstance(m, Machine)
    assert m.id == "ex1" and m.model.name == "cat-320"


def test_follows_a_joint_trajectory_closely(cat320) -> None:
    w, m = flat_world(cat320)
    q0 = np.array(m.joints_true())
    q1 = q0 + np.radians([60.0, 15.0, -20.0, 30.0])
    traj = move_to(cat320, q0, q1)
    h = m.start_joint_trajectory(traj)
    worst = 0.0
    k0 = w.steps
    while h.status is HandleStatus.RUNNING:
        w.step()
        k = min(w.steps - k0, len(traj.times_s) - 1)
        worst = max(worst, float(np.abs(traj.positions_rad[k] - np.array(m.joints_true())).max()))
    assert h.status is HandleStatus.SUCCEEDED, h.reason
    assert worst < math.radians(4.0)
    assert np.array(m.joints_true()) == pytest.approx(q1, abs=math.radians(1.0))
    assert w.time_s < traj.duration_s + 1.0


@pytest.mark.parametrize(
    "bad, match",
    [
        ("nan", "NaN or infinite"),
        ("range", "leaves its range"),
        ("start", "starts .* away"),
        ("shape", r"\(N, 4\)|must be"),
        ("times", "increase strictly"),
    ],
)
def test_bad_trajectories_are_refused_and_change_nothing(cat320, bad, match) -> None:
    w, m = flat_world(cat320)
    q0 = np.array(m.joints_true())
    traj = move_to(cat320, q0, q0 + np.radians([20.0, 5.0, 5.0, 5.0]))
    p, v, t = traj.positions_rad.copy(), traj.velocities_rad_s.copy(), traj.times_s.copy()
    if bad == "nan":
        p[30, 2] = np.nan
    elif bad == "range":
        p[-1, 1] = math.radians(80.0)
    elif bad == "start":
        p += math.radians(20.0)
    elif bad == "shape":
        p = p[:, :3]
    elif bad == "times":
        t[5] = t[4]
    before = (m.joints_true(), w.terrain.digest(), w.time_s)
    with pytest.raises(SimulationError, match=match):
        m.start_joint_trajectory(JointTrajectory(t, p, v))
    w.advance(0.5)
    assert (m.joints_true(), w.terrain.digest()) == before[:2]
    assert m.active_joint_handle is None


def test_cancel_and_preempt(cat320) -> None:
    w, m = flat_world(cat320)
    q0 = np.array(m.joints_true())
    h1 = m.start_joint_trajectory(move_to(cat320, q0, q0 + np.radians([90, 0, 0, 0])))
    w.advance(0.5)
    h1.cancel()
    assert h1.status is HandleStatus.CANCELLED
    q_stop = m.joints_true()
    w.advance(0.5)
    assert m.joints_true() == q_stop, "a cancelled arm stops"
    q = np.array(m.joints_true())
    h2 = m.start_joint_trajectory(move_to(cat320, q, q + np.radians([30, 0, 0, 0])))
    w.advance(0.2)
    h3 = m.start_joint_trajectory(
        move_to(
            cat320,
            np.array(m.joints_true()),
            np.array(m.joints_true()) + np.radians([-10, 0, 0, 0]),
        )
    )
    assert h2.status is HandleStatus.CANCELLED
    run(w, h3)
    assert h3.status is HandleStatus.SUCCEEDED


def test_tracking_error_fails_the_handle(cat320) -> None:
    w, m = flat_world(cat320)
    m.set_joint_gain("boom", 0.0)  # a dead boom valve
    q0 = np.array(m.joints_true())
    h = m.start_joint_trajectory(move_to(cat320, q0, q0 + np.radians([0, 30, 0, 0])))
    run(w, h)
    assert h.status is HandleStatus.FAILED
    assert h.reason.startswith("tracking error: boom")


def test_ground_collision_outside_a_dig_phase_fails(cat320) -> None:
    from skills.kinematics import inverse

    w, m = flat_world(cat320)
    q0 = np.array(m.joints_true())
    q1 = inverse(cat320, (6.0, 0.0, -0.8), -math.pi / 2)
    h = m.start_joint_trajectory(move_to(cat320, q0, q1, may_cut=False))
    run(w, h)
    assert h.status is HandleStatus.FAILED
    assert h.reason.startswith("collision: bucket teeth") and "below the terrain" in h.reason
    # the same move as a dig phase cuts instead
    w2, m2 = flat_world(cat320)
    h2 = m2.start_joint_trajectory(move_to(cat320, q0, q1, may_cut=True))
    run(w2, h2)
    assert h2.status is HandleStatus.SUCCEEDED, h2.reason
    assert float(w2.terrain.heights.min()) < -0.2, "the teeth cut their way down"
    # the move ends with the bucket open (teeth down): the load drops out where it is
    assert m2.bucket_m3 == 0.0 and m2.last_dump is not None
    assert m2.last_dump.target == "terrain" and m2.last_dump.volume_m3 > 0.1


def test_hard_layer_stalls_the_dig(cat320) -> None:
    from skills.kinematics import inverse

    w, m = flat_world(cat320)
    w.terrain.set_hard_layer(0.3)
    q0 = np.array(m.joints_true())
    q1 = inverse(cat320, (6.0, 0.0, -1.0), -math.pi / 2)
    h = m.start_joint_trajectory(move_to(cat320, q0, q1, may_cut=True))
    run(w, h)
    assert h.status is HandleStatus.FAILED
    assert h.reason.startswith("stall:") and "hard layer" in h.reason
    assert float(w.terrain.heights.min()) >= -0.3 - 1e-9
    assert m.teeth_map()[2] >= -0.3 - 0.02


def test_dig_dump_cycle_fills_the_truck(demo) -> None:
    w, m, truck = demo
    h = run_cycle(w, m, truck, depth_m=0.5)
    assert h.status is HandleStatus.SUCCEEDED, h.reason
    assert m.last_dump is not None and m.last_dump.target == "truck:t1"
    assert truck.payload_t() == pytest.approx(m.last_dump.volume_m3 * 1.8)
    assert truck.payload_t() > 0.5
    assert abs(w.soil_budget()["relative_error"]) < 1e-12


def test_dump_that_misses_lands_on_the_terrain(demo) -> None:
    w, m, truck = demo
    truck.depart()  # the truck leaves before the dump
    h = run_cycle(w, m, truck)
    assert h.status is HandleStatus.SUCCEEDED, h.reason
    assert m.last_dump is not None and m.last_dump.target == "terrain"
    assert truck.payload_t() == 0.0
    assert abs(w.soil_budget()["relative_error"]) < 1e-12


def test_base_follows_a_path_and_tilts_on_a_slope(cat320) -> None:
    h = np.zeros((300, 400))
    xs = (np.arange(400) + 0.5) * 0.1
    h += np.where(xs > 20.0, (xs - 20.0) * math.tan(math.radians(8.0)), 0.0)[None, :]
    w = World(Terrain(h, origin_xy=(0.0, -15.0), resolution_m=0.1), seed=1)
    m = w.add_excavator("ex1", cat320, Pose2D(8.0, 0.0, 0.0))
    assert m.true_base_pose().pitch_rad == pytest.approx(0.0, abs=1e-9)
    n = 60
    poses = np.column_stack([np.linspace(8.0, 28.0, n), np.zeros(n), np.zeros(n)])
    path = BasePath(poses, np.zeros(n, bool), speed_limit_m_s=1.2)
    handle = m.start_base_path(path)
    run(w, handle, 120.0)
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    b = m.true_base_pose()
    assert math.hypot(b.x - 28.0, b.y) <= path.goal_tolerance_m + 0.05
    assert b.pitch_rad == pytest.approx(-math.radians(8.0), abs=math.radians(0.3))
    assert b.z == pytest.approx(8.0 * math.tan(math.radians(8.0)), abs=0.05)
    obs = m.observe()
    assert obs.base.pitch_rad == pytest.approx(b.pitch_rad, abs=math.radians(0.5))


def test_base_path_refuses_poses_off_the_site_and_nan(cat320) -> None:
    _w, m = flat_world(cat320)
    poses = np.array([[0.0, 0.0, 0.0], [40.0, 0.0, 0.0]])
    with pytest.raises(SimulationError, match="off the site"):
        m.start_base_path(BasePath(poses, np.zeros(2, bool), speed_limit_m_s=1.0))
    poses[1, 0] = np.nan
    with pytest.raises(SimulationError, match="NaN"):
        m.start_base_path(BasePath(poses, np.zeros(2, bool), speed_limit_m_s=1.0))
    with pytest.raises(SimulationError, match="speed_limit"):
        m.start_base_path(BasePath(poses[:1], np.zeros(1, bool), speed_limit_m_s=float("inf")))
    assert m.active_base_handle is None and m.true_pose2d() == Pose2D(0.0, 0.0, 0.0)


def test_observation_rates_noise_and_stamps(cat320) -> None:
    w, m = flat_world(cat320)
    w.advance(0.37)
    obs = m.observe()
    assert obs.time_s == pytest.approx(0.37)
    assert obs.base.stamp_s == pytest.approx(0.3), "RTK on the 10 Hz grid"
    assert obs.joints.stamp_s == pytest.approx(0.37), "encoders at 100 Hz"
    assert obs.cloud is not None and obs.cloud.stamp_s == pytest.approx(0.3)
    assert obs.cloud.points_map.dtype == np.float32 and obs.cloud.points_map.shape[1] == 3
    assert m.observe().cloud is obs.cloud, "one scan per frame"
    errs = []
    for _ in range(200):
        w.step()
        errs.append(np.array(m.observe().joints.position_rad) - np.array(m.joints_true()))
    sd = float(np.std(errs))
    assert math.radians(0.07) < sd < math.radians(0.13)
    poses = []
    for _ in range(50):
        w.advance(0.1)
        poses.append((m.observe().base.x, m.observe().base.y))
    assert 0.005 < float(np.std(poses)) < 0.02, "centimetre RTK noise"


def test_same_frame_same_noise_whoever_asks(cat320) -> None:
    w, m = flat_world(cat320)
    w.advance(0.2)
    a = m.observe()
    b = m.observe()
    assert a.base == b.base
    assert np.array_equal(a.cloud.points_map, b.cloud.points_map)


def test_fault_injection_lidar_and_localisation(cat320) -> None:
    w, m = flat_world(cat320)
    w.advance(0.1)
    good = m.observe().base
    m.set_lidar_alive(False)
    m.set_localisation_ok(False)
    w.advance(0.3)
    obs = m.observe()
    assert obs.cloud is None and obs.lidar_ok is False
    assert obs.localisation_ok is False and obs.base == good, "pose frozen at the last fix"
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    h = m.start_base_path(BasePath(poses, np.zeros(2, bool), speed_limit_m_s=1.0))
    assert h.status is HandleStatus.FAILED and "localisation" in h.reason
    m.set_lidar_alive(True)
    m.set_localisation_ok(True)
    w.advance(0.1)
    obs = m.observe()
    assert obs.cloud is not None and obs.localisation_ok and obs.base.stamp_s > good.stamp_s


def test_a_sluggish_joint_that_never_settles_fails(cat320) -> None:
    w, m = flat_world(cat320)
    m.set_joint_gain("stick", 0.02)  # moves, but far too slowly
    q0 = np.array(m.joints_true())
    h = m.start_joint_trajectory(move_to(cat320, q0, q0 + np.radians([0, 0, 8.0, 0])))
    run(w, h)
    assert h.status is HandleStatus.FAILED
    assert h.reason.startswith("tracking: did not settle")
