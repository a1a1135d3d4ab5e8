"""A ground station in its own process (plain pymavlink) that runs a script against digsite.

``python gcs_peer.py --port P --expect 1,2 [--key HEX] STEP ...`` listens on
``udpin:127.0.0.1:P``, prints ``ready`` and runs the steps in order:

- ``seen``: wait for a HEARTBEAT and a GLOBAL_POSITION_INT from every expected system id;
- ``send:SYSID:pause|resume|estop[:unsigned]``: send the command, wait for its COMMAND_ACK;
- ``hold:S``: keep listening until the vehicles' clock (``time_boot_ms``, simulated time) has
  moved ``S`` seconds;
- ``drain``: listen until the vehicles fall silent for 1.5 s (the run ended).

It prints one JSON line: per system id the heartbeats, the ``custom_mode`` values seen and the
last ``time_boot_ms``; the ACKs with the vehicles' clock when each came back.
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
}
TIMEOUT_S = 60.0


class Station:
    def __init__(self, port: int, key: bytes | None) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}",
            source_system=255,
            source_component=m.MAV_COMP_ID_MISSIONPLANNER,
        )
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.seen: dict[int, dict] = {}
        self.clock_s = 0.0
        self.last_heard = time.monotonic()
        self.acks: list[dict] = []

    def read(self, timeout_s: float = 0.1):
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        self.last_heard = time.monotonic()
        entry = self.seen.setdefault(
            msg.get_srcSystem(), {"heartbeats": 0, "modes": [], "positions": 0}
        )
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            entry["heartbeats"] += 1
            if not entry["modes"] or entry["modes"][-1] != msg.custom_mode:
                entry["modes"].append(msg.custom_mode)
        elif kind == "GLOBAL_POSITION_INT":
            entry["positions"] += 1
            entry["time_s"] = msg.time_boot_ms / 1000.0
            self.clock_s = max(self.clock_s, msg.time_boot_ms / 1000.0)
        return msg

    def wait_seen(self, expect: set[int]) -> None:
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            self.read()
            ok = {s for s, e in self.seen.items() if e["heartbeats"] and e["positions"]}
            if expect <= ok:
                return

    def send(self, target: int, name: str, unsigned: bool) -> None:
        command, p1, p2 = COMMANDS[name]
        signing = self.conn.mav.signing
        was = signing.sign_outgoing
        signing.sign_outgoing = was and not unsigned
        self.conn.mav.command_long_send(target, 1, command, 0, p1, p2, 0, 0, 0, 0, 0)
        signing.sign_outgoing = was
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            msg = self.read()
            if (
                msg is not None
                and msg.get_type() == "COMMAND_ACK"
                and msg.get_srcSystem() == target
                and msg.command == command
            ):
                self.acks.append(
                    {
                        "command": name,
                        "target": target,
                        "result": msg.result,
                        "unsigned": unsigned,
                        "clock_s": self.clock_s,
                    }
                )
                return
        self.acks.append({"command": name, "target": target, "result": None})

    def hold(self, seconds: float) -> None:
        start, deadline = self.clock_s, time.monotonic() + TIMEOUT_S
        while self.clock_s < start + seconds and time.monotonic() < deadline:
            self.read()

    def drain(self) -> None:
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() - self.last_heard < 1.5 and time.monotonic() < deadline:
            self.read()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--expect", required=True, help="comma-separated system ids")
    ap.add_argument("--key", help="hex signing key")
    ap.add_argument("steps", nargs="+")
    args = ap.parse_args()
    station = Station(args.port, bytes.fromhex(args.key) if args.key else None)
    print("ready", flush=True)
    expect = {int(s) for s in args.expect.split(",")}
    for step in args.steps:
        kind, *rest = step.split(":")
        if kind == "seen":
            station.wait_seen(expect)
        elif kind == "send":
            station.send(int(rest[0]), rest[1], "unsigned" in rest[2:])
        elif kind == "hold":
            station.hold(float(rest[0]))
        elif kind == "drain":
            station.drain()
    json.dump({"seen": station.seen, "acks": station.acks}, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
