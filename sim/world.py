"""The simulated site: a clock, the terrain, excavators and trucks, stepped deterministically.

``World(terrain, seed=...)`` then ``add_excavator`` / ``add_truck``; ``step()`` is one physics
step (100 Hz by default), ``advance(0.1)`` what the executive calls between 10 Hz ticks. The same
scenario and seed give bit-identical results; ``save_checkpoint`` / ``load_checkpoint`` resume a
run exactly (``sim.checkpoint``). Soil is conserved: ``soil_budget()`` sums terrain, buckets, beds,
what trucks hauled away and what was spilled off the site.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

from base.errors import SimulationError
from base.geometry import FloatArray, Pose2D
from sim.arm import ArmParams
from sim.base import BaseParams
from sim.lidar import LidarConfig, PendingScans
from sim.machine import SimMachine, TrackerFactory
from sim.sensors import RtkConfig
from sim.terrain import Terrain
from sim.truck import SimTruck, TruckSpec
from skills.controllers import PurePursuitTracker
from skills.kinematics import inverse
from skills.machine_model import JOINTS, MachineModel, model_to_dict


@dataclass(frozen=True)
class SoilParams:
    """Soil of the site. Volumes in the simulator are bank m^3 (no swell)."""

    density_t_m3: float = 1.8
    repose_deg: float = 35.0
    leak_open_deg: float = 40.0  # a carried load drops out once the bucket opens this far
    fill_limit: float = 1.0  # bucket holds fill_limit x its heaped volume

    def __post_init__(self) -> None:
        for name, ok in (
            ("density_t_m3", self.density_t_m3 > 0),
            ("repose_deg", 0 < self.repose_deg < 90),
            ("leak_open_deg", 0 <= self.leak_open_deg < 180),
            ("fill_limit", self.fill_limit > 0),
        ):
            if not ok or not math.isfinite(getattr(self, name)):
                raise SimulationError(f"SoilParams.{name} = {getattr(self, name)!r} is invalid")

    @property
    def leak_open_rad(self) -> float:
        return math.radians(self.leak_open_deg)


@dataclass
class _Budget:
    spill_m3: float = 0.0
    spills: int = 0
    datum_m: float = 0.0
    initial_m3: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)


class World:
    """Clock, terrain, machines and trucks; deterministic for a given scenario and seed."""

    def __init__(
        self,
        terrain: Terrain,
        *,
        seed: int,
        soil: SoilParams | None = None,
        physics_dt_s: float = 0.01,
        frame_rate_hz: float = 10.0,
    ) -> None:
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
            raise SimulationError(f"seed must be a non-negative integer, got {seed!r}")
        if not (math.isfinite(physics_dt_s) and 0 < physics_dt_s <= 0.1):
            raise SimulationError(f"physics_dt_s must be in (0, 0.1], got {physics_dt_s!r}")
        spf = 1.0 / (frame_rate_hz * physics_dt_s)
        if abs(spf - round(spf)) > 1e-9 or round(spf) < 1:
            raise SimulationError(
                f"the sensor frame period 1/{frame_rate_hz} s must be a whole "
                f"number of physics steps of {physics_dt_s} s"
            )
        self.terrain = terrain
        self.seed = seed
        self.soil = soil or SoilParams()
        self.physics_dt_s = float(physics_dt_s)
        self.steps_per_frame = round(spf)
        self.steps = 0
        self.machines: dict[str, SimMachine] = {}
        self.trucks: dict[str, SimTruck] = {}
        self._pending = PendingScans(lambda: self.terrain.heights)
        self._initial_terrain = terrain.heights.copy()
        self._initial_ground = terrain.ground.copy()
        self._budget = _Budget(datum_m=float(terrain.heights.min()) - 1.0)
        self._budget.initial_m3 = terrain.total_volume_m3(self._budget.datum_m)
        self._scenario: list[dict[str, Any]] = []
        terrain.add_listener(self._pending.terrain_changing)

    # -- building the scenario ------------------------------------------------------------------

    def add_excavator(
        self,
        id: str,
        model: MachineModel,
        pose: Pose2D,
        *,
        lidar: LidarConfig | None = None,
        tracker_factory: TrackerFactory | None = None,
        joints_rad: tuple[float, float, float, float] | None = None,
        arm: ArmParams | None = None,
        base: BaseParams | None = None,
        rtk: RtkConfig | None = None,
    ) -> SimMachine:
        """Put an excavator on the site; ``joints_rad`` defaults to a carry pose (bucket curled)."""
        if id in self.machines or id in self.trucks:
            raise SimulationError(f"there is already a machine or truck called '{id}'")
        self._check_pose(pose, self.footprint_margin_m(model), f"excavator '{id}'")
        if tracker_factory is None:
            tracker_factory = PurePursuitTracker
        q0 = carry_pose(model) if joints_rad is None else tuple(float(v) for v in joints_rad)
        _check_joints(model, q0, id)
        lidar = lidar or LidarConfig()
        m = SimMachine(
            self,
            len(self.machines),
            id,
            model,
            pose,
            lidar=lidar,
            tracker_factory=tracker_factory,
            arm=arm or ArmParams(),
            base=base or BaseParams(),
            rtk=rtk or RtkConfig(),
            joints_rad=q0,
        )
        self.machines[id] = m
        m._frame(self.steps // self.steps_per_frame)
        self._scenario.append(
            {
                "kind": "excavator",
                "id": id,
                "model": _model_key(model),
                "lidar": asdict(lidar),
                "arm": _plain(m.arm_params),
                "base": asdict(m.base_params),
                "rtk": asdict(m.sensors.rtk),
            }
        )
        return m

    def add_truck(self, id: str, spec: TruckSpec, pose: Pose2D) -> SimTruck:
        """Put a truck on the site (it stands on the terrain, not spotted)."""
        if id in self.machines or id in self.trucks:
            raise SimulationError(f"there is already a machine or truck called '{id}'")
        self._check_pose(pose, 0.0, f"truck '{id}'")
        truck = SimTruck(
            id, spec, pose, density_t_m3=self.soil.density_t_m3, ground_fn=self._truck_ground
        )
        self.trucks[id] = truck
        self._scenario.append({"kind": "truck", "id": id, "spec": asdict(spec)})
        return truck

    def _truck_ground(self, x: float, y: float) -> float:
        if not self.terrain.contains_xy(x, y):
            raise SimulationError(
                f"truck pose ({x:.2f}, {y:.2f}) is outside the site "
                f"{_bounds(self.terrain)}; use depart() for trucks off site"
            )
        return self.terrain.height_at_xy(x, y)

    def footprint_margin_m(self, model: MachineModel) -> float:
        length, width = model.footprint_m
        return 0.5 * math.hypot(length, width)

    def _check_pose(self, pose: Pose2D, margin: float, what: str) -> None:
        vals = (pose.x, pose.y, pose.heading_rad)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in vals):
            raise SimulationError(f"{what}: pose must be finite, got {pose}")
        if not self.terrain.contains_xy(pose.x, pose.y, margin):
            raise SimulationError(
                f"{what}: pose ({pose.x:.2f}, {pose.y:.2f}) is off the site "
                f"{_bounds(self.terrain)} (needs {margin:.1f} m inside)"
            )

    # -- time -----------------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self.steps * self.physics_dt_s

    def step(self) -> None:
        """One physics step of every machine; sensor frames on the 10 Hz grid."""
        self.steps += 1
        n = self.steps
        for m in self.machines.values():
            m._physics_step(n)
        if n % self.steps_per_frame == 0:
            f = n // self.steps_per_frame
            for m in self.machines.values():
                m._frame(f)

    def advance(self, duration_s: float) -> None:
        """Step for ``duration_s`` (a whole number of physics steps, to 1e-6 of a step)."""
        if not (
            isinstance(duration_s, int | float) and math.isfinite(duration_s) and duration_s >= 0
        ):
            raise SimulationError(
                f"advance: duration must be a non-negative number of seconds, got {duration_s!r}"
            )
        n = duration_s / self.physics_dt_s
        k = round(n)
        if abs(n - k) > 1e-6:
            raise SimulationError(
                f"advance: {duration_s} s is not a whole number of {self.physics_dt_s} s steps"
            )
        step = self.step
        for _ in range(k):
            step()

    def run_until_idle(self, timeout_s: float = 600.0) -> bool:
        """Advance until no machine has a running command (or ``timeout_s``); True if idle."""
        end = self.steps + round(timeout_s / self.physics_dt_s)
        while self.steps < end:
            if not any(m.busy for m in self.machines.values()):
                return True
            self.step()
        return not any(m.busy for m in self.machines.values())

    # -- soil -----------------------------------------------------------------------------------

    def _drop(self, x: float, y: float, volume_m3: float) -> str:
        """A bucket load falls at (x, y): into a truck bed, onto the terrain, or off the site."""
        for truck in self.trucks.values():
            if truck.on_site and truck.bed_contains(x, y):
                truck.deposit(x, y, volume_m3, self.soil.repose_deg)
                return f"truck:{truck.id}"
        if self.terrain.contains_xy(x, y):
            self.terrain.deposit((x, y), volume_m3, self.soil.repose_deg)
            return "terrain"
        self._budget.spill_m3 += volume_m3
        self._budget.spills += 1
        return "spill"

    def soil_budget(self) -> dict[str, float]:
        """Where the soil is (bank m^3). ``terrain_m3`` is measured above ``datum_m``, 1 m below the
        lowest initial cell, so ``initial_m3`` is positive; ``error_m3`` should be rounding only."""
        b = self._budget
        terrain = self.terrain.total_volume_m3(b.datum_m)
        buckets = sum(m.bucket_m3 for m in self.machines.values())
        beds = sum(t.load_m3() for t in self.trucks.values())
        hauled = sum(t.hauled_m3 for t in self.trucks.values())
        total = terrain + buckets + beds + hauled + b.spill_m3
        error = total - b.initial_m3
        return {
            "terrain_m3": terrain,
            "buckets_m3": buckets,
            "beds_m3": beds,
            "hauled_m3": hauled,
            "spill_m3": b.spill_m3,
            "total_m3": total,
            "initial_m3": b.initial_m3,
            "error_m3": error,
            "relative_error": error / b.initial_m3 if b.initial_m3 else error,
            "datum_m": b.datum_m,
        }

    # -- identity, checkpoints, pictures --------------------------------------------------------

    @property
    def initial_heights(self) -> FloatArray:
        """The terrain's heights when the world was made (read-only view)."""
        view = self._initial_terrain.view()
        view.flags.writeable = False
        return view

    def fingerprint(self) -> str:
        """Hash of the scenario: initial terrain, seed, soil, rates, machines and trucks added."""
        h = hashlib.sha256()
        t = self.terrain
        h.update(self._initial_terrain.tobytes())
        h.update(self._initial_ground.tobytes())
        h.update(b"" if t.hard_z is None else t.hard_z.tobytes())
        meta = {
            "origin": t.origin_xy,
            "res": t.resolution_m,
            "shape": t.shape,
            "seed": self.seed,
            "soil": asdict(self.soil),
            "dt": self.physics_dt_s,
            "spf": self.steps_per_frame,
            "entities": self._scenario,
        }
        h.update(json.dumps(meta, sort_keys=True, default=repr).encode())
        return h.hexdigest()[:32]


def carry_pose(model: MachineModel) -> tuple[float, float, float, float]:
    """Bucket curled level, teeth about 1 m above the ground at the near edge of the band."""

    r = model.r_min_m
    for z in (1.0, 1.5, 0.5, 2.0):
        try:
            q = inverse(model, (r, 0.0, z), -math.pi)
            return float(q[0]), float(q[1]), float(q[2]), float(q[3])
        except Exception:
            continue
    raise SimulationError(f"no carry pose for '{model.name}' at r={r:.2f} m")


def _check_joints(model: MachineModel, q: tuple[float, ...], id: str) -> None:
    if len(q) != 4 or not all(math.isfinite(v) for v in q):
        raise SimulationError(f"excavator '{id}': joints_rad must be 4 finite angles, got {q}")
    for name, v in zip(JOINTS, q, strict=True):
        lim = model.joint(name)
        if not lim.contains(v, 1e-6):
            raise SimulationError(
                f"excavator '{id}': {name} {math.degrees(v):.1f} deg is outside "
                f"[{math.degrees(lim.lo_rad):.1f}, "
                f"{math.degrees(lim.hi_rad):.1f}] deg"
            )


def _model_key(model: MachineModel) -> dict[str, Any]:
    return model_to_dict(model)


def _plain(obj: Any) -> dict[str, Any]:
    return asdict(obj)


def _bounds(t: Terrain) -> str:
    b = t.bounds
    return f"x {b[0]:.1f}..{b[2]:.1f}, y {b[1]:.1f}..{b[3]:.1f}"
