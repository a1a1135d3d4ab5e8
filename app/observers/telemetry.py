"""``MavlinkObserver``: ``digsite run --mavlink URL`` (see docs/mavlink.md).

The excavator and, in truck mode, each truck of the shuttle pool (``executive.trucks.POOL``) are
MAVLink systems (``app.mavlink.MavlinkBridge``): telemetry every tick at the bridge's rates in
simulated time, commands polled every tick. A pause, continue or emergency stop from the ground
station goes to the run's ``RunControl`` (``session.control``), which the compiled tree's
``NotPaused`` and ``EStopClear`` guards read on the next tick: a pause holds the work (motions
are cancelled and restart from where the machine is on continue), an emergency stop aborts the
mission. Each accepted command is written to the run's journal as an ``operator`` event.
Commands to a truck are refused (DENIED): the shuttle's trucks follow the excavator.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.mavlink import MavlinkBridge, VehicleMode, VehicleTelemetry, vehicle_ids
from executive.trucks import POOL

log = logging.getLogger("digsite.mavlink")

# the bundled default site's origin (examples/site_default.yaml): used when a run has no site
DEFAULT_ORIGIN = (47.3769, 8.5417, 410.0)


STREAM_STATE_FILE = "mavlink-streams.json"


@dataclass(frozen=True)
class MavlinkOptions:
    url: str
    origin: tuple[float, float, float] = DEFAULT_ORIGIN
    gcs_system_id: int = 255
    signing_key: bytes | None = None

    def open_bridge(
        self, names: list[str], on_command: Any, *, run_dir: str | Path | None = None
    ) -> Any:
        """A ``app.mavlink.MavlinkBridge`` with a MAVLink system per vehicle name; its signed
        streams' last timestamps are kept in ``run_dir`` (refusing replays after a resume)."""
        state = Path(run_dir) / STREAM_STATE_FILE if run_dir is not None else None
        return MavlinkBridge(
            self.url,
            vehicles=vehicle_ids(names),
            site_origin=self.origin,
            gcs_system_id=self.gcs_system_id,
            signing_key=self.signing_key,
            on_command=on_command,
            stream_state=state,
        )


class MavlinkObserver:
    """Telemetry out and ground-station commands in for one ``digsite run`` session."""

    def __init__(self, options: MavlinkOptions) -> None:
        self.options = options
        self.bridge: Any = None
        self._session: Any = None
        self._speed = VelocityEstimator()

    # --- RunObserver -----------------------------------------------------------------------

    def on_start(self, session: Any) -> None:
        self._session = session
        names = [session.context.id, *(POOL if session.shuttle is not None else ())]
        self.bridge = self.options.open_bridge(names, self._command, run_dir=session.out)
        self.on_tick(session, float(session.world.time_s))

    def on_tick(self, session: Any, t_s: float) -> None:
        self.bridge.send(t_s, self._states(session, t_s))
        self.bridge.poll()

    def on_finish(self, session: Any, summary: dict[str, Any]) -> None:
        self.close()

    def close(self) -> None:
        if self.bridge is not None:
            self.bridge.close()
            self.bridge = None

    # --- commands --------------------------------------------------------------------------

    def _command(self, vehicle_id: str, command: Any) -> bool:
        session = self._session
        if vehicle_id != session.context.id:
            log.warning(
                "%s: %s refused: the shuttle's trucks follow the excavator; command %s instead",
                vehicle_id,
                command.value,
                session.context.id,
            )
            return False
        control = session.control
        if control.estop and command.value != "estop":
            log.warning(
                "%s: %s refused: the mission was emergency-stopped", vehicle_id, command.value
            )
            return False
        source = f"mavlink:{self.options.gcs_system_id}"
        control.apply(command.value, source)
        session.journal.event(
            float(session.world.time_s),
            "operator",
            name=command.value,
            status="accepted",
            reason=source,
        )
        return True

    # --- telemetry -------------------------------------------------------------------------

    def _states(self, session: Any, t_s: float) -> dict[str, Any]:
        control = session.control
        mode = (
            VehicleMode.ESTOPPED
            if control.estop
            else VehicleMode.PAUSED
            if control.paused
            else VehicleMode.WORKING
        )
        obs = session.context.observe()
        b = obs.base
        vx, vy = self._speed(session.context.id, t_s, b.x, b.y)
        states = {
            session.context.id: VehicleTelemetry(
                b.x,
                b.y,
                b.z,
                b.yaw_rad,
                vx_m_s=vx,
                vy_m_s=vy,
                mode=mode,
                localisation_ok=obs.localisation_ok,
                lidar_ok=obs.lidar_ok,
            )
        }
        if session.shuttle is not None:
            for truck_id in POOL:
                truck = session.world.trucks[truck_id]
                p = truck.pose
                tvx, tvy = self._speed(truck_id, t_s, p.x, p.y)
                states[truck_id] = VehicleTelemetry(
                    p.x,
                    p.y,
                    truck.ground_z_m,
                    p.heading_rad,
                    vx_m_s=tvx,
                    vy_m_s=tvy,
                    mode=VehicleMode.WORKING if truck.spotted else VehicleMode.IDLE,
                )
        return states


class VelocityEstimator:
    """East and north speed of each vehicle from its last two samples; 0 after a jump (the
    shuttle's trucks are set down at the stand, a resumed run starts anywhere)."""

    def __init__(self, max_speed_m_s: float = 40.0) -> None:
        self.max_speed_m_s = max_speed_m_s
        self._last: dict[str, tuple[float, float, float]] = {}

    def __call__(self, key: str, t_s: float, x_m: float, y_m: float) -> tuple[float, float]:
        last = self._last.get(key)
        self._last[key] = (t_s, x_m, y_m)
        if last is None or not t_s - last[0] > 1e-9:
            return 0.0, 0.0
        dt = t_s - last[0]
        vx, vy = (x_m - last[1]) / dt, (y_m - last[2]) / dt
        return (0.0, 0.0) if math.hypot(vx, vy) > self.max_speed_m_s else (vx, vy)
