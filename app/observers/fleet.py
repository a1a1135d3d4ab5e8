"""``digsite fleet simulate --record / --mavlink``: a fleet shift watched from outside.

``simulate_observed`` runs the same shift as ``fleet.simulate.simulate`` (the same loaders,
travel model, coordinator, invariants, KPIs and report, so the same schedule to the bit) but
ticks the coordinator at a fixed step and calls observers after each tick:

- ``FleetRecording`` writes truck poses (``/site/trucks/<id>/pose``, 1 Hz), the excavators'
  poses, every truck bed an excavator is loading (``/<exc>/truck/bed``, on each change), the
  coordinator's events (``/site/events``, JSON) and the KPIs at the end;
- ``FleetTelemetry`` makes every excavator and truck a MAVLink system (positions from
  ``Coordinator.truck_poses()``, the site origin from the site file) and obeys the ground
  station. In the schedule fidelity there are no trees: a pause holds that excavator's bucket
  passes (the pass under way lands later by the time it was held; trucks keep arriving and
  queue), continue releases them, an emergency stop holds them for the rest of the shift.
  Commands to trucks are refused (DENIED): the coordinator drives them.

``--real-time-factor X`` paces the shift to X simulated seconds per wall second, so a ground
station can watch it live.
"""

from __future__ import annotations

import logging
import math
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

from app.mavlink import VehicleMode, VehicleTelemetry
from app.observers.options import check_mcap, close_all, mavlink_options
from app.observers.telemetry import VelocityEstimator
from app.recording import Recorder
from app.ros.conversions import json_msg
from base.errors import DigsiteError
from fleet.coordinator import Coordinator
from fleet.invariants import check_schedule
from fleet.kpis import compute_kpis
from fleet.loading import Loader, PassEvent, PayloadLimits
from fleet.report import write_report
from fleet.schedule import TruckPhase
from fleet.simulate import RunResult, make_travel, planned_figures, schedule_loaders
from skills.machine_port import BasePose, TruckBed

log = logging.getLogger("digsite.mavlink")


class FleetObserver(Protocol):
    def on_start(self, run: FleetRun) -> None: ...

    def on_tick(self, run: FleetRun, t_s: float) -> None: ...

    def on_finish(self, run: FleetRun, result: Any) -> None: ...


class PausableLoader:
    """A ``Loader`` an operator can pause: while paused (or after an emergency stop) no pass
    lands, and the pass under way lands later by the time it was held."""

    def __init__(self, inner: Loader) -> None:
        self.inner = inner
        self.paused_at_s: float | None = None
        self.stopped = False
        self._delay_s = 0.0  # held time to add to the pending pass
        self._since_s = 0.0  # when the pending pass was scheduled

    @property
    def excavator_id(self) -> str:
        return self.inner.excavator_id

    @property
    def paused(self) -> bool:
        return self.paused_at_s is not None

    # --- operator ---------------------------------------------------------------------------

    def pause(self, t_s: float) -> None:
        if self.paused_at_s is None:
            self.paused_at_s = t_s

    def resume(self, t_s: float) -> None:
        if self.paused_at_s is not None and not self.stopped:
            self._delay_s += max(0.0, t_s - max(self.paused_at_s, self._since_s))
            self.paused_at_s = None

    def estop(self, t_s: float) -> None:
        self.pause(t_s)
        self.stopped = True

    # --- the Loader port --------------------------------------------------------------------

    def _new_pending(self, t_s: float) -> None:
        self._delay_s, self._since_s = 0.0, t_s

    def truck_spotted(self, bed: TruckBed, limits: PayloadLimits, t_s: float) -> None:
        self._new_pending(t_s)
        self.inner.truck_spotted(bed, limits, t_s)

    def bed_changed(self, bed: TruckBed, t_s: float) -> None:
        self._new_pending(t_s)
        self.inner.bed_changed(bed, t_s)

    def truck_released(self, truck_id: str, t_s: float) -> None:
        self.inner.truck_released(truck_id, t_s)

    def breakdown(self, t_s: float) -> None:
        self.inner.breakdown(t_s)

    def repaired(self, t_s: float) -> None:
        self.inner.repaired(t_s)

    def advance(self, t_s: float) -> list[PassEvent]:
        if self.paused:
            return []
        d, out = self._delay_s, []
        # ask the inner loader at its own event time: (t + d) - d can round below t, and a
        # pass the coordinator was told is due would then never come
        for _ in range(1000):
            due = self.inner.next_event_s()
            if due + d > t_s:
                break
            landed = self.inner.advance(due)
            if not landed:
                break
            out += [replace(p, t_s=p.t_s + d, cycle_s=p.cycle_s + d) for p in landed]
        return out

    def next_event_s(self) -> float:
        return math.inf if self.paused else self.inner.next_event_s() + self._delay_s


class FleetRun:
    """One shift under observation: the site, its coordinator and the pausable loaders."""

    def __init__(
        self,
        site: Any,
        coordinator: Any,
        loaders: dict[str, PausableLoader],
        out_dir: Path | None = None,
    ) -> None:
        self.site = site
        self.out_dir = out_dir  # where state kept with the run goes (MAVLink streams), if any
        self.coordinator = coordinator
        self.loaders = loaders
        self.spotted_hooks: list[Callable[[str, TruckBed | None], None]] = []
        self.operator_log: list[dict[str, Any]] = []  # accepted ground-station commands

    @property
    def now_s(self) -> float:
        return float(self.coordinator.now_s)

    def on_spotted(self, excavator_id: str, bed: TruckBed | None) -> None:
        for hook in self.spotted_hooks:
            hook(excavator_id, bed)


def simulate_observed(
    site: Any,
    observers: Sequence[FleetObserver],
    *,
    mode: str = "schedule",
    out_dir: str | Path | None = None,
    tick_s: float = 1.0,
    real_time_factor: float | None = None,
) -> Any:
    """``fleet.simulate.simulate`` with ``observers`` called every ``tick_s`` of the shift."""

    if mode != "schedule":
        raise DigsiteError(
            f"--record and --mavlink work with --mode schedule (got --mode {mode}); "
            "recording and telemetry of the full fidelity (trees on the simulator) are not "
            "built yet"
        )
    out = Path(out_dir) if out_dir is not None else None
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="digsite-fleet-") as tmp:
        run_dir = out if out is not None else Path(tmp)
        run_dir.mkdir(parents=True, exist_ok=True)
        loaders = {k: PausableLoader(v) for k, v in schedule_loaders(site).items()}
        travel = make_travel(site, run_dir)
        coord = Coordinator(
            site,
            loaders=loaders,
            travel=travel,
            mode=mode,
            dispatch_cycle_s=getattr(travel, "step_length_s", 0.0),
        )
        run = FleetRun(site, coord, loaders, out)
        coord.on_spotted = run.on_spotted
        try:
            coord.start(0.0)
            for obs in observers:
                obs.on_start(run)
            coord.run(
                site.shift_s, tick_s=tick_s, on_tick=_ticker(run, observers, real_time_factor)
            )
        except BaseException:
            close_all(list(observers))  # a recording cut short stays readable
            raise
        finally:
            travel.close()
        schedule = coord.finish(site.shift_s)
    result = fleet_result(site, schedule, time.perf_counter() - t0, out, run.operator_log)
    for obs in observers:
        obs.on_finish(run, result)
    return result


def _ticker(
    run: FleetRun, observers: Sequence[FleetObserver], real_time_factor: float | None
) -> Callable[[float], None]:
    wall0 = time.monotonic()

    def tick(t_s: float) -> None:
        for obs in observers:
            obs.on_tick(run, t_s)
        if real_time_factor:
            delay = wall0 + t_s / real_time_factor - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    return tick


def fleet_result(
    site: Any, schedule: Any, wall_s: float, out: Path | None, operator_log: list[dict[str, Any]]
) -> Any:
    """Invariants, KPIs and the report, as ``fleet.simulate.simulate`` makes them, with the
    ground station's accepted commands (``operator_commands``) when there were any."""

    violations = tuple(check_schedule(schedule, site))
    kpis = compute_kpis(schedule, site, planned=planned_figures(site))
    kpis["invariants"] = "ok" if not violations else f"{len(violations)} violated"
    if operator_log:
        kpis["operator_commands"] = list(operator_log)
    result = RunResult(schedule, kpis, violations, wall_s, out)
    if out is not None:
        result = write_report(result, site, out)
    return result


# --- recording -----------------------------------------------------------------------------


class FleetRecording:
    """Record a fleet shift to an ``.mcap`` file (see the module docstring)."""

    def __init__(self, path: str | Path, *, truck_period_s: float = 1.0) -> None:
        self.path = Path(path)
        self.truck_period_s = truck_period_s
        self.rec: Any = None
        self._next_s = 0.0
        self._last_bed: dict[str, str] = {}

    def on_start(self, run: FleetRun) -> None:
        self.rec = Recorder(self.path)
        site = run.site
        self.rec.metadata(
            "digsite",
            {
                "command": "fleet simulate",
                "site": site.source_file,
                "site_name": site.name,
                "seed": site.seed,
                "policy": run.coordinator.policy_name,
                "excavators": ",".join(e.id for e in site.excavators),
                "trucks": ",".join(t.id for t in site.trucks),
            },
        )
        for e in site.excavators:
            self._excavator_pose(run.now_s, e)
        run.spotted_hooks.append(self._bed(run))
        self.on_tick(run, run.now_s)

    def _excavator_pose(self, t_s: float, e: Any) -> None:
        p = e.pose
        self.rec.pose(t_s, e.id, BasePose(p.x, p.y, 0.0, 0.0, 0.0, p.heading_rad, t_s))

    def _bed(self, run: FleetRun) -> Callable[[str, TruckBed | None], None]:
        def record(excavator_id: str, bed: TruckBed | None) -> None:
            t = run.now_s
            if bed is not None:
                self._last_bed[excavator_id] = bed.truck_id
                self.rec.truck_bed(t, excavator_id, bed)
            elif excavator_id in self._last_bed:
                self.rec.truck_bed_gone(t, excavator_id, self._last_bed.pop(excavator_id))

        return record

    def on_tick(self, run: FleetRun, t_s: float) -> None:
        if t_s + 1e-9 < self._next_s:
            return
        self._next_s = t_s + self.truck_period_s
        for truck_id, (pose, _phase) in run.coordinator.truck_poses(t_s).items():
            self.rec.truck_pose(t_s, truck_id, pose)

    def on_finish(self, run: FleetRun, result: Any) -> None:
        for ev in result.schedule.events:
            self.rec.write(
                "/site/events",
                "std_msgs/msg/String",
                ev.t_s,
                json_msg(
                    {"t": ev.t_s, "kind": ev.kind, "subject": ev.subject, "detail": ev.detail}
                ),
            )
        self.rec.kpis(float(result.schedule.shift_s), result.kpis)
        self.close()

    def close(self) -> None:
        if self.rec is not None:
            self.rec.close()


# --- MAVLink -------------------------------------------------------------------------------


class FleetTelemetry:
    """Every excavator and truck of the site as a MAVLink system (see the module docstring)."""

    def __init__(self, options: Any) -> None:
        self.options = options
        self.bridge: Any = None
        self._run: FleetRun | None = None
        self._speed = VelocityEstimator()

    def on_start(self, run: FleetRun) -> None:
        self._run = run
        names = [e.id for e in run.site.excavators] + [t.id for t in run.site.trucks]
        self.bridge = self.options.open_bridge(names, self._command, run_dir=run.out_dir)
        self.on_tick(run, run.now_s)

    def on_tick(self, run: FleetRun, t_s: float) -> None:
        self.bridge.send(t_s, self._states(run, t_s))
        self.bridge.poll()

    def on_finish(self, run: FleetRun, result: Any) -> None:
        self.close()

    def close(self) -> None:
        if self.bridge is not None:
            self.bridge.close()
            self.bridge = None

    def _command(self, vehicle_id: str, command: Any) -> bool:
        assert self._run is not None
        loader = self._run.loaders.get(vehicle_id)
        if loader is None:
            log.warning(
                "%s: %s refused: %s",
                vehicle_id,
                command.value,
                "trucks follow the coordinator in the schedule fidelity"
                if vehicle_id not in {e.id for e in self._run.site.excavators}
                else "this excavator loads no trucks",
            )
            return False
        if loader.stopped:
            log.warning("%s: %s refused: emergency-stopped", vehicle_id, command.value)
            return False
        getattr(loader, command.value)(self._run.now_s)
        self._run.operator_log.append(
            {"t_s": self._run.now_s, "vehicle": vehicle_id, "command": command.value}
        )
        return True

    def _states(self, run: FleetRun, t_s: float) -> dict[str, Any]:
        states: dict[str, Any] = {}
        coord = run.coordinator
        for e in run.site.excavators:
            loader = run.loaders.get(e.id)
            lr = coord.loaders.get(e.id)
            mode = (
                VehicleMode.ESTOPPED
                if loader is not None and loader.stopped
                else VehicleMode.PAUSED
                if loader is not None and loader.paused
                else VehicleMode.WORKING
                if lr is not None and lr.available and not lr.finished
                else VehicleMode.IDLE
            )
            states[e.id] = VehicleTelemetry(e.pose.x, e.pose.y, 0.0, e.pose.heading_rad, mode=mode)
        idle = (TruckPhase.PARKED, TruckPhase.WAITING)
        for truck_id, (pose, phase) in coord.truck_poses(t_s).items():
            vx, vy = self._speed(truck_id, t_s, pose.x, pose.y)
            states[truck_id] = VehicleTelemetry(
                pose.x,
                pose.y,
                0.0,
                pose.heading_rad,
                vx_m_s=vx,
                vy_m_s=vy,
                mode=VehicleMode.IDLE if phase in idle else VehicleMode.WORKING,
            )
        return states


def fleet_observers(args: Any, site: Any) -> list[FleetObserver]:
    """The observers ``digsite fleet simulate`` runs with (none without --record/--mavlink)."""

    observers: list[FleetObserver] = []
    if getattr(args, "record", None):
        check_mcap(args.record)
        observers.append(FleetRecording(args.record))
    o = site.origin
    options = mavlink_options(args, (o.latitude_deg, o.longitude_deg, o.altitude_m))
    if options is not None:
        observers.append(FleetTelemetry(options))
    return observers
