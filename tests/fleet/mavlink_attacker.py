"""Packets against a MAVLink bridge, from their own process (plain pymavlink), for the attack tests.

Each ``--packet`` is ``KEY:TIMESTAMP:LINK:SYSID:COMMAND[:TARGET]`` and is sent to
``udp 127.0.0.1:--port`` from this process: KEY is a hex signing key or ``none`` (unsigned),
TIMESTAMP ``now``, ``now+S``, ``now-S`` (seconds) or a raw 10-us count, COMMAND ``estop``, ``pause``
or ``resume``. ``--raw HEX`` sends bytes as given (a replay); ``--repeat N`` sends each N times.
Prints one JSON line: the hex of every packet sent, in order.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import time

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil

mavutil.set_dialect("common")
m = mavutil.mavlink

EPOCH_S = 1420070400
COMMANDS = {
    "pause": (m.MAV_CMD_DO_PAUSE_CONTINUE, 0.0, 0.0),
    "resume": (m.MAV_CMD_DO_PAUSE_CONTINUE, 1.0, 0.0),
    "estop": (m.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0),
}


def stamp(text: str) -> int:
    now = int((time.time() - EPOCH_S) * 100_000)
    if text == "now":
        return now
    if text.startswith(("now+", "now-")):
        return now + (1 if text[3] == "+" else -1) * int(float(text[4:]) * 100_000)
    return int(text)


def packet(spec: str) -> bytes:
    key, ts, link, sysid, command, *rest = spec.split(":")
    target = int(rest[0]) if rest else 0
    mav = m.MAVLink(None, srcSystem=int(sysid), srcComponent=m.MAV_COMP_ID_MISSIONPLANNER)
    if key != "none":
        mav.signing.secret_key = bytes.fromhex(key)
        mav.signing.sign_outgoing = True
        mav.signing.link_id = int(link)
        mav.signing.timestamp = stamp(ts)
    cmd, p1, p2 = COMMANDS[command]
    msg = mav.command_long_encode(target, 0, cmd, 0, p1, p2, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--packet", action="append", default=[])
    ap.add_argument("--raw", action="append", default=[])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for data in [packet(p) for p in args.packet] + [bytes.fromhex(h) for h in args.raw]:
            for _ in range(args.repeat):
                s.sendto(data, ("127.0.0.1", args.port))
            out.append(data.hex())
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
