"""MAVLink telemetry and commands against a ground station in a separate pymavlink process."""

from __future__ import annotations

import hashlib
import json
import logging
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.mavlink import (
    Command,
    MavlinkBridge,
    VehicleMode,
    VehicleTelemetry,
    compass_cdeg,
    enu_to_geodetic,
    geodetic_to_enu,
    global_position_fields,
)
from base.errors import InputError

GCS = Path(__file__).with_name("mavlink_gcs.py")
ORIGIN = (47.3977, 8.5456, 488.0)  # site origin: lat, lon (deg), altitude (m)
SITE = {"exc1": 1, "exc2": 2, "truck1": 11, "truck2": 12}  # a site's excavators and trucks
KEY = hashlib.sha256(b"digsite test site").digest()
ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _states(t: float, paused: set[str]) -> dict[str, VehicleTelemetry]:
    out = {}
    for k, vid in enumerate(SITE):
        mode = VehicleMode.PAUSED if vid in paused else VehicleMode.WORKING
        speed = 0.0 if vid in paused else 2.0
        out[vid] = VehicleTelemetry(
            10.0 * k + speed * t, 5.0 * k, 0.5, math.radians(30 * k), vx_m_s=speed, mode=mode
        )
    return out


def _run_with_gcs(
    gcs_args: list[str], **bridge_kw
) -> tuple[dict, list[tuple[str, Command]], MavlinkBridge]:
    """Run a bridge for SITE against the ground-station process until it reports."""
    port = _free_udp_port()
    gcs = subprocess.Popen(
        [
            sys.executable,
            str(GCS),
            "--port",
            str(port),
            "--expect",
            ",".join(str(i) for i in SITE.values()),
            *gcs_args,
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert gcs.stdout is not None and gcs.stdout.readline().strip() == "ready"
    calls: list[tuple[str, Command]] = []
    paused: set[str] = set()

    def on_command(vehicle_id: str, command: Command) -> bool:
        calls.append((vehicle_id, command))
        (paused.add if command is Command.PAUSE else paused.discard)(vehicle_id)
        return True

    bridge = MavlinkBridge(
        f"udpout:127.0.0.1:{port}",
        vehicles=SITE,
        site_origin=ORIGIN,
        on_command=on_command,
        **bridge_kw,
    )
    t = 0.0
    try:
        deadline = time.monotonic() + 40.0
        while gcs.poll() is None and time.monotonic() < deadline:
            bridge.send(t, _states(t, paused))
            bridge.poll()
            t += 0.05  # simulated time runs 5x faster than the wall clock
            time.sleep(0.01)
        out, _ = gcs.communicate(timeout=10)
    finally:
        bridge.close()
        if gcs.poll() is None:
            gcs.kill()
    return json.loads(out), calls, bridge


def test_gcs_sees_every_vehicle_and_a_pause_reaches_the_fleet():
    report, calls, bridge = _run_with_gcs(
        ["--send", "2:pause", "--send", "11:estop", "--send", "2:resume", "--send", "1:arm"]
    )
    seen = {int(k): v for k, v in report["seen"].items()}
    assert set(seen) == set(SITE.values())
    for entry in seen.values():
        assert entry["type"] == 10 and entry["heartbeats"] >= 1  # MAV_TYPE_GROUND_ROVER
        assert entry["custom_mode"] == VehicleMode.WORKING.code
    lat, lon = seen[1]["position"][:2]
    assert abs(lat - ORIGIN[0] * 1e7) < 2000 and abs(lon - ORIGIN[1] * 1e7) < 5000
    results = {a["spec"]: a["result"] for a in report["acks"]}
    assert results == {
        "2:pause": ACCEPTED,
        "11:estop": ACCEPTED,
        "2:resume": ACCEPTED,
        "1:arm": UNSUPPORTED,
    }
    assert calls == [("exc2", Command.PAUSE), ("truck1", Command.ESTOP), ("exc2", Command.RESUME)]
    assert bridge.accepted == 3 and not bridge.refused


def test_only_the_configured_ground_station_is_obeyed(caplog):
    with caplog.at_level(logging.WARNING, logger="digsite.mavlink"):
        report, calls, bridge = _run_with_gcs(["--send", "1:pause:as=77", "--send", "1:pause"])
    results = [a["result"] for a in report["acks"]]
    assert results == [DENIED, ACCEPTED]
    assert calls == [("exc1", Command.PAUSE)]
    assert bridge.refused == {"not the ground station (system 77)": 1}
    assert "refused COMMAND_LONG" in caplog.text


def test_under_signing_unsigned_commands_are_refused_and_signed_ones_obeyed(caplog):
    with caplog.at_level(logging.WARNING, logger="digsite.mavlink"):
        report, calls, bridge = _run_with_gcs(
            ["--key", KEY.hex(), "--send", "12:pause:unsigned", "--send", "12:pause"],
            signing_key=KEY,
        )
    acks = report["acks"]
    assert [a["result"] for a in acks] == [DENIED, ACCEPTED]
    assert all(a["signed"] for a in acks)  # the answers are signed too
    assert all(e["signed"] for e in report["seen"].values())  # and so is all telemetry
    assert calls == [("truck2", Command.PAUSE)]
    assert bridge.refused == {"unsigned": 1}
    assert "unsigned" in caplog.text


def test_signed_with_the_wrong_key_is_refused():
    wrong = hashlib.sha256(b"someone else").digest()
    report, calls, bridge = _run_with_gcs(
        ["--key", wrong.hex(), "--listen-s", "2", "--send", "1:estop"], signing_key=KEY
    )
    # the ground station cannot verify our telemetry either, so it sees no vehicle at all,
    # and its command is refused: the bridge must not have obeyed anything
    assert report["seen"] == {}
    assert calls == []
    assert bridge.refused["bad signature"] == 1


# --- pure parts --------------------------------------------------------------------------------


@given(
    st.floats(-3000, 3000),
    st.floats(-3000, 3000),
    st.floats(-100, 100),
    st.floats(-60, 60),
    st.floats(-179, 179),
)
def test_enu_geodetic_round_trip(east, north, up, lat0, lon0):
    origin = (lat0, lon0, 300.0)
    back = geodetic_to_enu(*enu_to_geodetic(east, north, up, origin), origin)
    assert back == pytest.approx((east, north, up), abs=1e-5)


def test_enu_to_geodetic_matches_the_radii_of_curvature():
    """Small offsets scale by the meridian radius M (north) and N cos(lat) (east)."""
    lat0 = math.radians(ORIGIN[0])
    a, e2 = 6378137.0, 0.00669437999014
    m = a * (1 - e2) / (1 - e2 * math.sin(lat0) ** 2) ** 1.5
    n = a / math.sqrt(1 - e2 * math.sin(lat0) ** 2)
    lat, lon, h = enu_to_geodetic(30.0, 40.0, 0.0, ORIGIN)
    h0 = ORIGIN[2]  # the origin's height adds to both radii
    assert math.radians(lat - ORIGIN[0]) * (m + h0) == pytest.approx(40.0, abs=1e-3)
    assert math.radians(lon - ORIGIN[1]) * (n + h0) * math.cos(lat0) == pytest.approx(
        30.0, abs=1e-3
    )
    assert h == pytest.approx(ORIGIN[2], abs=1e-3)


def test_global_position_units():
    state = VehicleTelemetry(0.0, 0.0, 1.25, 0.0, vx_m_s=1.5, vy_m_s=-0.5, vz_m_s=0.1)
    f = global_position_fields(12.3456, state, ORIGIN)
    assert f["time_boot_ms"] == 12345
    assert f["lat"] == round(ORIGIN[0] * 1e7) and f["lon"] == round(ORIGIN[1] * 1e7)
    assert f["alt"] == round((ORIGIN[2] + 1.25) * 1000) and f["relative_alt"] == 1250
    assert (f["vx"], f["vy"], f["vz"]) == (-50, 150, -10)  # north, east, down in cm/s
    assert f["hdg"] == 9000  # facing east


@pytest.mark.parametrize(
    ("heading_deg", "cdeg"), [(90, 0), (0, 9000), (180, 27000), (-90, 18000), (45, 4500)]
)
def test_compass_heading(heading_deg, cdeg):
    assert compass_cdeg(math.radians(heading_deg)) == cdeg


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"url": "udpin:0.0.0.0:14550"}, "not supported"),
        ({"vehicles": {"a": 1, "b": 1}}, "distinct"),
        ({"vehicles": {"a": 255}}, "ground station"),
        ({"vehicles": {"a": 300}}, "1-255"),
        ({"signing_key": b"short"}, "32 bytes"),
    ],
)
def test_bad_configuration_is_a_clear_error(kwargs, match):
    args = {"url": "udpout:127.0.0.1:14550", "vehicles": {"a": 1}, "site_origin": ORIGIN, **kwargs}
    with pytest.raises(InputError, match=match):
        MavlinkBridge(args.pop("url"), **args)
