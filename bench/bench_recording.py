"""``recording``: MCAP write rate and size per simulated hour for a typical one-excavator site.

The synthetic run per simulated second, stated so the figures can be scaled: one excavator
observed at 10 Hz (joint states, pose, bucket load), a 20 000-point LiDAR scan (the simulator's
default) kept once per second (``cloud_period_s=1``), tree status and cmd_vel at 10 Hz, a
2000-sample joint trajectory every 20 s, three trucks' poses at 5 Hz, KPIs every 10 s, and a
40 x 60 m terrain snapshot at 0.1 m every 60 s. Clouds and terrain are smooth surfaces with 2 cm
noise, so zstd sees data like the simulator's. Sizes are extrapolated linearly to an hour.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from app.observers.recording import RecordingObserver
from app.recording import Recorder, read_summary
from base.geometry import Pose2D
from bench import Ctx, benchmark
from executive import session
from skills.machine_port import BasePose, JointState, JointTrajectory, Observation, PointCloud


def _surface(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 0.8 * np.sin(x / 7.0) * np.cos(y / 5.0) + 0.02 * x


def _scene(rng: np.random.Generator) -> dict[str, Any]:
    n = 20_000
    r, a = rng.uniform(1.0, 40.0, n), rng.uniform(-0.86, 0.86, n)
    x, y = r * np.cos(a), r * np.sin(a)
    cloud = np.stack([x, y, _surface(x, y) + rng.normal(0, 0.02, n)], axis=1).astype(np.float32)
    gy, gx = np.mgrid[0:400, 0:600] * 0.1
    terrain = _surface(gx, gy) + rng.normal(0, 0.02, gx.shape)
    t = np.linspace(0.0, 20.0, 2001)
    q = np.stack(
        [
            0.5 * np.sin(t / 3),
            0.3 * np.cos(t / 4),
            -1.2 + 0.2 * np.sin(t / 2),
            -1.0 + 0.4 * np.sin(t / 5),
        ],
        axis=1,
    )
    status = {
        "status": "RUNNING",
        "tip": "Dig",
        "root": "exc1",
        "nodes": [[f"node_{k}", "RUNNING" if k % 3 else "SUCCESS"] for k in range(40)],
    }
    return {
        "cloud": cloud,
        "terrain": terrain,
        "traj": (t, q, np.gradient(q, t, axis=0)),
        "status": status,
    }


def write_run(
    path: Path, sim_s: float, scene: dict[str, Any], *, clouds: bool = True, terrain: bool = True
) -> Any:
    t_traj, q, qd = scene["traj"]
    traj = JointTrajectory(t_traj, q, qd, phases=(("dig", 0, 2000),), label="cycle")
    with Recorder(path, cloud_period_s=1.0) as rec:
        for k in range(round(sim_s * 10)):
            t = k * 0.1
            if terrain and k % 600 == 0:
                rec.terrain_snapshot(t, scene["terrain"], (0.0, 0.0), 0.1)
            if k % 200 == 0:
                rec.joint_trajectory(t, "exc1", traj)
            i = int(t * 100) % len(t_traj)
            obs = Observation(
                t,
                BasePose(10 + 0.01 * t, 5.0, 0.2, 0.01, -0.02, 0.3, t),
                JointState(tuple(q[i]), tuple(qd[i]), t),  # type: ignore[arg-type]
                PointCloud(scene["cloud"], math.floor(t)) if clouds else None,
                0.8,
            )
            rec.observation("exc1", obs)
            rec.tree_status(t, "exc1", {**scene["status"], "t": t})
            rec.cmd_vel(t, "exc1", 0.3, 0.01)
            if k % 2 == 0:
                for j in range(3):
                    rec.truck_pose(t, f"truck{j}", Pose2D(30 + j * 10 - t * 0.5, 12.0, math.pi))
            if k % 100 == 0:
                rec.kpis(t, {"loaded_t": 0.5 * t, "trucks_waiting": 1, "excavator_idle": 0.1})
        return rec


def _measure(sim_s: float, scene: dict[str, Any], **kw: bool) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        t0 = time.perf_counter()
        rec = write_run(path, sim_s, scene, **kw)
        wall = time.perf_counter() - t0
        size = path.stat().st_size
    return {
        "wall_s": wall,
        "messages": float(rec.messages),
        "bytes": float(size),
        "messages_per_s": rec.messages / wall,
        "sim_messages_per_s": rec.messages / sim_s,
        "mb_per_sim_hour": size * 3600.0 / sim_s / 1e6,
    }


@benchmark("recording")
def recording(ctx: Ctx) -> dict[str, Any]:
    scene = _scene(np.random.default_rng(7))
    sim_s = 60.0 if ctx.quick else 300.0
    full = _measure(sim_s, scene)
    no_bulk = _measure(sim_s, scene, clouds=False, terrain=False)
    repeats = [_measure(30.0, scene)["wall_s"] for _ in range(ctx.repeats(3, 1))]
    return {
        "median_s": float(np.median(repeats)),  # wall time to record 30 simulated s
        "sim_s": sim_s,
        "messages_per_s": full["messages_per_s"],
        "messages_per_sim_s": full["sim_messages_per_s"],
        "mb_per_sim_hour": full["mb_per_sim_hour"],
        "mb_per_sim_hour_without_clouds_and_terrain": no_bulk["mb_per_sim_hour"],
        "messages_per_sim_s_without_clouds_and_terrain": no_bulk["sim_messages_per_s"],
        "messages_per_s_without_clouds_and_terrain": no_bulk["messages_per_s"],
    }


TINY_PILE = """kind: pile
machine: cat-320
zone: {corner_m: [0.0, -1.0], heading_deg: 0.0, length_m: 2.0, width_m: 2.0}
material_top_m: 0.3
dump: {mode: fixed, point_base_m: [0.5, -5.0, 1.5]}
"""


@benchmark("recording_run")
def recording_run(ctx: Ctx) -> dict[str, Any]:
    """A real ``digsite run --record`` of the paper's pile (a 2 x 2 x 0.3 m pile with
    ``--quick``): messages per simulated second, MCAP size per simulated hour, and the wall time
    the recording adds over the same run without it (which must end with the same terrain)."""

    with tempfile.TemporaryDirectory(prefix="digsite-bench-rec-") as tmp:
        tiny = Path(tmp) / "tiny.yaml"
        tiny.write_text(TINY_PILE)
        session.start(
            session.RunConfig(str(tiny), f"{tmp}/warm", resolution_m=0.2, progress=False)
        )  # imports and caches warm
        paper = Path(__file__).resolve().parents[1] / "examples" / "paper_pile.yaml"
        task, res = (tiny, 0.2) if ctx.quick else (paper, 0.1)
        plain = session.start(
            session.RunConfig(str(task), f"{tmp}/plain", resolution_m=res, progress=False)
        )
        path = Path(tmp) / "run.mcap"
        rec = session.start(
            session.RunConfig(str(task), f"{tmp}/rec", resolution_m=res, progress=False),
            [RecordingObserver(path)],
        )
        s = read_summary(path)
    assert rec["terrain_digest"] == plain["terrain_digest"], "recording changed the run"
    sim = float(rec["sim_time_s"])
    extra = rec["wall_time_s"] - plain["wall_time_s"]
    return {
        "median_s": extra,
        "sim_s": sim,
        "messages": s.messages,
        "messages_per_sim_s": s.messages / sim,
        "mb_per_sim_hour": s.size_bytes / 1e6 / sim * 3600.0,
        "wall_plain_s": plain["wall_time_s"],
        "wall_recorded_s": rec["wall_time_s"],
        "overhead_ms_per_sim_s": 1e3 * extra / sim,
    }
