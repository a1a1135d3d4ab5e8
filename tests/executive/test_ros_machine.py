"""``RosMachine`` against a simulated excavator in another process, over DDS on loopback.

The peer (``ros_peer.py``) serves a kinematic test double through the real ``SimNode``; the two
processes share only a random ``ROS_DOMAIN_ID`` with localhost-only discovery, so parallel runs
and other ROS graphs on the host do not see each other. The base path is tracked by the real
MPC tracker (``skills.mpc.MPCTracker``) over ``cmd_vel``.
"""

from __future__ import annotations

import json
import math
import secrets
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from app.ros.machine import RosMachine, RosMachineConfig
from app.ros.qos import QosKind
from app.ros.runtime import RosRuntime, subscription
from base.errors import LinkError
from skills.catalogue import get_machine
from skills.machine_port import BasePath, HandleStatus, JointTrajectory

PEER = Path(__file__).with_name("ros_peer.py")
START_Q = np.array((0.0, 0.2, -1.2, -1.0))


def _wait(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@pytest.fixture(scope="module")
def link():
    # not seeded on purpose: two runs at once must not share a domain
    domain = 1 + secrets.randbelow(101)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        peer = subprocess.Popen(
            [sys.executable, str(PEER), "--id", "exc1", "--domain", str(domain)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert peer.stdout is not None and peer.stdout.readline().strip() == "ready"
            with RosRuntime(
                "executive", namespace="/exc1", domain_id=domain, localhost_only=True
            ) as ros:
                yield ros, peer
        finally:
            assert peer.stdin is not None
            peer.stdin.close()
            try:
                peer.wait(timeout=10)
            except subprocess.TimeoutExpired:
                peer.kill()
                raise


@pytest.fixture(scope="module")
def machine(link):
    from skills.mpc import MPCTracker

    ros, _ = link
    model = get_machine("cat-320")
    config = RosMachineConfig(timeout_factor=1.0, timeout_margin_s=1.0)
    m = RosMachine(
        ros.node,
        "exc1",
        model,
        tracker_factory=lambda: MPCTracker(model),
        truck_mode=True,
        config=config,
    )
    m.wait_ready(timeout_s=20.0)
    yield m
    m.close()


@pytest.fixture(scope="module")
def echo(link):
    ros, _ = link
    box: dict[str, dict] = {}
    sub = subscription(
        ros.node,
        "/exc1/test/echo",
        "std_msgs/msg/String",
        QosKind.LATCHED,
        lambda msg: box.__setitem__("last", json.loads(msg.data)),
    )
    yield box
    ros.node.destroy_subscription(sub)


def _ramp(start, goal, duration_s: float, label: str) -> JointTrajectory:
    t = np.linspace(0.0, duration_s, int(duration_s * 100) + 1)
    s = (1 - np.cos(np.pi * t / duration_s)) / 2
    pos = np.asarray(start) + s[:, None] * (np.asarray(goal) - np.asarray(start))
    vel = np.gradient(pos, t, axis=0)
    cut = np.zeros(len(t), dtype=bool)
    cut[20:60] = True
    return JointTrajectory(
        t,
        pos,
        vel,
        phases=(("approach", 0, 19), ("drag", 20, len(t) - 1)),
        may_cut=cut,
        label=label,
    )


def test_observation_arrives_from_the_other_process(machine):
    obs = _wait(lambda: (o := machine.observe()).cloud is not None and o, 10, "a point cloud")
    assert obs.base.x == pytest.approx(1.0, abs=1e-6) and obs.base.y == pytest.approx(2.0)
    assert np.allclose(obs.joints.position_rad, START_Q, atol=1e-9)
    assert obs.cloud is not None and obs.cloud.points_map.shape == (64, 3)
    # the scan is a 6 m ring about the base, in the map frame
    ranges = np.hypot(obs.cloud.points_map[:, 0] - 1.0, obs.cloud.points_map[:, 1] - 2.0)
    assert np.allclose(ranges, 6.0, atol=1e-4)
    assert obs.localisation_ok and obs.lidar_ok and obs.bucket_load_m3 == 0.25


def test_truck_bed_is_latched_from_the_fleet(machine):
    bed = _wait(machine.truck_bed, 10, "the truck bed")
    assert (bed.truck_id, bed.floor_z_m, bed.rail_z_m, bed.rated_payload_t) == (
        "t7",
        1.1,
        2.7,
        20.0,
    )


def test_joint_trajectory_succeeds_when_the_joints_reach_its_end(machine, echo):
    goal = START_Q + np.array([0.4, 0.1, 0.2, -0.3])
    handle = machine.start_joint_trajectory(_ramp(START_Q, goal, 1.5, "swing-test"))
    assert handle.status is HandleStatus.RUNNING
    _wait(lambda: handle.status.done, 10, "the trajectory to finish")
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    assert np.allclose(machine.observe().joints.position_rad, goal, atol=0.03)
    # phases and may_cut crossed over joint_trajectory/meta
    body = _wait(
        lambda: echo.get("last", {}).get("label") == "swing-test" and echo["last"],
        5,
        "the peer's echo",
    )
    assert body["phases"] == [["approach", 0, 19], ["drag", 20, 150]] and body["may_cut"] == 40
    # back to the start for the next tests
    back = machine.start_joint_trajectory(_ramp(goal, START_Q, 1.0, "back"))
    _wait(lambda: back.status.done, 10, "the return")
    assert back.status is HandleStatus.SUCCEEDED


def test_unreachable_trajectory_fails_with_a_reason(machine):
    model = machine.model
    beyond = START_Q.copy()
    beyond[1] = model.joints["boom"].hi_rad + 0.3  # past the boom's limit: the peer clamps it
    handle = machine.start_joint_trajectory(_ramp(START_Q, beyond, 0.5, "too-high"))
    _wait(lambda: handle.status.done, 10, "the timeout")
    assert handle.status is HandleStatus.FAILED
    assert "too-high" in handle.reason and "boom" in handle.reason
    back = machine.start_joint_trajectory(
        _ramp(machine.observe().joints.as_array(), START_Q, 1.0, "back")
    )
    _wait(lambda: back.status.done, 10, "the return")


def test_cancel_stops_the_arm(machine):
    goal = START_Q + np.array([1.0, 0.0, 0.0, 0.0])
    handle = machine.start_joint_trajectory(_ramp(START_Q, goal, 3.0, "long"))
    time.sleep(0.8)
    handle.cancel()
    assert handle.status is HandleStatus.CANCELLED
    time.sleep(0.5)
    swing = machine.observe().joints.position_rad[0]
    time.sleep(0.5)
    assert machine.observe().joints.position_rad[0] == swing  # stopped, short of the goal
    assert 0.0 < swing < 1.0
    back = machine.start_joint_trajectory(
        _ramp(machine.observe().joints.as_array(), START_Q, 1.0, "back")
    )
    _wait(lambda: back.status.done, 10, "the return")


def test_base_path_is_tracked_over_cmd_vel(machine):
    start = machine.observe().base
    poses = np.array([[start.x + d, start.y, 0.0] for d in np.linspace(0.0, 1.5, 16)])
    path = BasePath(
        poses,
        np.zeros(len(poses), bool),
        speed_limit_m_s=0.6,
        goal_tolerance_m=0.15,
        goal_tolerance_rad=math.radians(5),
    )
    handle = machine.start_base_path(path)
    _wait(lambda: handle.status.done, 30, "the base to reach the goal")
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    end = machine.observe().base
    assert math.hypot(end.x - poses[-1, 0], end.y - poses[-1, 1]) <= 0.15


def test_observe_before_anything_arrived_is_a_link_error(link):
    ros, _ = link
    lonely = RosMachine(ros.node, "nobody", get_machine("cat-320"), tracker_factory=lambda: None)  # type: ignore[arg-type,return-value]
    try:
        with pytest.raises(LinkError, match="nobody"):
            lonely.observe()
        with pytest.raises(LinkError, match="/nobody/pose"):
            lonely.wait_ready(timeout_s=0.2)
    finally:
        lonely.close()
