"""``RecordingObserver``: ``digsite run --record FILE.mcap`` (see docs/recording.md).

A run recorded on the topics a ROS 2 deployment uses (``app.ros.topics``), in simulation
time: at the start the tree XML, the plan markers and a terrain snapshot; every 10 Hz tick the
joint states, base pose, bucket load and tree status; a LiDAR scan once a second (the scan is
ray-cast lazily, so reading it only on recorded ticks keeps recording cheap); each trajectory
and base path when the tree starts it and ``cmd_vel`` as the simulator's tracker gives it; the
trucks' poses once a second and their beds when they change; a terrain snapshot every minute
and at the end, and the run's summary as KPIs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.observers.taps import tap_commands, tap_tracker, tree_root
from app.recording import Recorder
from app.ros.conversions import tree_status
from skills.machine_port import BasePath, Handle, JointTrajectory, TruckBed


@dataclass(frozen=True)
class RecordingRates:
    """Recorded periods in simulated seconds (0: every tick / every scan)."""

    cloud_period_s: float = 1.0
    truck_period_s: float = 1.0
    terrain_period_s: float = 60.0


class RecordingObserver:
    """Record a ``digsite run`` session to ``path`` (an ``.mcap`` file)."""

    def __init__(self, path: str | Path, *, rates: RecordingRates | None = None) -> None:
        self.path = Path(path)
        self.rates = rates or RecordingRates()
        self.rec: Any = None
        self._root: Any = None
        self._paths: list[tuple[BasePath, Handle]] = []
        self._beds: dict[str, tuple[str, float] | None] = {}
        self._next_truck_s = 0.0
        self._next_terrain_s = 0.0

    # --- RunObserver -----------------------------------------------------------------------

    def on_start(self, session: Any) -> None:
        self.rec = Recorder(self.path, cloud_period_s=self.rates.cloud_period_s)
        machine_id = session.context.id
        t = float(session.world.time_s)
        self.rec.metadata(
            "digsite",
            {
                "command": "run",
                "task": session.cfg.task_path,
                "task_name": session.task.name,
                "machine": session.model.name,
                "seed": session.cfg.seed,
                "excavators": machine_id,
                "trucks": ",".join(sorted(session.world.trucks)),
            },
        )
        xml_path = session.out / "tree.xml"
        if xml_path.exists():
            self.rec.tree_xml(t, machine_id, xml_path.read_text(encoding="utf-8"))
        self.rec.markers(t, machine_id, session.plan)
        self._root = tree_root(session)
        tap = tap_commands(session.context)
        tap.on_trajectory.append(self._trajectory(machine_id))
        tap.on_path.append(self._path(machine_id))
        tap_tracker(session.machine, lambda ts, v, w: self.rec.cmd_vel(ts, machine_id, v, w))
        self._next_truck_s = self._next_terrain_s = t
        self._site(session, t)

    def on_tick(self, session: Any, t_s: float) -> None:
        machine_id = session.context.id
        self.rec.observation(machine_id, session.context.observe())
        if self._root is not None:
            self.rec.tree_status(t_s, machine_id, tree_status(self._root, t_s))
        self._path_ends(machine_id, t_s)
        self._site(session, t_s)

    def on_finish(self, session: Any, summary: dict[str, Any]) -> None:
        t = float(session.world.time_s)
        self._terrain(session, t)
        self.rec.kpis(t, summary)
        self.close()

    def close(self) -> None:
        """Finish the file (also after a crash: what was written stays readable)."""
        if self.rec is not None:
            self.rec.close()

    # --- pieces ----------------------------------------------------------------------------

    def _trajectory(self, machine_id: str) -> Any:
        def record(t_s: float, trajectory: JointTrajectory) -> None:
            self.rec.joint_trajectory(t_s, machine_id, trajectory)

        return record

    def _path(self, machine_id: str) -> Any:
        def record(t_s: float, path: BasePath, handle: Handle) -> None:
            self.rec.path(t_s, machine_id, path)
            self._paths.append((path, handle))

        return record

    def _path_ends(self, machine_id: str, t_s: float) -> None:
        """An empty ``plan/path`` once the running path ended (as ``RosMachine`` publishes)."""
        if self._paths and all(h.status.done for _, h in self._paths):
            self._paths.clear()
            self.rec.path(t_s, machine_id, None)

    def _site(self, session: Any, t_s: float) -> None:
        if t_s + 1e-9 >= self._next_terrain_s:
            self._next_terrain_s = t_s + self.rates.terrain_period_s
            self._terrain(session, t_s)
        if t_s + 1e-9 >= self._next_truck_s:
            self._next_truck_s = t_s + self.rates.truck_period_s
            for truck_id, truck in sorted(session.world.trucks.items()):
                if truck.on_site:
                    self.rec.truck_pose(t_s, truck_id, truck.pose, truck.ground_z_m)
        if session.shuttle is not None:
            self._bed(session.context.id, t_s, session.shuttle.bed())

    def _bed(self, machine_id: str, t_s: float, bed: TruckBed | None) -> None:
        last = self._beds.get(machine_id)
        now = None if bed is None else (bed.truck_id, round(bed.payload_t, 3))
        if now == last:
            return
        self._beds[machine_id] = now
        if bed is not None:
            self.rec.truck_bed(t_s, machine_id, bed)
        elif last is not None:
            self.rec.truck_bed_gone(t_s, machine_id, last[0])

    def _terrain(self, session: Any, t_s: float) -> None:
        terrain = session.world.terrain
        self.rec.terrain_snapshot(t_s, terrain.heights, terrain.origin_xy, terrain.resolution_m)
