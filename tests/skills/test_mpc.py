from __future__ import annotations

import math

import numpy as np
import pytest

from base.errors import InputError
from base.geometry import Pose2D
from skills.bmsp import plan_base_move
from skills.catalogue import get_machine
from skills.machine_port import BasePath
from skills.mpc import MPCLimits, MPCTracker, UnicycleMPC
from skills.occupancy import OccupancyGrid
from tests.skills.bmsp_checks import assert_collision_free

MODEL = get_machine("cat-320")


def straight_reference(h: int, v: float, dt: float = 0.1, heading: float = 0.0) -> np.ndarray:
    s = v * dt * np.arange(h + 1)
    return np.column_stack([s * math.cos(heading), s * math.sin(heading), np.full(h + 1, heading)])


def test_the_problem_is_dpp_and_is_built_once():
    mpc = UnicycleMPC(MODEL)
    problem = mpc.problem
    assert problem.is_dpp()
    assert {p.name() for p in problem.parameters()} == {
        "e0",
        "v_ref",
        "omega_ref",
        "v_lo",
        "v_hi",
        "u_prev",
    }
    for k in range(3):
        mpc.solve((0.0, 0.1 * k, 0.0), straight_reference(20, 0.5))
    assert mpc.problem is problem


def test_it_steers_back_onto_the_reference():
    mpc = UnicycleMPC(MODEL)
    ref = straight_reference(20, 0.5)
    v, om, info = mpc.solve(Pose2D(0.0, 0.5, 0.0), ref, u_prev=(0.5, 0.0))
    assert info["ok"] and info["status"] == "optimal"
    assert om < 0.0 and 0.3 < v <= MODEL.travel_speed_m_s  # left of the path: turn right
    v, om, _ = mpc.solve(Pose2D(0.0, -0.5, 0.0), ref, u_prev=(0.5, 0.0))
    assert om > 0.0
    v, om, _ = mpc.solve(Pose2D(0.0, 0.0, 0.2), ref, u_prev=(0.5, 0.0))
    assert om < 0.0  # heading left of the path


def test_commands_stay_within_the_speed_and_turn_rate_limits():
    limits = MPCLimits(v_max_m_s=0.8, omega_max_rad_s=0.3)
    mpc = UnicycleMPC(limits)
    ref = straight_reference(20, 0.8)
    for state in [(0.0, 5.0, 2.0), (-3.0, -4.0, -2.5), (2.0, 0.0, math.pi)]:
        v, om, info = mpc.solve(state, ref)
        assert info["ok"]
        assert abs(v) <= 0.8 + 1e-9 and abs(om) <= 0.3 + 1e-9
    back = straight_reference(20, -0.5)  # reversing along the x axis
    v, _, _ = mpc.solve((0.0, 0.0, 0.0), back)
    assert v < 0.0


def test_a_reference_of_the_wrong_shape_is_an_input_error():
    mpc = UnicycleMPC(MODEL, horizon=10)
    with pytest.raises(InputError, match=r"\(11, 3\)"):
        mpc.solve((0.0, 0.0, 0.0), np.zeros((20, 3)))


# -- tracking through the simulator's SimMachine ---------------------------------------------------


def sim_world(piles=(), size_m: float = 40.0):
    from sim.terrain import Terrain
    from sim.world import World

    terrain = Terrain.flat(0.0, 0.0, size_m, size_m, resolution_m=0.2)
    for x0, y0, x1, y1, h in piles:
        terrain.add_pile([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], h, side_slope_deg=35.0)
    return World(terrain, seed=5)


def truth_grid(world) -> OccupancyGrid:
    t = world.terrain
    return OccupancyGrid.from_heightmap(
        t.heights, origin_xy=t.origin_xy, resolution_m=t.resolution_m, footprint=MODEL.footprint_m
    )


def drive(
    world, path: BasePath, start: Pose2D, *, limit_s: float = 200.0, fault=None, **tracker_options
):
    """Drive ``path`` with the MPC tracker on a SimMachine at the world's 10 Hz; returns
    (handle, true final pose, true poses every 0.1 s, the tracker)."""
    from skills.machine_port import HandleStatus

    made: list[MPCTracker] = []

    def factory(model):
        made.append(MPCTracker(model, **tracker_options))
        return made[-1]

    machine = world.add_excavator("ex1", MODEL, start, tracker_factory=factory)
    handle = machine.start_base_path(path)
    trace = []
    while handle.status is HandleStatus.RUNNING and world.time_s < limit_s:
        if fault is not None:
            fault(world.time_s, machine)
        world.advance(0.1)
        p = machine.true_pose2d()
        trace.append((p.x, p.y, p.heading_rad))
    return handle, machine.true_pose2d(), np.asarray(trace), made[0]


def cross_track(trace: np.ndarray, path: BasePath) -> float:
    d = np.hypot(
        trace[:, None, 0] - path.poses[None, :, 0], trace[:, None, 1] - path.poses[None, :, 1]
    )
    return float(d.min(axis=1).max())


def goal_errors(path: BasePath, pose: Pose2D) -> tuple[float, float]:
    g = path.goal
    return (
        math.hypot(pose.x - g.x, pose.y - g.y),
        abs(math.remainder(pose.heading_rad - g.heading_rad, 2 * math.pi)),
    )


def test_tracks_a_u_turn_round_a_pile_and_stops_within_tolerance():
    from skills.machine_port import HandleStatus

    world = sim_world(piles=[(16.0, 0.0, 20.0, 22.0, 2.0)])
    grid = truth_grid(world)
    start, target = Pose2D(10.0, 6.0, math.pi / 2), Pose2D(26.0, 6.0, -math.pi / 2)
    path = plan_base_move(start, target, grid, MODEL, reverse_allowed=False, speed_limit_m_s=0.79)
    handle, pose, trace, tracker = drive(world, path, start)
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    dist, dh = goal_errors(path, pose)
    assert dist <= 0.2 and dh <= math.radians(3.0)
    assert cross_track(trace, path) < 0.3
    assert trace[:, 1].max() > 22.0  # it drove round the pile's end
    assert_collision_free(trace, grid)  # the machine itself, not only the plan
    assert len(tracker.solve_times_s) > 100  # one MPC solve per 10 Hz step


def test_tracks_a_turn_with_cusps_in_reverse():
    from skills.machine_port import HandleStatus

    world = sim_world()
    start, target = Pose2D(12.0, 10.0, 0.0), Pose2D(12.0, 13.0, math.pi)
    path = plan_base_move(start, target, truth_grid(world), MODEL)
    assert path.reverse.any()
    handle, pose, trace, _ = drive(world, path, start)
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    dist, dh = goal_errors(path, pose)
    assert dist <= 0.2 and dh <= math.radians(3.0)
    assert cross_track(trace, path) < 0.3


def test_plans_from_the_machines_own_scan_and_drives_round_the_pile():
    from skills.bmsp import plan_base_move_from_cloud
    from skills.machine_port import HandleStatus

    world = sim_world(piles=[(8.0, 14.0, 13.0, 18.0, 2.5)])
    start, target = Pose2D(10.0, 5.0, math.pi / 2), Pose2D(10.0, 30.0, math.pi / 2)
    scout = world.add_excavator("scout", MODEL, start)
    cloud = scout.observe().cloud
    assert cloud is not None and len(cloud.points_map) > 1000
    del world.machines["scout"]
    plan = plan_base_move_from_cloud(start, target, cloud.points_map, MODEL, margin_m=8.0)
    assert plan.source == "hybrid_astar"
    handle, pose, trace, _ = drive(world, plan.path, start)
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    assert goal_errors(plan.path, pose)[0] <= 0.2
    assert_collision_free(trace, truth_grid(world))


def test_a_base_that_does_not_move_fails_for_lack_of_progress():
    from skills.machine_port import HandleStatus

    world = sim_world()
    start = Pose2D(10.0, 10.0, 0.0)
    path = plan_base_move(start, Pose2D(25.0, 10.0, 0.0), truth_grid(world), MODEL)

    def seized(t, machine):
        machine.base.gain = 0.0  # the travel motors give no flow

    handle, _, _, _ = drive(world, path, start, fault=seized, stall_timeout_s=3.0)
    assert handle.status is HandleStatus.FAILED
    assert handle.reason.startswith("tracker: no progress along the path for 3.")
    assert world.time_s < 5.0


def test_a_push_off_the_path_fails_on_the_tracking_error_bound():
    from skills.machine_port import HandleStatus

    world = sim_world()
    start = Pose2D(10.0, 10.0, 0.0)
    path = plan_base_move(start, Pose2D(30.0, 10.0, 0.0), truth_grid(world), MODEL)

    def slide(t, machine):
        if abs(t - 5.0) < 1e-6:
            machine.base.y += 2.0  # the machine slides 2 m sideways

    handle, _, _, _ = drive(world, path, start, fault=slide)
    assert handle.status is HandleStatus.FAILED
    assert "tracking error 2." in handle.reason and "exceeds 1.5 m" in handle.reason


def test_a_tracker_without_a_path_says_so():
    cmd = MPCTracker(MODEL).command(Pose2D(0, 0, 0), 0.0, 0.0, 0.0)
    assert cmd.failure is not None and "reset" in cmd.failure
