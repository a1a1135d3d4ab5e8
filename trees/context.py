"""What the leaves of one excavator's tree share at run time: the machine, the plan, the
operator's commands, the journal and the run's records.

Leaves receive it through ``setup(context=...)`` (py_trees hands ``BehaviourTree.setup``'s
keyword arguments to every node); data that flows *between* leaves goes through their ports on
the namespaced blackboard (``/exc1/dig_params`` ...), as in BehaviorTree.CPP.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from base.plan import Plan, RoutePoint, Subtask
from skills.machine_port import Machine, Observation, TruckBed
from skills.terrain_memory import TerrainMemory


class Command:
    PAUSE = "pause"
    RESUME = "resume"
    ESTOP = "estop"


@dataclass
class RunControl:
    """Operator commands for one machine (MAVLink ground station, ROS, CLI): pause, continue and
    emergency stop. The tree's ``NotPaused`` and ``EStopClear`` guards read it every tick."""

    paused: bool = False
    estop: bool = False
    reason: str = ""
    log: list[tuple[str, str]] = field(default_factory=list)

    def apply(self, command: str, source: str = "operator") -> None:
        self.log.append((command, source))
        if command == Command.ESTOP:
            self.estop, self.reason = True, f"emergency stop from {source}"
        elif command == Command.PAUSE:
            self.paused, self.reason = True, f"paused by {source}"
        elif command == Command.RESUME:
            self.paused = False
        else:
            raise ValueError(f"unknown command {command!r} (valid: pause, resume, estop)")


@dataclass
class CycleRecord:
    """One dig-dump cycle, for the report's per-cycle bucket fill."""

    subtask: str
    start_s: float
    predicted_m3: float = 0.0
    load_m3: float = 0.0
    fill_ratio: float = 0.0
    dig_end_s: float = 0.0
    dump_end_s: float = 0.0
    penetration_scale: float = 1.0


class Cursor:
    """Walks the plan for ``NextRoutePoint`` / ``NextSubtask``, skipping finished sub-tasks.

    A resumed run starts at the route point of the first unfinished sub-task, so no sub-task is
    done twice or skipped; transit route points after it are visited as planned.
    """

    def __init__(self, plan: Plan, done: set[str]) -> None:
        self.plan = plan
        self.done = done
        self._rp = first_pending_route_point(plan, done)
        self._popped: dict[int, list[str]] = {}

    def next_route_point(self) -> int | None:
        if self._rp is None or self._rp >= len(self.plan.route_points):
            return None
        index = self._rp
        self._rp += 1
        return index

    def next_subtask(self, route_point: int) -> str | None:
        queue = self._popped.setdefault(
            route_point,
            [s.id for s in self.plan.route_points[route_point].subtasks if s.id not in self.done],
        )
        return queue.pop(0) if queue else None


def first_pending_route_point(plan: Plan, done: set[str]) -> int | None:
    """Index of the route point holding the first unfinished sub-task (None: all finished)."""
    for rp in plan.route_points:
        if any(s.id not in done for s in rp.subtasks):
            return rp.index
    return None


@dataclass
class RunRecords:
    """Everything the report needs that the world does not keep."""

    cycles: list[CycleRecord] = field(default_factory=list)
    base_travel_m: float = 0.0
    subtask_times: dict[str, tuple[float, float]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def to_state(self) -> dict[str, Any]:
        return {
            "cycles": [asdict(c) for c in self.cycles],
            "base_travel_m": self.base_travel_m,
            "subtask_times": {k: list(v) for k, v in self.subtask_times.items()},
            "notes": list(self.notes),
        }

    @staticmethod
    def from_state(state: dict[str, Any]) -> RunRecords:
        return RunRecords(
            [CycleRecord(**c) for c in state.get("cycles", [])],
            float(state.get("base_travel_m", 0.0)),
            {k: (float(a), float(b)) for k, (a, b) in state.get("subtask_times", {}).items()},
            list(state.get("notes", [])),
        )


class ExcavatorContext:
    """Run-time state of one excavator's tree."""

    def __init__(
        self,
        id: str,
        machine: Machine,
        plan: Plan,
        *,
        now: Callable[[], float],
        control: RunControl | None = None,
        done: set[str] | None = None,
        records: RunRecords | None = None,
        truck_source: Callable[[], TruckBed | None] | None = None,
        on_subtask_started: Callable[[str], None] | None = None,
        on_subtask_done: Callable[[str], None] | None = None,
        on_primitive: Callable[[str, str, str, str | None], None] | None = None,
        backend: str = "hybrid_astar",
        density_t_m3: float = 1.8,
    ) -> None:
        self.id = id
        self.machine = machine
        self.model = machine.model
        self.plan = plan
        self.now = now
        self.control = control or RunControl()
        self.done = set(done or ())
        self.records = records or RunRecords()
        self.truck_source = truck_source
        self.on_subtask_started = on_subtask_started
        self.on_subtask_done = on_subtask_done
        self.on_primitive = on_primitive
        self.backend = backend
        self.density_t_m3 = density_t_m3
        # the plan's kind says whether the bucket must stay inside the zone's walls (a trench),
        # or may swing past its edge (beside a pile's zone is ground at the goal height)
        self.contain_bucket = plan.parameters.get("contain_bucket", 0.0) > 0.0
        self.cursor = Cursor(plan, self.done)
        self.replans: dict[int, int] = {}
        self.current_subtask: str | None = None
        self.cycle: CycleRecord | None = None
        self.started: set[str] = set()
        self._subtasks = {s.id: s for s in plan.subtasks}
        self._obs: tuple[float, Observation] | None = None
        # points around earlier dump targets, seen as the bucket opened (trees.behaviours.Dump)
        self.dump_views: dict[Any, Any] = {}
        # the zone's terrain from LiDAR and the bucket's swept path (skills.terrain_memory)
        self.memory = TerrainMemory(plan.task.zone_polygon_map)
        self._integrated_at: float | None = None

    # -- plan -------------------------------------------------------------------------------
    def subtask(self, subtask_id: str) -> Subtask:
        try:
            return self._subtasks[subtask_id]
        except KeyError:
            raise KeyError(
                f"no sub-task '{subtask_id}' in the plan (valid: "
                f"{', '.join(list(self._subtasks)[:8])}...)"
            ) from None

    def route_point(self, index: int) -> RoutePoint:
        if not 0 <= index < len(self.plan.route_points):
            raise IndexError(
                f"route point {index} is not in the plan (0..{len(self.plan.route_points) - 1})"
            )
        return self.plan.route_points[index]

    # -- machine ----------------------------------------------------------------------------
    def observe(self) -> Observation:
        """The machine's observation, taken once per tick (clock time) and shared by the leaves."""
        t = self.now()
        if self._obs is None or self._obs[0] != t:
            self._obs = (t, self.machine.observe())
        return self._obs[1]

    def zone_points(self) -> Any:
        """The task zone as the machine knows it: the latest scan fused into the terrain memory
        (which also holds what the bucket carved where the LiDAR cannot see). None before any
        scan."""
        obs = self.observe()
        if obs.cloud is not None and self._integrated_at != obs.cloud.stamp_s:
            self.memory.integrate(obs.cloud.points_map, origin_xy=self.lidar_xy(obs))
            self._integrated_at = obs.cloud.stamp_s
        pts = self.memory.points()
        return pts if len(pts) else None

    def lidar_xy(self, obs: Observation) -> tuple[float, float]:
        """Where the cab's LiDAR is (map x, y): its mount turned by the swing and the base yaw."""
        mx, my, _ = self.model.lidar_mount_m
        yaw = obs.base.yaw_rad + obs.joints.position_rad[0]
        c, s = math.cos(yaw), math.sin(yaw)
        return (obs.base.x + c * mx - s * my, obs.base.y + s * mx + c * my)

    def truck(self) -> TruckBed | None:
        return self.truck_source() if self.truck_source is not None else None

    # -- bookkeeping ------------------------------------------------------------------------
    def subtask_started(self, subtask_id: str) -> None:
        if subtask_id in self.started:
            return
        self.started.add(subtask_id)
        self.current_subtask = subtask_id
        self.records.subtask_times[subtask_id] = (self.now(), float("nan"))
        if self.on_subtask_started:
            self.on_subtask_started(subtask_id)

    def subtask_finished(self, subtask_id: str) -> None:
        start = self.records.subtask_times.get(subtask_id, (self.now(), 0.0))[0]
        self.records.subtask_times[subtask_id] = (start, self.now())
        self.done.add(subtask_id)
        if self.on_subtask_done:
            self.on_subtask_done(subtask_id)

    def primitive(self, name: str, subtask: str, status: str, reason: str | None = None) -> None:
        if self.on_primitive:
            self.on_primitive(name, subtask, status, reason)
