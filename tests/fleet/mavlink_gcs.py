"""A small ground station in its own process (plain pymavlink), driven by the MAVLink tests.

It listens on ``udpin:127.0.0.1:PORT``, prints ``ready``, waits until it has heard HEARTBEAT and
GLOBAL_POSITION_INT from every expected system id, then sends each ``--send`` command
(``SYSID:pause|resume|estop[:unsigned|:as=SYSID]``) and waits for its COMMAND_ACK. It prints one
JSON line with what it saw and exits.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil

mavutil.set_dialect("common")
m = mavutil.mavlink

COMMANDS = {
    "pause": (m.MAV_CMD_DO_PAUSE_CONTINUE, 0.0, 0.0),
    "resume": (m.MAV_CMD_DO_PAUSE_CONTINUE, 1.0, 0.0),
    "estop": (m.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0),
    "arm": (m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
}


def listen(conn, expect: set[int], timeout_s: float) -> dict:
    seen: dict[int, dict] = {}
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(
            type=["HEARTBEAT", "GLOBAL_POSITION_INT", "SYS_STATUS"], blocking=True, timeout=0.2
        )
        if msg is None:
            continue
        entry = seen.setdefault(msg.get_srcSystem(), {"heartbeats": 0, "signed": True})
        entry["signed"] &= bool(getattr(msg, "_signed", False))
        if msg.get_type() == "HEARTBEAT":
            entry["heartbeats"] += 1
            entry["type"], entry["custom_mode"] = msg.type, msg.custom_mode
            entry["system_status"] = msg.system_status
        elif msg.get_type() == "SYS_STATUS":
            entry["health"] = msg.onboard_control_sensors_health
        else:
            entry["position"] = [
                msg.lat,
                msg.lon,
                msg.alt,
                msg.relative_alt,
                msg.vx,
                msg.vy,
                msg.hdg,
            ]
        if expect <= {s for s, e in seen.items() if e["heartbeats"] and "position" in e}:
            break
    return seen


def send(conn, spec: str, own_sysid: int) -> dict:
    parts = spec.split(":")
    target, name, options = int(parts[0]), parts[1], parts[2:]
    command, p1, p2 = COMMANDS[name]
    signing = conn.mav.signing
    was_signing = signing.sign_outgoing
    if "unsigned" in options:
        signing.sign_outgoing = False
    for opt in options:
        if opt.startswith("as="):
            conn.mav.srcSystem = int(opt[3:])
    conn.mav.command_long_send(target, 1, command, 0, p1, p2, 0, 0, 0, 0, 0)
    signing.sign_outgoing, conn.mav.srcSystem = was_signing, own_sysid
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if ack is not None and ack.get_srcSystem() == target and ack.command == command:
            return {
                "spec": spec,
                "result": ack.result,
                "signed": bool(getattr(ack, "_signed", False)),
            }
    return {"spec": spec, "result": None}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--expect", required=True, help="comma-separated system ids")
    ap.add_argument("--send", action="append", default=[])
    ap.add_argument("--key", help="hex signing key")
    ap.add_argument("--sysid", type=int, default=255)
    ap.add_argument("--listen-s", type=float, default=20.0, help="give up listening after this")
    args = ap.parse_args()
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{args.port}",
        source_system=args.sysid,
        source_component=m.MAV_COMP_ID_MISSIONPLANNER,
    )
    if args.key:
        conn.setup_signing(bytes.fromhex(args.key), sign_outgoing=True)
    print("ready", flush=True)
    expect = {int(s) for s in args.expect.split(",")}
    seen = listen(conn, expect, timeout_s=args.listen_s)
    acks = [send(conn, spec, args.sysid) for spec in args.send]
    json.dump({"seen": seen, "acks": acks}, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
