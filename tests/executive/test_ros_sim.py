"""``RosMachine`` against the real simulator (``sim.scripted.demo_world``) served by ``SimNode``
in another process over DDS: the arm follows a trajectory on the hydraulic model and the tracked
base follows the MPC's ``cmd_vel``, with the simulator's sensor noise on the way back."""

from __future__ import annotations

import math
import secrets
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from app.ros.machine import RosMachine
from app.ros.runtime import RosRuntime
from skills.catalogue import get_machine
from skills.machine_port import BasePath, HandleStatus, JointTrajectory

PEER = Path(__file__).with_name("ros_peer.py")


@pytest.fixture(scope="module")
def session():
    """(the executive's ROS runtime, its RosMachine) against the simulator in another process."""
    from skills.mpc import MPCTracker

    domain = 1 + secrets.randbelow(101)  # not seeded: concurrent runs must not share a domain
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        peer = subprocess.Popen(
            [sys.executable, str(PEER), "--world", "demo", "--domain", str(domain)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert peer.stdout is not None and peer.stdout.readline().strip() == "ready"
            with RosRuntime("executive", domain_id=domain, localhost_only=True) as ros:
                model = get_machine("cat-320")
                m = RosMachine(ros.node, "ex1", model, tracker_factory=lambda: MPCTracker(model))
                m.wait_ready(timeout_s=20.0)
                yield ros, m
                m.close()
        finally:
            assert peer.stdin is not None
            peer.stdin.close()
            try:
                peer.wait(timeout=10)
            except subprocess.TimeoutExpired:
                peer.kill()
                raise


@pytest.fixture(scope="module")
def machine(session):
    return session[1]


def test_robot_description_is_the_machines_urdf_latched(session, tmp_path) -> None:
    import urchin

    from app.ros.qos import QosKind
    from app.ros.runtime import subscription

    ros, _ = session
    got: list[str] = []
    # subscribed long after the simulator published it: only a latched topic delivers it
    sub = subscription(
        ros.node,
        "/ex1/robot_description",
        "std_msgs/msg/String",
        QosKind.LATCHED,
        lambda msg: got.append(msg.data),
    )
    deadline = time.monotonic() + 10.0
    while not got:
        assert time.monotonic() < deadline, "no robot_description within 10 s"
        time.sleep(0.05)
    ros.node.destroy_subscription(sub)
    path = tmp_path / "ex1.urdf"
    path.write_text(got[0])
    robot = urchin.URDF.load(str(path))
    assert [j.name for j in robot.actuated_joints] == ["swing", "boom", "stick", "bucket"]


def _wait_done(handle, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not handle.status.done:
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def test_arm_follows_a_trajectory_on_the_simulated_hydraulics(machine):
    from sim.scripted import joint_move

    obs = _wait_for_scan(machine)
    assert obs.cloud is not None and len(obs.cloud.points_map) > 1000  # the simulated LiDAR
    q0 = obs.joints.as_array()
    q1 = q0 + np.radians([30.0, 5.0, -5.0, 10.0])
    pos, vel = joint_move(machine.model, q0, q1, 0.7, 0.01)
    traj = JointTrajectory(
        np.arange(len(pos)) * 0.01,
        pos,
        vel,
        (("move", 0, len(pos) - 1),),
        np.zeros(len(pos), bool),
        "swing-30",
    )
    handle = machine.start_joint_trajectory(traj)
    _wait_done(handle, traj.duration_s + 15.0)
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    assert np.allclose(machine.observe().joints.as_array(), q1, atol=0.03)


def test_tracked_base_follows_the_mpc_over_cmd_vel(machine):
    start = machine.observe().base
    c, s = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
    d = np.linspace(0.0, 2.0, 21)
    poses = np.column_stack([start.x + c * d, start.y + s * d, np.full(21, start.yaw_rad)])
    path = BasePath(
        poses,
        np.zeros(21, bool),
        speed_limit_m_s=0.5,
        goal_tolerance_m=0.25,
        goal_tolerance_rad=math.radians(5),
    )
    handle = machine.start_base_path(path)
    _wait_done(handle, 40.0)
    assert handle.status is HandleStatus.SUCCEEDED, handle.reason
    end = machine.observe().base
    assert math.hypot(end.x - poses[-1, 0], end.y - poses[-1, 1]) <= 0.3  # RTK noise included


def _wait_for_scan(machine):
    deadline = time.monotonic() + 10
    while (obs := machine.observe()).cloud is None:
        assert time.monotonic() < deadline, "no scan"
        time.sleep(0.05)
    return obs
