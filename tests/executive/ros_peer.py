"""A simulated excavator served over ROS 2 by ``SimNode``, run as a separate process by the tests.

``KinematicMachine`` is a test double of the simulator (``sim.world`` is being written alongside;
the lead binds the real one to ``SimNode`` the same way): joints follow a trajectory exactly,
clamped to the model's joint limits, and the base integrates the unicycle commands its tracker
(the node's ``CmdVelTracker``, i.e. the executive's ``cmd_vel``) gives at 10 Hz. Everything else
(DDS, QoS, message conversion, SimNode) is the real thing.

Usage: ``python tests/executive/ros_peer.py --id exc1 --domain 42`` (or ``--world demo`` for the
real simulator's demo world); prints ``ready`` and runs until stdin closes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from app.ros import conversions as cv
from app.ros.qos import QosKind
from app.ros.runtime import RosRuntime, publisher
from app.ros.sim_node import CmdVelTracker, SimNode
from base.geometry import Pose2D
from skills.catalogue import JOINTS, MachineModel, get_machine
from skills.machine_port import (
    BasePath,
    BasePose,
    BaseTracker,
    JointState,
    JointTrajectory,
    Observation,
    PointCloud,
    SimpleHandle,
    TruckBed,
)

START_Q = (0.0, 0.2, -1.2, -1.0)
CLOUD_LOCAL = np.array(
    [
        [6.0 * math.cos(a), 6.0 * math.sin(a), 0.5]
        for a in np.linspace(0, 2 * math.pi, 64, endpoint=False)
    ],
    dtype=np.float32,
)


class KinematicMachine:
    """Joints follow trajectories exactly (within limits); the base follows its tracker."""

    def __init__(self, model: MachineModel, tracker: BaseTracker) -> None:
        self.model = model
        self.tracker = tracker
        self.t = 0.0
        self.q = np.array(START_Q)
        self.qd = np.zeros(4)
        self.base = np.array([1.0, 2.0, 0.0])
        self.v = self.w = 0.0
        self.lo = np.array([model.joints[j].lo_rad for j in JOINTS])
        self.hi = np.array([model.joints[j].hi_rad for j in JOINTS])
        self.traj: tuple[JointTrajectory, float, SimpleHandle] | None = None
        self.path: SimpleHandle | None = None
        self.next_track = 0.0
        self.started: list[JointTrajectory] = []

    def observe(self) -> Observation:
        pose = BasePose(*self.base[:2], 0.0, 0.0, 0.0, self.base[2], self.t)
        scan_t = math.floor(self.t * 2) / 2  # a new scan every 0.5 s
        cloud = PointCloud(pose.pose2d().to_map(CLOUD_LOCAL).astype(np.float32), scan_t)
        js = JointState(tuple(self.q), tuple(self.qd), self.t)  # type: ignore[arg-type]
        return Observation(self.t, pose, js, cloud, 0.25)

    def start_joint_trajectory(self, trajectory: JointTrajectory) -> SimpleHandle:
        handle = SimpleHandle()
        self.traj = (trajectory, self.t, handle)
        self.started.append(trajectory)
        return handle

    def start_base_path(self, path: BasePath) -> SimpleHandle:
        self.tracker.reset(path)
        self.path = SimpleHandle()
        self.path.on_cancel.append(self._stop_base)
        return self.path

    def _stop_base(self) -> None:
        self.v = self.w = 0.0

    def advance(self, dt: float) -> None:
        self.t += dt
        self._joints()
        if self.path is not None and self.path.status.value == "RUNNING":
            if self.t + 1e-9 >= self.next_track:
                self.next_track = self.t + 0.1
                cmd = self.tracker.command(Pose2D(*self.base), self.v, self.w, self.t)
                self.v, self.w = cmd.v_m_s, cmd.omega_rad_s
            self.base += dt * np.array(
                [self.v * math.cos(self.base[2]), self.v * math.sin(self.base[2]), self.w]
            )

    def _joints(self) -> None:
        if self.traj is None:
            return
        traj, t0, handle = self.traj
        if handle.status.value == "CANCELLED":
            self.traj, self.qd = None, np.zeros(4)
            return
        s = self.t - t0
        q = np.array([np.interp(s, traj.times_s, traj.positions_rad[:, i]) for i in range(4)])
        self.q = np.clip(q, self.lo, self.hi)
        self.qd = (
            np.array([np.interp(s, traj.times_s, traj.velocities_rad_s[:, i]) for i in range(4)])
            if s < traj.duration_s
            else np.zeros(4)
        )
        if s >= traj.duration_s:
            handle.finish()
            self.traj = None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--id", default="exc1")
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--model", default="cat-320")
    ap.add_argument(
        "--world",
        choices=("kinematic", "demo"),
        default="kinematic",
        help="demo: the real simulator's sim.scripted.demo_world, machine 'ex1'",
    )
    args = ap.parse_args()
    if args.world == "demo":
        serve_demo_world(args.domain)
        return
    model = get_machine(args.model)
    tracker = CmdVelTracker()
    machine = KinematicMachine(model, tracker)
    with RosRuntime(f"sim_{args.id}", domain_id=args.domain, localhost_only=True) as ros:
        SimNode(ros.node, args.id, machine, machine.advance, tracker=tracker)
        bed = TruckBed("t7", Pose2D(9.0, -3.0, 0.4), 6.0, 2.6, 1.1, 2.7, 4.0, 20.0, 24.0)
        bed_pub = publisher(
            ros.node, f"/{args.id}/truck/bed", "visualization_msgs/msg/Marker", QosKind.LATCHED
        )
        bed_pub.publish(cv.to_ros("visualization_msgs/msg/Marker", cv.truck_bed_msg(bed, 0.0)))
        echo = publisher(ros.node, f"/{args.id}/test/echo", "std_msgs/msg/String", QosKind.LATCHED)

        def report() -> None:
            if machine.started:
                last = machine.started[-1]
                cut = int(last.may_cut.sum()) if last.may_cut is not None else -1
                body = {
                    "label": last.label,
                    "phases": last.phases,
                    "may_cut": cut,
                    "n": len(machine.started),
                }
                echo.publish(cv.to_ros("std_msgs/msg/String", cv.json_msg(body)))

        ros.node.create_timer(0.1, report)
        print("ready", flush=True)
        sys.stdin.read()  # the test closes our stdin to stop us
    json.dump({"t": machine.t}, sys.stdout)


def serve_demo_world(domain: int) -> None:
    """The real simulator (World, SimMachine with its hydraulic arm, tracked base, LiDAR and RTK
    noise) served as ``/ex1`` by ``SimNode``, stepping at real time."""
    from sim.scripted import demo_world

    world, machine, _truck = demo_world(seed=7)
    with RosRuntime("sim_ex1", domain_id=domain, localhost_only=True) as ros:
        SimNode(ros.node, "ex1", machine, world.advance, step_s=world.physics_dt_s)
        print("ready", flush=True)
        sys.stdin.read()
    json.dump({"t": world.time_s}, sys.stdout)


if __name__ == "__main__":
    main()
