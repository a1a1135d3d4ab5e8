"""MAVLink telemetry and ground-station commands for a site's vehicles (pymavlink, lazily).

Every excavator and truck is a MAVLink system with its own system id, on its own connection
(``mavutil.mavlink_connection(url, source_system=id)``), so a ground station such as
QGroundControl tells them apart by system id on one UDP stream, as it does real vehicles.

Out, from ``send(t, states)``: HEARTBEAT (``MAV_TYPE_GROUND_ROVER``) and SYS_STATUS at 1 Hz and
GLOBAL_POSITION_INT at 5 Hz, rates in the clock of ``t`` (simulation time in ``fleet simulate``).
Positions go from the site's local ENU frame (x east, y north, z up, metres) to WGS84 through
the configured site origin, exactly (ENU -> ECEF -> geodetic), not by a flat-earth scale.

In, from ``poll()``: COMMAND_LONG / COMMAND_INT addressed to a vehicle (or broadcast, target 0):

- ``MAV_CMD_DO_PAUSE_CONTINUE``: param1 0 pauses, 1 continues;
- emergency stop: ``MAV_CMD_COMPONENT_ARM_DISARM`` with param1 0 and the force magic
  param2 = 21196, which is what QGroundControl's emergency-stop action sends.

Each is handed to ``on_command(vehicle_id, Command)`` (the fleet pauses, resumes or e-stops that
vehicle's tree through its e-stop guard) and answered with COMMAND_ACK: ACCEPTED, DENIED (refused,
or ``on_command`` returned False), or UNSUPPORTED (another command). Only ``gcs_system_id`` is
obeyed; with a ``signing_key`` only MAVLink 2 messages signed with it are, and all telemetry is
signed. Refused commands are logged (logger ``digsite.mavlink``) and counted in ``refused``.

Signed messages are checked by ``SignedStreams`` instead of pymavlink's ``check_signature``,
which records a stream's timestamp before it checks the signature (so one forged packet with a
huge timestamp would lock the genuine station out): the signature is verified first and nothing
changes for a packet that fails it; a timestamp must be newer than the last one accepted on its
stream (link, system, component), at most a minute ahead of the clock, and a new stream's no
older than the bridge's start. The last accepted timestamps are kept on disk with the run
(``stream_state``), so a packet replayed into a new process is refused too. Denied packets are
answered and logged at most ``DENIALS_PER_S`` times a second per vehicle; a UDP link binds to the
local address that reaches the configured endpoint, never to every interface.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import socket
import struct
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from types import TracebackType
from typing import Any

from base.errors import InputError, LinkError, require

log = logging.getLogger("digsite.mavlink")

# WGS84
_A = 6378137.0
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)

FORCE_DISARM_MAGIC = 21196
COMPONENT_ID = 1  # MAV_COMP_ID_AUTOPILOT1: the vehicle's own controller
MAV_TYPE_GROUND_ROVER = 10
MAV_AUTOPILOT_GENERIC = 0
MAV_CMD_DO_PAUSE_CONTINUE = 193
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED = 0, 2, 3
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_AUTO_ENABLED = 1, 4
MAV_MODE_FLAG_SAFETY_ARMED = 128
SENSOR_GPS, SENSOR_LASER_POSITION, SENSOR_MOTOR_OUTPUTS = 32, 256, 32768
MAVLINK_IFLAG_SIGNED = 1
MSG_COMMAND_INT, MSG_COMMAND_LONG = 75, 76

SIGNING_EPOCH_S = 1420070400  # MAVLink 2 signing timestamps: 10 us units since 2015-01-01
TICKS_PER_S = 100_000
FUTURE_LIMIT_S = 60.0  # a signed timestamp further ahead of the clock is refused
NEW_STREAM_SLACK_S = 5.0  # a new stream may start this long before the bridge opened
DENIALS_PER_S = 5.0  # answered and logged denials per vehicle (the rest are only counted)
MAX_MESSAGES_PER_POLL = 2000  # a flood cannot keep ``poll`` from returning


class Command(str, Enum):
    PAUSE = "pause"
    RESUME = "resume"
    ESTOP = "estop"


class VehicleMode(str, Enum):
    """What a vehicle is doing; HEARTBEAT's ``custom_mode`` carries ``code``."""

    WORKING = "working"
    IDLE = "idle"
    PAUSED = "paused"
    ESTOPPED = "estopped"

    @property
    def code(self) -> int:
        return list(VehicleMode).index(self)


_MAV_STATE = {
    VehicleMode.WORKING: 4,
    VehicleMode.IDLE: 3,
    VehicleMode.PAUSED: 3,
    VehicleMode.ESTOPPED: 6,
}  # MAV_STATE_ACTIVE, STANDBY, STANDBY, EMERGENCY


@dataclass(frozen=True)
class VehicleTelemetry:
    """One vehicle's state in the site frame (ENU: x east, y north, z up; heading from x, CCW)."""

    x_m: float
    y_m: float
    z_m: float
    heading_rad: float
    vx_m_s: float = 0.0  # east
    vy_m_s: float = 0.0  # north
    vz_m_s: float = 0.0  # up
    mode: VehicleMode = VehicleMode.WORKING
    localisation_ok: bool = True
    lidar_ok: bool = True


@dataclass(frozen=True)
class CommandEvent:
    vehicle_id: str
    command: Command
    accepted: bool


# --- geodesy -----------------------------------------------------------------------------------


def _ecef(lat_deg: float, lon_deg: float, h_m: float) -> tuple[float, float, float]:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = _A / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
    return (
        (n + h_m) * math.cos(lat) * math.cos(lon),
        (n + h_m) * math.cos(lat) * math.sin(lon),
        (n * (1.0 - _E2) + h_m) * math.sin(lat),
    )


def _geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - _E2))
    h = 0.0
    for _ in range(6):  # converges to well under a millimetre near the surface
        n = _A / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1.0 - _E2 * n / (n + h)))
    return math.degrees(lat), math.degrees(lon), h


def enu_to_geodetic(
    east_m: float, north_m: float, up_m: float, origin: tuple[float, float, float]
) -> tuple[float, float, float]:
    """(lat deg, lon deg, height m) of a point given in the ENU frame at ``origin``."""
    lat0, lon0 = math.radians(origin[0]), math.radians(origin[1])
    x0, y0, z0 = _ecef(*origin)
    sl, cl, sp, cp = math.sin(lon0), math.cos(lon0), math.sin(lat0), math.cos(lat0)
    dx = -sl * east_m - sp * cl * north_m + cp * cl * up_m
    dy = cl * east_m - sp * sl * north_m + cp * sl * up_m
    dz = cp * north_m + sp * up_m
    return _geodetic(x0 + dx, y0 + dy, z0 + dz)


def geodetic_to_enu(
    lat_deg: float, lon_deg: float, h_m: float, origin: tuple[float, float, float]
) -> tuple[float, float, float]:
    """The inverse of ``enu_to_geodetic``."""
    lat0, lon0 = math.radians(origin[0]), math.radians(origin[1])
    x0, y0, z0 = _ecef(*origin)
    x, y, z = _ecef(lat_deg, lon_deg, h_m)
    dx, dy, dz = x - x0, y - y0, z - z0
    sl, cl, sp, cp = math.sin(lon0), math.cos(lon0), math.sin(lat0), math.cos(lat0)
    return (
        -sl * dx + cl * dy,
        -sp * cl * dx - sp * sl * dy + cp * dz,
        cp * cl * dx + cp * sl * dy + sp * dz,
    )


def compass_cdeg(heading_rad: float) -> int:
    """ENU heading (from east, counter-clockwise) as a compass heading in centidegrees."""
    return round((90.0 - math.degrees(heading_rad)) * 100.0) % 36000


def global_position_fields(
    t_s: float, state: VehicleTelemetry, origin: tuple[float, float, float]
) -> dict[str, int]:
    """GLOBAL_POSITION_INT fields: degE7, mm, cm/s (NED velocities), cdeg."""
    lat, lon, h = enu_to_geodetic(state.x_m, state.y_m, state.z_m, origin)
    return {
        "time_boot_ms": int(t_s * 1000.0) & 0xFFFFFFFF,
        "lat": round(lat * 1e7),
        "lon": round(lon * 1e7),
        "alt": round(h * 1000.0),
        "relative_alt": round(state.z_m * 1000.0),
        "vx": round(state.vy_m_s * 100.0),
        "vy": round(state.vx_m_s * 100.0),
        "vz": round(-state.vz_m_s * 100.0),
        "hdg": compass_cdeg(state.heading_rad),
    }


# --- the bridge --------------------------------------------------------------------------------


def _mavutil() -> Any:
    """pymavlink's mavutil speaking MAVLink 2 (signing needs it) with the common dialect."""
    os.environ["MAVLINK20"] = "1"
    mavutil: Any = require("pymavlink.mavutil", "mavlink")
    if mavutil.current_dialect != "common" or mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
        mavutil.set_dialect("common")
    return mavutil


def check_url(url: str) -> str:
    """A MAVLink URL the bridge can open (``udpout:HOST:PORT`` or ``tcp:HOST:PORT``)."""
    host, _, port = url.partition(":")[2].rpartition(":")
    if not url.startswith(("udpout:", "tcp:")) or not host or not port.isdigit():
        raise InputError(
            f"MAVLink URL {url!r} is not supported",
            field="--mavlink",
            valid="udpout:HOST:PORT (e.g. udpout:127.0.0.1:14550) or tcp:HOST:PORT",
        )
    return url


def _check_config(
    url: str, vehicles: Mapping[str, int], gcs_system_id: int, signing_key: bytes | None
) -> None:
    check_url(url)
    ids = list(vehicles.values())
    bad = [f"{v}={i}" for v, i in vehicles.items() if not 1 <= int(i) <= 255]
    if bad or len(set(ids)) != len(ids) or gcs_system_id in ids:
        raise InputError(
            f"MAVLink system ids must be distinct, 1-255 and not the ground "
            f"station's ({gcs_system_id}): {dict(vehicles)}",
            field="vehicles",
        )
    if signing_key is not None and len(signing_key) != 32:
        raise InputError(
            f"a MAVLink 2 signing key has 32 bytes, got {len(signing_key)}",
            field="signing_key",
            valid="32 bytes (e.g. sha256 of a passphrase)",
        )


def signing_now() -> int:
    """The clock as a MAVLink 2 signing timestamp."""
    return int((max(time.time(), SIGNING_EPOCH_S) - SIGNING_EPOCH_S) * TICKS_PER_S)


class SignedStreams:
    """Accepts signed MAVLink 2 packets: signature first, then the stream's timestamp.

    ``checker(vehicle)`` returns a function with the signature of pymavlink's
    ``MAVLink.check_signature`` for that vehicle's link; ``last`` maps (vehicle, link id,
    system, component) to the newest accepted timestamp (every vehicle's link hears the same
    broadcast) and is saved to ``state_path`` (JSON, written atomically).
    """

    def __init__(
        self,
        key: bytes,
        state_path: str | Path | None = None,
        clock: Callable[[], int] = signing_now,
    ) -> None:
        self.key = key
        self.state_path = Path(state_path) if state_path is not None else None
        self.clock = clock
        self.opened = clock()
        self.last: dict[tuple[str, int, int, int], int] = self._load()
        self.refusal: str | None = None  # why the last packet was refused
        self._saved_at = 0.0

    def _load(self) -> dict[tuple[str, int, int, int], int]:
        path = self.state_path
        if path is None or not path.exists():
            return {}
        try:
            rows = json.loads(path.read_text(encoding="utf-8"))["streams"]
            return {(str(r[0]), int(r[1]), int(r[2]), int(r[3])): int(r[4]) for r in rows}
        except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
            raise LinkError(
                f"{path}: MAVLink stream state is unreadable ({exc}); it guards against "
                "replayed commands: restore it or remove it knowingly"
            ) from None

    def save(self) -> None:
        if self.state_path is None:
            return
        rows = [[*k, v] for k, v in sorted(self.last.items())]
        tmp = self.state_path.with_name(f".{self.state_path.name}.tmp{os.getpid()}")
        tmp.write_text(json.dumps({"streams": rows}), encoding="utf-8")
        os.replace(tmp, self.state_path)
        self._saved_at = time.monotonic()

    def checker(self, vehicle_id: str) -> Callable[[bytearray, int, int], bool]:
        return lambda msgbuf, sys_id, comp_id: self.check(vehicle_id, msgbuf, sys_id, comp_id)

    def check(
        self, vehicle_id: str, msgbuf: bytearray, src_system: int, src_component: int
    ) -> bool:
        self.refusal = None
        if len(msgbuf) < 13 + 12:
            self.refusal = "bad signature (short packet)"
            return False
        digest = hashlib.sha256(self.key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):  # nothing below runs for a forged packet
            self.refusal = "bad signature"
            return False
        link_id = msgbuf[-13]
        lo, hi = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        stamp = lo + (hi << 32)
        now = self.clock()
        stream = (vehicle_id, int(link_id), int(src_system), int(src_component))
        if stamp > now + FUTURE_LIMIT_S * TICKS_PER_S:
            self.refusal = f"timestamp {(stamp - now) / TICKS_PER_S:.0f} s ahead of the clock"
            return False
        last = self.last.get(stream)
        if last is not None and stamp <= last:
            self.refusal = "replayed (timestamp not newer than the stream's last)"
            return False
        if last is None and stamp < self.opened - NEW_STREAM_SLACK_S * TICKS_PER_S:
            self.refusal = "replayed (a new stream's timestamp older than this link)"
            return False
        self.last[stream] = stamp
        msg_id = int(msgbuf[7]) | (int(msgbuf[8]) << 8) | (int(msgbuf[9]) << 16)
        if msg_id in (MSG_COMMAND_INT, MSG_COMMAND_LONG) or time.monotonic() - self._saved_at > 1:
            self.save()  # a command's timestamp is on disk before the command is obeyed
        return True


def bind_local(conn: Any, url: str) -> None:
    """Bind a ``udpout`` link's socket to the local address that reaches its endpoint."""
    if not url.startswith("udpout:"):
        return
    host, _, port = url.partition(":")[2].rpartition(":")
    try:
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            probe.connect((host, int(port)))  # no packet is sent: this only picks the route
            local = probe.getsockname()[0]
        finally:
            probe.close()
        conn.port.bind((local, 0))
    except OSError as exc:
        raise LinkError(f"MAVLink endpoint {url}: cannot bind a local address: {exc}") from None


class MavlinkBridge:
    """A site's vehicles as MAVLink systems; call ``send`` each tick and ``poll`` for commands."""

    def __init__(
        self,
        url: str,
        *,
        vehicles: Mapping[str, int],
        site_origin: tuple[float, float, float],
        gcs_system_id: int = 255,
        signing_key: bytes | None = None,
        on_command: Callable[[str, Command], bool | None] | None = None,
        heartbeat_hz: float = 1.0,
        position_hz: float = 5.0,
        stream_state: str | Path | None = None,
    ) -> None:
        _check_config(url, vehicles, gcs_system_id, signing_key)
        mavutil = _mavutil()
        self.streams = SignedStreams(signing_key, stream_state) if signing_key is not None else None
        self.site_origin = site_origin
        self.gcs_system_id = gcs_system_id
        self.signing_key = signing_key
        self.on_command = on_command
        self._periods = {"heartbeat": 1.0 / heartbeat_hz, "position": 1.0 / position_hz}
        self.system_ids = dict(vehicles)
        self._links: dict[str, Any] = {}
        for vehicle_id, sysid in vehicles.items():
            conn = mavutil.mavlink_connection(
                url, source_system=int(sysid), source_component=COMPONENT_ID
            )
            bind_local(conn, url)
            if signing_key is not None and self.streams is not None:
                # let unsigned messages through pymavlink so this class can refuse, log and ACK
                conn.setup_signing(
                    signing_key,
                    sign_outgoing=True,
                    allow_unsigned_callback=lambda _mav, _msg_id: True,
                )
                # signature before any state (pymavlink's own check records first)
                conn.mav.check_signature = self.streams.checker(vehicle_id)
            self._links[vehicle_id] = conn
        self._next: dict[tuple[str, str], float] = {}
        self.refused: Counter[str] = Counter()
        self.accepted = 0
        self.sent: Counter[str] = Counter()
        self._denial_budget: dict[str, tuple[float, float]] = {}  # tokens, last refill time

    def __enter__(self) -> MavlinkBridge:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        for conn in self._links.values():
            conn.close()
        self._links.clear()

    # --- telemetry -----------------------------------------------------------------------------

    def _due(self, vehicle_id: str, what: str, t_s: float) -> bool:
        key = (vehicle_id, what)
        if t_s + 1e-9 < self._next.get(key, -math.inf):
            return False
        self._next[key] = t_s + self._periods[what]  # from now: a jump in t never bursts
        return True

    def send(self, t_s: float, states: Mapping[str, VehicleTelemetry]) -> None:
        """Emit what is due at time ``t_s`` for every vehicle in ``states``."""
        for vehicle_id, state in states.items():
            conn = self._links.get(vehicle_id)
            if conn is None:
                raise InputError(
                    f"vehicle {vehicle_id!r} has no MAVLink system id",
                    field="vehicles",
                    valid=", ".join(sorted(self._links)),
                )
            if self._due(vehicle_id, "heartbeat", t_s):
                self._heartbeat(conn, state)
                self._sys_status(conn, state)
            if self._due(vehicle_id, "position", t_s):
                conn.mav.global_position_int_send(
                    **global_position_fields(t_s, state, self.site_origin)
                )
                self.sent["GLOBAL_POSITION_INT"] += 1

    def _heartbeat(self, conn: Any, state: VehicleTelemetry) -> None:
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_AUTO_ENABLED
        if state.mode in (VehicleMode.WORKING, VehicleMode.PAUSED):
            base |= MAV_MODE_FLAG_SAFETY_ARMED
        conn.mav.heartbeat_send(
            MAV_TYPE_GROUND_ROVER,
            MAV_AUTOPILOT_GENERIC,
            base,
            state.mode.code,
            _MAV_STATE[state.mode],
        )
        self.sent["HEARTBEAT"] += 1

    def _sys_status(self, conn: Any, state: VehicleTelemetry) -> None:
        present = SENSOR_GPS | SENSOR_LASER_POSITION | SENSOR_MOTOR_OUTPUTS
        health = (
            (SENSOR_GPS if state.localisation_ok else 0)
            | (SENSOR_LASER_POSITION if state.lidar_ok else 0)
            | (SENSOR_MOTOR_OUTPUTS if state.mode is not VehicleMode.ESTOPPED else 0)
        )
        # no battery on a diesel machine: voltage UINT16_MAX, current and remaining -1 (unknown)
        conn.mav.sys_status_send(present, present, health, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)
        self.sent["SYS_STATUS"] += 1

    # --- commands ------------------------------------------------------------------------------

    def poll(self) -> list[CommandEvent]:
        """Read everything waiting (never blocks); act on and answer the commands."""
        events: list[CommandEvent] = []
        for vehicle_id, conn in self._links.items():
            for _ in range(MAX_MESSAGES_PER_POLL):
                msg = conn.recv_match(blocking=False)
                if msg is None:
                    break
                event = self._handle(vehicle_id, conn, msg)
                if event is not None:
                    events.append(event)
        return events

    def _may_answer_denial(self, vehicle_id: str) -> bool:
        """A token bucket: at most ``DENIALS_PER_S`` answered denials a second per vehicle."""
        now = time.monotonic()
        tokens, then = self._denial_budget.get(vehicle_id, (DENIALS_PER_S, now))
        tokens = min(DENIALS_PER_S, tokens + (now - then) * DENIALS_PER_S)
        ok = tokens >= 1.0
        self._denial_budget[vehicle_id] = (tokens - 1.0 if ok else tokens, now)
        return ok

    def _handle(self, vehicle_id: str, conn: Any, msg: Any) -> CommandEvent | None:
        kind = msg.get_type()
        if kind not in ("COMMAND_LONG", "COMMAND_INT"):
            return None
        sysid = self.system_ids[vehicle_id]
        if msg.target_system not in (0, sysid) or msg.target_component not in (0, COMPONENT_ID):
            return None
        refusal = self._refusal(msg)
        if refusal is not None:
            self.refused[refusal] += 1
            if not self._may_answer_denial(vehicle_id):
                self.refused["not answered (rate limit)"] += 1
                return None
            log.warning(
                "%s (sysid %d): refused %s command %d from %d/%d: %s",
                vehicle_id,
                sysid,
                kind,
                msg.command,
                msg.get_srcSystem(),
                msg.get_srcComponent(),
                refusal,
            )
            self._ack(conn, msg, MAV_RESULT_DENIED)
            return None
        command = _command_of(msg)
        if command is None:
            self._ack(conn, msg, MAV_RESULT_UNSUPPORTED)
            return None
        ok = self._obey(vehicle_id, command)
        self._ack(conn, msg, MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED)
        return CommandEvent(vehicle_id, command, ok)

    def _refusal(self, msg: Any) -> str | None:
        if self.signing_key is not None and not getattr(msg, "_signed", False):
            signed_flag = msg.get_header().incompat_flags & MAVLINK_IFLAG_SIGNED
            if not signed_flag:
                return "unsigned"
            why = self.streams.refusal if self.streams is not None else None
            return why or "bad signature"
        if msg.get_srcSystem() != self.gcs_system_id:
            return f"not the ground station (system {msg.get_srcSystem()})"
        return None

    def _obey(self, vehicle_id: str, command: Command) -> bool:
        if self.on_command is None:
            return False
        try:
            result = self.on_command(vehicle_id, command)
        except Exception as exc:  # the fleet refused it; the ground station gets DENIED
            log.warning("%s: %s failed: %s", vehicle_id, command.value, exc)
            return False
        if result is False:
            return False
        self.accepted += 1
        log.info("%s: %s from the ground station", vehicle_id, command.value)
        return True

    def _ack(self, conn: Any, msg: Any, result: int) -> None:
        conn.mav.command_ack_send(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        self.sent["COMMAND_ACK"] += 1


def _command_of(msg: Any) -> Command | None:
    if msg.command == MAV_CMD_DO_PAUSE_CONTINUE:
        return {0.0: Command.PAUSE, 1.0: Command.RESUME}.get(float(msg.param1))
    if (
        msg.command == MAV_CMD_COMPONENT_ARM_DISARM
        and float(msg.param1) == 0.0
        and round(msg.param2) == FORCE_DISARM_MAGIC
    ):
        return Command.ESTOP
    return None


def vehicle_ids(names: Iterable[str], *, first: int = 1) -> dict[str, int]:
    """System ids 1, 2, ... for vehicles in a stable (sorted) order, for sites that set none."""
    return {name: first + k for k, name in enumerate(sorted(names))}
