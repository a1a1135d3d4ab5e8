"""PID with anti-windup, the valve look-up table, and the pure-pursuit base tracker."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.geometry import Pose2D, wrap_angle
from skills.catalogue import load_catalogue
from skills.controllers import (
    PidController,
    PidGains,
    PurePursuitTracker,
    ValveTable,
    joint_tables,
    split_segments,
)
from skills.machine_port import BasePath, BaseTracker

MODEL = load_catalogue()["cat-320"]


def test_pid_feed_forward_and_proportional() -> None:
    pid = PidController(PidGains(kp=2.0, ki=0.0), out_limit=1.0)
    assert pid.update(1.0, 0.3, 0.9, 0.01) == pytest.approx(0.3 + 2.0 * 0.1)


def test_pid_integral_clamps_and_stops_while_saturated() -> None:
    gains = PidGains(kp=1.0, ki=10.0, integral_limit=0.05)
    pid = PidController(gains, out_limit=0.5)
    for _ in range(1000):  # huge error: saturated the whole time
        out = pid.update(10.0, 0.0, 0.0, 0.01)
    assert out == 0.5
    assert pid.integral == 0.0, "no integration while saturated in the error's direction"
    pid = PidController(gains, out_limit=100.0)
    for _ in range(1000):
        pid.update(1.0, 0.0, 0.0, 0.01)
    assert pid.integral == pytest.approx(0.05), "integral clamped"
    # after the error reverses the integral unwinds at once, no long overshoot
    pid.update(0.0, 0.0, 0.0, 0.01)
    assert pid.integral <= 0.05


def test_pid_closes_a_dead_band_offset() -> None:
    table = ValveTable.progressive(0.5, dead_band_ma=200.0)
    pid = PidController(PidGains(), out_limit=0.5)
    q, v, dt = 0.0, 0.0, 0.01
    plant = ValveTable.progressive(0.5, dead_band_ma=260.0)  # worse dead band than the table
    for _ in range(600):
        u = pid.update(0.2, 0.0, q, dt)
        v += (plant.velocity_for(table.current_for(u)) - v) * 0.1
        q += v * dt
    assert q == pytest.approx(0.2, abs=math.radians(0.5))


def test_valve_table_monotone_with_dead_band() -> None:
    t = ValveTable.progressive(1.0, dead_band_ma=180.0, max_current_ma=600.0)
    vs = np.linspace(-1.2, 1.2, 241)
    cur = [t.current_for(v) for v in vs]
    assert all(b >= a for a, b in itertools.pairwise(cur))
    assert t.current_for(0.0) == 0.0
    assert t.current_for(1e-6) > 180.0, "commands jump the dead band"
    assert t.current_for(5.0) == 600.0
    assert t.velocity_for(179.0) == 0.0 and t.velocity_for(-179.0) == 0.0
    assert t.velocity_for(900.0) == 1.0


@given(v=st.floats(-1.0, 1.0))
def test_valve_table_round_trip(v: float) -> None:
    t = ValveTable.progressive(1.0)
    assert t.velocity_for(t.current_for(v)) == pytest.approx(v, abs=1e-9)


def test_valve_table_rejects_non_monotone() -> None:
    with pytest.raises(ValueError):
        ValveTable((0.0, 0.5, 0.4), (100.0, 200.0, 300.0))
    with pytest.raises(ValueError):
        ValveTable((0.0, 0.5), (100.0, 90.0))


def test_joint_tables_full_flow_at_the_rate_limit() -> None:
    tables = joint_tables(MODEL)
    assert [t.max_velocity for t in tables] == [
        MODEL.joint(n).rate_rad_s for n in ("swing", "boom", "stick", "bucket")
    ]


# -- pure pursuit on an ideal unicycle (the simulator's own base is tested in tests/sim) ----------


def drive(
    tracker: BaseTracker, path: BasePath, start: Pose2D, t_max: float = 120.0
) -> tuple[Pose2D, str | None, float, list[float]]:
    tracker.reset(path)
    x, y, h = start.x, start.y, start.heading_rad
    v = w = 0.0
    dt, t = 0.1, 0.0
    speeds: list[float] = []
    while t < t_max:
        cmd = tracker.command(Pose2D(x, y, h), v, w, t)
        if cmd.done or cmd.failure:
            return Pose2D(x, y, h), cmd.failure, t, speeds
        v, w = cmd.v_m_s, cmd.omega_rad_s
        speeds.append(v)
        for _ in range(10):
            x += v * math.cos(h) * 0.01
            y += v * math.sin(h) * 0.01
            h = wrap_angle(h + w * 0.01)
        t += dt
    return Pose2D(x, y, h), "timeout", t, speeds


def straight(
    x0: float, x1: float, heading: float = 0.0, n: int = 40, reverse: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    xs = np.linspace(x0, x1, n)
    return np.column_stack([xs, np.zeros(n), np.full(n, heading)]), np.full(n, reverse)


def test_pure_pursuit_forward_stops_inside_the_tolerances() -> None:
    poses, rev = straight(0.0, 12.0)
    path = BasePath(poses, rev, speed_limit_m_s=1.0)
    end, failure, _, speeds = drive(PurePursuitTracker(MODEL), path, Pose2D(0.0, 0.4, 0.1))
    assert failure is None
    assert math.hypot(end.x - 12.0, end.y) <= path.goal_tolerance_m
    assert abs(wrap_angle(end.heading_rad)) <= path.goal_tolerance_rad
    assert max(speeds) <= 1.0 + 1e-9 and min(speeds) >= 0.0


def test_pure_pursuit_reverse_segment_drives_backwards() -> None:
    poses, rev = straight(0.0, -8.0, heading=0.0, reverse=True)
    path = BasePath(poses, rev, speed_limit_m_s=0.8)
    end, failure, _, speeds = drive(PurePursuitTracker(MODEL), path, Pose2D(0.0, 0.0, 0.0))
    assert failure is None
    assert math.hypot(end.x + 8.0, end.y) <= path.goal_tolerance_m
    assert max(speeds) <= 1e-9, "reverse segment is driven backwards"


def test_pure_pursuit_follows_a_cusp_and_a_curve() -> None:
    a, ra = straight(0.0, 6.0)
    ang = np.linspace(0.0, math.pi / 2, 30)
    arc = np.column_stack([6.0 - 5.0 * np.sin(ang), 5.0 - 5.0 * np.cos(ang), -ang])
    poses = np.vstack([a, arc[1:]])
    rev = np.concatenate([ra, np.full(len(arc) - 1, True)])
    path = BasePath(
        poses, rev, speed_limit_m_s=1.0, goal_tolerance_m=0.25, goal_tolerance_rad=math.radians(4)
    )
    assert [r for _, r in split_segments(path)] == [False, True]
    end, failure, _, speeds = drive(PurePursuitTracker(MODEL), path, Pose2D(0.0, 0.0, 0.0))
    assert failure is None
    goal = path.goal
    assert math.hypot(end.x - goal.x, end.y - goal.y) <= 0.25
    assert abs(wrap_angle(end.heading_rad - goal.heading_rad)) <= math.radians(4)
    assert min(speeds) < 0 < max(speeds)


def test_pure_pursuit_turns_on_the_spot_for_a_heading_goal() -> None:
    path = BasePath(np.array([[0.0, 0.0, 1.5]]), np.array([False]), speed_limit_m_s=1.0)
    end, failure, _, _ = drive(PurePursuitTracker(MODEL), path, Pose2D(0.0, 0.0, 0.0))
    assert failure is None
    assert abs(wrap_angle(end.heading_rad - 1.5)) <= path.goal_tolerance_rad
    assert math.hypot(end.x, end.y) < 0.05


def test_pure_pursuit_reports_no_progress() -> None:
    poses, rev = straight(0.0, 10.0)
    tracker = PurePursuitTracker(MODEL)
    tracker.reset(BasePath(poses, rev, speed_limit_m_s=1.0))
    cmd = None
    for k in range(400):  # the base never moves
        cmd = tracker.command(Pose2D(0.0, 0.0, 0.0), 0.0, 0.0, k * 0.1)
        if cmd.failure:
            break
    assert cmd is not None and cmd.failure and "no progress" in cmd.failure


def test_pure_pursuit_state_round_trip() -> None:
    poses, rev = straight(0.0, 10.0)
    path = BasePath(poses, rev, speed_limit_m_s=1.0)
    a = PurePursuitTracker(MODEL)
    a.reset(path)
    for k in range(5):
        a.command(Pose2D(0.5 * k, 0.0, 0.0), 0.5, 0.0, 0.1 * k)
    b = PurePursuitTracker(MODEL)
    b.reset(path)
    b.load_state_dict(a.state_dict())
    pose = Pose2D(3.0, 0.1, 0.0)
    assert a.command(pose, 0.5, 0.0, 1.0) == b.command(pose, 0.5, 0.0, 1.0)
