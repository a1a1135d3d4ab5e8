"""``ros``: ROS 2 round trip from a point cloud in to a joint trajectory out, across processes.

This process plays the machine: it publishes ``pose`` and ``joint_states`` and then a
``points`` cloud, and times until the ``joint_trajectory`` comes back. A child process runs an
executive reflex on a real ``RosMachine`` (``python -m bench.bench_ros --reflex``): it polls
``observe()`` every millisecond and, on each new scan, starts a 20 s, 2000-sample trajectory.
So the figure is DDS transport both ways (Fast DDS, loopback, random domain, localhost
discovery) plus digsite's conversions on both sides (PointCloud2 -> numpy in the RosMachine,
JointTrajectory -> CDR bytes and back, as SimNode decodes it) plus up to 1 ms of polling; the
executive's own planning time and tick period come on top.
"""

from __future__ import annotations

import argparse
import os
import secrets
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from app.ros import conversions as cv
from app.ros.machine import RosMachine
from app.ros.qos import QosKind
from app.ros.runtime import RosRuntime, publisher, subscription
from bench import Ctx, benchmark
from skills.catalogue import get_machine
from skills.machine_port import BasePose, JointState, JointTrajectory

TRAJ_SAMPLES = 2001


def _trajectory(q0: np.ndarray) -> Any:
    t = np.linspace(0.0, 20.0, TRAJ_SAMPLES)
    pos = q0 + 0.1 * np.sin(t)[:, None]
    return JointTrajectory(t, pos, np.gradient(pos, t, axis=0), label="reflex")


def reflex(domain: int) -> None:
    """The child: a RosMachine that answers every new scan with a trajectory (until killed)."""

    with RosRuntime("reflex", domain_id=domain, localhost_only=True) as ros:
        machine = RosMachine(
            ros.node, "bench", get_machine("cat-320"), tracker_factory=lambda: None
        )  # type: ignore[arg-type,return-value]
        machine.wait_ready(timeout_s=30.0)
        print("ready", flush=True)
        last = None
        while True:
            obs = machine.observe()
            if obs.cloud is not None and obs.cloud.stamp_s != last:
                last = obs.cloud.stamp_s
                machine.start_joint_trajectory(_trajectory(obs.joints.as_array()))
            time.sleep(0.001)


class _Rig:
    """The parent's publishers and the trajectory subscriber, on one RosRuntime."""

    def __init__(self, ros: Any) -> None:
        self.cv = cv
        self.pubs = {
            rel: publisher(ros.node, f"/bench/{rel}", typ, QosKind.SENSOR)
            for rel, typ in (
                ("points", "sensor_msgs/msg/PointCloud2"),
                ("pose", "geometry_msgs/msg/PoseStamped"),
                ("joint_states", "sensor_msgs/msg/JointState"),
            )
        }
        self.got = threading.Event()
        self.t_recv = 0.0
        self.sub = subscription(
            ros.node,
            "/bench/joint_trajectory",
            "trajectory_msgs/msg/JointTrajectory",
            QosKind.COMMAND,
            self._on_trajectory,
            raw=True,
        )

    def _on_trajectory(self, data: bytes) -> None:
        # decoded as SimNode decodes it: the figure includes the machine side's conversion
        if len(self.cv.trajectory_from_cdr(data).times_s) == TRAJ_SAMPLES:
            self.t_recv = time.perf_counter()
            self.got.set()

    def state(self, t: float) -> None:
        cv = self.cv
        self.pubs["pose"].publish(
            cv.to_ros("geometry_msgs/msg/PoseStamped", cv.pose_msg(BasePose(0, 0, 0, 0, 0, 0, t)))
        )
        js = JointState((0.0, 0.2, -1.2, -1.0), (0.0,) * 4, t)
        self.pubs["joint_states"].publish(
            cv.to_ros("sensor_msgs/msg/JointState", cv.joint_state_msg(js))
        )

    def round_trip(self, cloud_msg: Any) -> float | None:
        self.got.clear()
        t0 = time.perf_counter()
        self.pubs["points"].publish(cloud_msg)
        if not self.got.wait(timeout=2.0):
            return None
        return self.t_recv - t0


def _cloud(n: int, t: float, cv: Any) -> Any:
    pts = np.random.default_rng(n).normal(size=(n, 3)).astype(np.float32)
    return cv.to_ros("sensor_msgs/msg/PointCloud2", cv.point_cloud_msg(pts, t))


def _measure(rig: _Rig, n_points: int, repeats: int) -> dict[str, float]:
    samples, lost = [], 0
    for k in range(repeats + 2):
        t = 1.0 + 0.01 * k + n_points * 1e-9
        rig.state(t)
        dt = rig.round_trip(_cloud(n_points, t, rig.cv))
        if k < 2:
            continue  # warm-up: first fragments, allocations
        if dt is None:
            lost += 1
        else:
            samples.append(dt)
        time.sleep(0.05)
    samples.sort()
    return {
        "median_s": statistics.median(samples) if samples else float("nan"),
        "p99_s": samples[min(len(samples) - 1, round(0.99 * (len(samples) - 1)))]
        if samples
        else float("nan"),
        "lost": float(lost),
    }


def _conversion_costs(ctx: Ctx) -> dict[str, float]:
    pts = np.random.default_rng(1).normal(size=(20_000, 3)).astype(np.float32)
    cloud = cv.to_ros("sensor_msgs/msg/PointCloud2", cv.point_cloud_msg(pts, 1.0))
    traj = _trajectory(np.zeros(4))
    r = ctx.repeats(50, 5)
    return {
        "cloud_to_ros_20k_s": Ctx.time(
            lambda: cv.to_ros("sensor_msgs/msg/PointCloud2", cv.point_cloud_msg(pts, 1.0)), r
        )["median_s"],
        "cloud_from_msg_20k_s": Ctx.time(lambda: cv.cloud_from_msg(cloud), r)["median_s"],
        "trajectory_to_ros_2001_s": Ctx.time(
            lambda: cv.to_ros("trajectory_msgs/msg/JointTrajectory", cv.trajectory_msg(traj)), r
        )["median_s"],
        "trajectory_cdr_2001_s": Ctx.time(lambda: cv.trajectory_cdr(traj), r)["median_s"],
        "trajectory_from_cdr_2001_s": Ctx.time(
            lambda: cv.trajectory_from_cdr(cv.trajectory_cdr(traj)), r
        )["median_s"],
    }


@benchmark("ros")
def ros_round_trip(ctx: Ctx) -> dict[str, Any]:
    domain = 1 + secrets.randbelow(101)  # not seeded: concurrent runs must not share a domain
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    child = subprocess.Popen(
        [sys.executable, "-m", "bench.bench_ros", "--reflex", "--domain", str(domain)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    out: dict[str, Any] = {}
    try:
        with RosRuntime("bench", domain_id=domain, localhost_only=True) as ros:
            rig = _Rig(ros)
            ready = threading.Event()
            threading.Thread(
                target=lambda: (child.stdout.readline(), ready.set()),  # type: ignore[union-attr]
                daemon=True,
            ).start()
            while not ready.wait(0.05):
                rig.state(0.0)
            repeats = ctx.repeats(40, 5)
            for n in (1_000, 20_000, 100_000):
                m = _measure(rig, n, repeats)
                out[f"points_{n}_median_s"], out[f"points_{n}_p99_s"] = m["median_s"], m["p99_s"]
                out[f"points_{n}_lost"] = m["lost"]
    finally:
        child.terminate()
        child.wait(timeout=10)
    out.update(_conversion_costs(ctx))
    return {"median_s": out["points_20000_median_s"], **out}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--reflex", action="store_true")
    ap.add_argument("--domain", type=int, required=True)
    args = ap.parse_args()
    reflex(args.domain)
