"""Checkpoints of a ``World``: one ``.npz`` file (no pickle) restoring the run to the bit.

Arrays (terrain, truck beds, running trajectories, the cached scan) are stored as arrays; every
scalar goes through JSON, whose float repr round-trips exactly. Random streams are
counter-based (``sim.noise``), so the clock is their whole state. A running joint trajectory is
saved with its progress and controller state; a running base path too when its tracker offers
``state_dict()`` / ``load_state_dict()`` (the pure-pursuit tracker does), else saving refuses.
A checkpoint carries the scenario fingerprint: restoring into another scenario is refused with a
``SimulationError`` before anything changes.
"""

from __future__ import annotations

import importlib
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from base.errors import SimulationError
from base.geometry import Pose2D
from sim.arm import ArmParams, TrajectoryRun
from sim.base import BaseParams
from sim.lidar import LidarConfig
from sim.machine import BaseRun, DumpEvent
from sim.sensors import FrameState, RtkConfig
from sim.terrain import Terrain
from sim.truck import TruckSpec
from sim.world import SoilParams, World
from skills.controllers import PidGains
from skills.machine_model import model_from_dict
from skills.machine_port import BasePath, JointTrajectory, SimpleHandle

if TYPE_CHECKING:
    from sim.machine import SimMachine, TrackerFactory
    from sim.world import World

FORMAT = "digsite-sim-checkpoint/1"


def factory_name(factory: object) -> str | None:
    mod = getattr(factory, "__module__", None)
    qual = getattr(factory, "__qualname__", None)
    if not mod or not qual or "<" in qual:
        return None
    return f"{mod}:{qual}"


def import_factory(name: str) -> TrackerFactory:
    mod, _, qual = name.partition(":")
    obj: Any = importlib.import_module(mod)
    for part in qual.split("."):
        obj = getattr(obj, part)
    return obj


# -- save ---------------------------------------------------------------------------------------


def save(world: World, path: str | Path) -> Path:
    """Write the world's whole state to ``path`` (an ``.npz``); returns the path written."""
    path = Path(path)
    world._pending.flush()
    arrays: dict[str, np.ndarray] = {}
    t = world.terrain
    arrays["terrain_heights"] = t.heights
    arrays["terrain_ground"] = t.ground
    arrays["initial_heights"] = world._initial_terrain
    arrays["initial_ground"] = world._initial_ground
    if t.hard_z is not None:
        arrays["terrain_hard"] = t.hard_z
    meta: dict[str, Any] = {
        "format": FORMAT,
        "fingerprint": world.fingerprint(),
        "seed": world.seed,
        "soil": asdict(world.soil),
        "dt": world.physics_dt_s,
        "frame_rate_hz": 1.0 / (world.steps_per_frame * world.physics_dt_s),
        "steps": world.steps,
        "origin": list(t.origin_xy),
        "res": t.resolution_m,
        "terrain_version": t.version,
        "budget": {"spill_m3": world._budget.spill_m3, "spills": world._budget.spills},
        "scenario": world._scenario,
        "machines": [_machine_state(m, arrays) for m in world.machines.values()],
        "trucks": [_truck_state(tr, arrays) for tr in world.trucks.values()],
    }
    arrays["meta"] = np.array(json.dumps(meta))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]
    tmp.replace(path)
    return path


def _machine_state(m: SimMachine, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    a, b = m.arm, m.base
    pre = f"m{m.index}_"
    st: dict[str, Any] = {
        "id": m.id,
        "tracker_factory": factory_name(m.tracker_factory),
        "arm": {
            "q": a.q,
            "v": a.v,
            "current": a.current_ma,
            "at_limit": a.at_limit,
            "gain": a.gain,
            "pid": [list(p.state()) for p in a.pids],
        },
        "base": {
            "x": b.x,
            "y": b.y,
            "yaw": b.yaw,
            "v_left": b.v_left,
            "v_right": b.v_right,
            "cur_left": b.cur_left,
            "cur_right": b.cur_right,
            "gain": b.gain,
            "z": b.z,
            "roll": b.roll,
            "pitch": b.pitch,
            "rot": list(b.rot),
            "fit_key": None if b._fit_key is None else list(b._fit_key),
        },
        "bucket_m3": m.bucket_m3,
        "lidar_alive": m.lidar_alive,
        "localisation_ok": m.localisation_ok,
        "dumps": m.dumps,
        "last_dump": None if m.last_dump is None else asdict(m.last_dump),
        "good_frame": None if m._good_frame is None else _frame_dict(m._good_frame),
        "teeth": list(m._teeth),
    }
    assert m._frame_state is not None
    st["frame"] = _frame_dict(m._frame_state)
    cached = m.sensors.cached_cloud()
    if cached is not None and getattr(cached[1], "evaluated", True):
        st["cloud"] = {"frame": cached[0], "stamp_s": cached[1].stamp_s}
        arrays[pre + "cloud"] = cached[1].points_map
    st["traj"] = _traj_state(m, arrays, pre)
    st["base_run"] = _base_run_state(m, arrays, pre)
    return st


def _frame_dict(fs: Any) -> dict[str, Any]:
    return {
        "frame": fs.frame,
        "stamp_s": fs.stamp_s,
        "base": list(fs.base),
        "base_rot": list(fs.base_rot),
        "swing_rad": fs.swing_rad,
        "mount_m": list(fs.mount_m),
        "tilt_deg": fs.tilt_deg,
    }


def _frame_from(f: dict[str, Any]) -> Any:
    return FrameState(
        int(f["frame"]),
        float(f["stamp_s"]),
        tuple(f["base"]),
        tuple(f["base_rot"]),
        float(f["swing_rad"]),
        tuple(f["mount_m"]),
        float(f["tilt_deg"]),
    )


def _traj_state(m: SimMachine, arrays: dict[str, np.ndarray], pre: str) -> dict[str, Any] | None:
    run = m._traj
    if run is None:
        return None
    tr = run.traj
    arrays[pre + "traj_t"] = np.asarray(tr.times_s, dtype=float)
    arrays[pre + "traj_p"] = np.asarray(tr.positions_rad, dtype=float)
    arrays[pre + "traj_v"] = np.asarray(tr.velocities_rad_s, dtype=float)
    if tr.may_cut is not None:
        arrays[pre + "traj_cut"] = np.asarray(tr.may_cut, dtype=bool)
    return {
        "label": tr.label,
        "phases": [list(p) for p in tr.phases],
        "steps": run.steps,
        "k": run.k,
        "err_steps": run.err_steps,
        "stall_steps": run.stall_steps,
    }


def _base_run_state(
    m: SimMachine, arrays: dict[str, np.ndarray], pre: str
) -> dict[str, Any] | None:
    run = m._base_run
    if run is None:
        return None
    get = getattr(run.tracker, "state_dict", None)
    if get is None:
        raise SimulationError(
            f"cannot checkpoint '{m.id}' while it drives a base path: its "
            f"tracker {type(run.tracker).__name__} has no state_dict(); "
            f"checkpoint between commands"
        )
    p = run.path
    arrays[pre + "path_poses"] = np.asarray(p.poses, dtype=float)
    arrays[pre + "path_rev"] = np.asarray(p.reverse, dtype=bool)
    return {
        "speed_limit_m_s": p.speed_limit_m_s,
        "goal_tolerance_m": p.goal_tolerance_m,
        "goal_tolerance_rad": p.goal_tolerance_rad,
        "label": p.label,
        "tracker": get(),
    }


def _truck_state(tr: Any, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    arrays[f"truck_{tr.id}_load"] = tr.load
    return {
        "id": tr.id,
        "pose": [tr.pose.x, tr.pose.y, tr.pose.heading_rad],
        "ground_z_m": tr.ground_z_m,
        "spotted": tr.spotted,
        "on_site": tr.on_site,
        "hauled_m3": tr.hauled_m3,
        "version": tr.version,
    }


# -- load ---------------------------------------------------------------------------------------


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise SimulationError(f"{path}: not a readable simulator checkpoint ({exc})") from exc
    if "meta" not in arrays:
        raise SimulationError(f"{path}: not a simulator checkpoint (no 'meta' record)")
    meta = json.loads(str(arrays["meta"]))
    if meta.get("format") != FORMAT:
        raise SimulationError(
            f"{path}: checkpoint format {meta.get('format')!r}, this simulator reads {FORMAT!r}"
        )
    return meta, arrays


def restore_into(world: World, path: str | Path) -> None:
    """Put ``world`` back to a checkpoint of the same scenario (else ``SimulationError``, and
    nothing changes)."""
    path = Path(path)
    meta, arrays = _read(path)
    mine = world.fingerprint()
    if meta["fingerprint"] != mine:
        raise SimulationError(
            f"{path}: checkpoint of another scenario (fingerprint "
            f"{meta['fingerprint']}, this world is {mine}); nothing restored"
        )
    _apply(world, meta, arrays, path)


def load(
    path: str | Path,
    *,
    expected_fingerprint: str | None = None,
    tracker_factory: TrackerFactory | None = None,
) -> World:
    """Rebuild a world from a checkpoint file alone (machine models travel in the file).

    Trackers: ``tracker_factory`` if given, else the factory recorded in the file when it is
    importable (a module-level class or function), else the pure-pursuit tracker.
    """
    path = Path(path)
    meta, arrays = _read(path)
    if expected_fingerprint is not None and meta["fingerprint"] != expected_fingerprint:
        raise SimulationError(
            f"{path}: checkpoint of another scenario (fingerprint "
            f"{meta['fingerprint']}, expected {expected_fingerprint})"
        )
    terrain = Terrain(
        arrays["initial_heights"],
        origin_xy=tuple(meta["origin"]),
        resolution_m=meta["res"],
        ground=arrays["initial_ground"],
        hard_z=arrays.get("terrain_hard"),
    )
    world = World(
        terrain,
        seed=meta["seed"],
        soil=SoilParams(**meta["soil"]),
        physics_dt_s=meta["dt"],
        frame_rate_hz=meta["frame_rate_hz"],
    )
    states = {m["id"]: m for m in meta["machines"]}
    trucks = {t["id"]: t for t in meta["trucks"]}
    for ent in meta["scenario"]:
        if ent["kind"] == "excavator":
            st = states[ent["id"]]
            factory = tracker_factory
            if factory is None and st["tracker_factory"]:
                factory = import_factory(st["tracker_factory"])
            arm = dict(ent["arm"])
            arm["pid"] = PidGains(**arm["pid"])
            b = st["base"]
            world.add_excavator(
                ent["id"],
                model_from_dict(ent["model"]),
                Pose2D(b["x"], b["y"], b["yaw"]),
                lidar=LidarConfig(**ent["lidar"]),
                tracker_factory=factory,
                joints_rad=tuple(st["arm"]["q"]),
                arm=ArmParams(**arm),
                base=BaseParams(**ent["base"]),
                rtk=RtkConfig(**ent["rtk"]),
            )
        else:
            p = trucks[ent["id"]]["pose"]
            world.add_truck(ent["id"], TruckSpec(**ent["spec"]), Pose2D(*p))
    if world.fingerprint() != meta["fingerprint"]:
        raise SimulationError(
            f"{path}: rebuilt scenario does not match the checkpoint's "
            f"fingerprint (corrupt or edited file)"
        )
    _apply(world, meta, arrays, path)
    return world


def _apply(world: World, meta: dict[str, Any], arrays: dict[str, np.ndarray], path: Path) -> None:
    """Write the saved state into ``world`` (same scenario, checked by the caller)."""
    t = world.terrain
    heights = arrays["terrain_heights"]
    if heights.shape != t.shape:
        raise SimulationError(f"{path}: terrain shape {heights.shape} does not match {t.shape}")
    ids = [m["id"] for m in meta["machines"]]
    if ids != list(world.machines):
        raise SimulationError(f"{path}: machines {ids} do not match {list(world.machines)}")
    world._pending.flush()
    t.heights[...] = heights
    t.ground[...] = arrays["terrain_ground"]
    t.hard_z = None if "terrain_hard" not in arrays else np.array(arrays["terrain_hard"])
    t.version = int(meta["terrain_version"])
    world.steps = int(meta["steps"])
    world._budget.spill_m3 = float(meta["budget"]["spill_m3"])
    world._budget.spills = int(meta["budget"]["spills"])
    for st in meta["machines"]:
        _apply_machine(world.machines[st["id"]], st, arrays)
    for st in meta["trucks"]:
        _apply_truck(world.trucks[st["id"]], st, arrays)


def _apply_machine(m: SimMachine, st: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    pre = f"m{m.index}_"
    a, b = m.arm, m.base
    s = st["arm"]
    a.q, a.v, a.current_ma = list(s["q"]), list(s["v"]), list(s["current"])
    a.at_limit, a.gain = list(s["at_limit"]), list(s["gain"])
    for pid, (integral, prev) in zip(a.pids, s["pid"], strict=True):
        pid.set_state(integral, prev)
    s = st["base"]
    for k in (
        "x",
        "y",
        "yaw",
        "v_left",
        "v_right",
        "cur_left",
        "cur_right",
        "gain",
        "z",
        "roll",
        "pitch",
    ):
        setattr(b, k, float(s[k]))
    b.rot = tuple(s["rot"])
    b._fit_key = None if s["fit_key"] is None else tuple(s["fit_key"])
    m.bucket_m3 = float(st["bucket_m3"])
    m.lidar_alive, m.localisation_ok = bool(st["lidar_alive"]), bool(st["localisation_ok"])
    m.dumps = int(st["dumps"])
    m.last_dump = None if st["last_dump"] is None else DumpEvent(**st["last_dump"])
    m._good_frame = None if st["good_frame"] is None else _frame_from(st["good_frame"])
    m._teeth = tuple(st["teeth"])
    m._frame_state = _frame_from(st["frame"])
    m.sensors._fix = None
    m.sensors._cloud = None
    if "cloud" in st:
        m.sensors.set_cached_cloud(
            int(st["cloud"]["frame"]), arrays[pre + "cloud"], float(st["cloud"]["stamp_s"])
        )
    m._traj = None
    if st["traj"] is not None:
        _apply_traj(m, st["traj"], arrays, pre)
    m._base_run = None
    if st["base_run"] is not None:
        r = st["base_run"]
        path = BasePath(
            np.array(arrays[pre + "path_poses"]),
            np.array(arrays[pre + "path_rev"]),
            r["speed_limit_m_s"],
            r["goal_tolerance_m"],
            r["goal_tolerance_rad"],
            r["label"],
        )
        tracker = m.tracker_factory(m.model)
        tracker.reset(path)
        tracker.load_state_dict(r["tracker"])  # type: ignore[attr-defined]
        handle = SimpleHandle()
        run = BaseRun(path, tracker, handle)
        handle.on_cancel.append(lambda: m._cancel_base(run))
        m._base_run = run


def _apply_traj(m: SimMachine, s: dict[str, Any], arrays: dict[str, np.ndarray], pre: str) -> None:
    cut = arrays.get(pre + "traj_cut")
    traj = JointTrajectory(
        np.array(arrays[pre + "traj_t"]),
        np.array(arrays[pre + "traj_p"]),
        np.array(arrays[pre + "traj_v"]),
        tuple((str(n), int(a), int(b)) for n, a, b in s["phases"]),
        None if cut is None else np.array(cut),
        s["label"],
    )
    handle = SimpleHandle()
    run = TrajectoryRun(traj, handle)
    run.steps, run.k = int(s["steps"]), int(s["k"])
    run.err_steps, run.stall_steps = int(s["err_steps"]), int(s["stall_steps"])
    handle.on_cancel.append(lambda: m._cancel_arm(run))
    m._traj = run


def _apply_truck(tr: Any, st: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    tr._pose = Pose2D(*st["pose"])
    tr._cs = (math.cos(tr._pose.heading_rad), math.sin(tr._pose.heading_rad))
    tr.ground_z_m = float(st["ground_z_m"])
    tr.load[...] = arrays[f"truck_{tr.id}_load"]
    tr.spotted, tr.on_site = bool(st["spotted"]), bool(st["on_site"])
    tr.hauled_m3 = float(st["hauled_m3"])
    tr.version = int(st["version"])
