"""Attacks on the MAVLink bridge from a separate pymavlink process on loopback (issue 13):
forged, replayed (in the same and into a new process), future-dated and foreign packets are never
obeyed, a flood of them is answered at a bounded rate, and the genuine ground station -- its
e-stop above all -- is never locked out."""

from __future__ import annotations

import hashlib
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.mavlink import DENIALS_PER_S, Command, MavlinkBridge

ATTACKER = Path(__file__).with_name("mavlink_attacker.py")
KEY = hashlib.sha256(b"digsite test site").digest()
WRONG = hashlib.sha256(b"someone else").digest()
GCS, LINK = 255, 0  # the genuine station's system id and signing link id
ORIGIN = (47.3977, 8.5456, 488.0)


class Rig:
    """A bridge for one excavator (system 1) and a UDP socket standing for the station's port."""

    def __init__(self, state: Path | None = None) -> None:
        self.endpoint = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.endpoint.bind(("127.0.0.1", 0))
        self.endpoint.setblocking(False)
        self.calls: list[Command] = []
        self.bridge = MavlinkBridge(
            f"udpout:127.0.0.1:{self.endpoint.getsockname()[1]}",
            vehicles={"exc1": 1},
            site_origin=ORIGIN,
            signing_key=KEY,
            on_command=lambda _vid, cmd: self.calls.append(cmd) or True,
            stream_state=state,
        )
        self.port = self.bridge._links["exc1"].port.getsockname()[1]

    def attack(self, *packets: str, raw: tuple[str, ...] = (), repeat: int = 1) -> list[str]:
        """Send packets from another process; pump the bridge until they have arrived."""
        argv = [sys.executable, str(ATTACKER), "--port", str(self.port), "--repeat", str(repeat)]
        for p in packets:
            argv += ["--packet", p]
        for r in raw:
            argv += ["--raw", r]
        sent = json.loads(subprocess.run(argv, capture_output=True, text=True, check=True).stdout)
        self.pump()
        return sent

    def pump(self, seconds: float = 0.3) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.bridge.poll()
            time.sleep(0.01)

    def acks(self) -> int:
        n = 0
        while True:
            try:
                self.endpoint.recv(4096)
            except BlockingIOError:
                return n
            n += 1

    def close(self) -> None:
        self.bridge.close()
        self.endpoint.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def genuine(command: str = "estop", ts: str = "now") -> str:
    return f"{KEY.hex()}:{ts}:{LINK}:{GCS}:{command}"


def test_a_forged_packet_with_a_huge_timestamp_does_not_lock_out_the_station(rig):
    # pymavlink's own check would record 2^48 - 2 for the station's stream before rejecting
    # the signature, and refuse every genuine packet after it
    rig.attack(f"{WRONG.hex()}:{2**48 - 2}:{LINK}:{GCS}:estop")
    assert rig.calls == [] and rig.bridge.refused["bad signature"] == 1
    assert rig.bridge.streams is not None and rig.bridge.streams.last == {}
    rig.attack(genuine("estop"))
    assert rig.calls == [Command.ESTOP]


def test_a_replayed_packet_is_refused_in_the_same_process(rig):
    (pause,) = rig.attack(genuine("pause"))
    rig.attack(raw=(pause,))
    assert rig.calls == [Command.PAUSE]
    assert any(k.startswith("replayed") for k in rig.bridge.refused)
    rig.attack(genuine("estop"))
    assert rig.calls == [Command.PAUSE, Command.ESTOP]


def test_a_replay_into_a_new_process_is_refused(tmp_path):
    state = tmp_path / "mavlink-streams.json"
    first = Rig(state)
    try:
        (pause,) = first.attack(genuine("pause"))
        assert first.calls == [Command.PAUSE]
    finally:
        first.close()
    second = Rig(state)  # a resumed run: only what is on disk
    try:
        second.attack(raw=(pause,))
        assert second.calls == []
        assert any(k.startswith("replayed") for k in second.bridge.refused)
        second.attack(genuine("estop"))
        assert second.calls == [Command.ESTOP]
    finally:
        second.close()


def test_a_packet_captured_before_a_new_bridge_started_is_refused(rig):
    """No state on disk (a new run): a new stream's packet older than the bridge is a replay."""
    rig.attack(genuine("pause", ts="now-17"))
    assert rig.calls == []
    rig.attack(genuine("estop"))
    assert rig.calls == [Command.ESTOP]


def test_a_future_dated_packet_is_refused_and_the_station_still_obeyed(rig):
    rig.attack(genuine("pause", ts="now+120"))
    assert rig.calls == []
    assert any("ahead of the clock" in k for k in rig.bridge.refused)
    rig.attack(genuine("estop"))
    assert rig.calls == [Command.ESTOP]


def test_foreign_packets_are_refused(rig):
    rig.attack(
        f"{KEY.hex()}:now:{LINK}:77:estop",  # signed, but not the ground station's system
        f"none:now:{LINK}:{GCS}:estop",  # the station's id, unsigned
        f"{KEY.hex()}:now:{LINK}:{GCS}:estop:9",  # addressed to another vehicle
    )
    assert rig.calls == []
    assert rig.bridge.refused["unsigned"] == 1
    assert rig.bridge.refused["not the ground station (system 77)"] == 1
    rig.attack(genuine("estop"))
    assert rig.calls == [Command.ESTOP]


def test_a_flood_is_answered_at_a_bounded_rate_and_the_estop_gets_through(rig):
    rig.acks()
    t0 = time.monotonic()
    rig.attack(f"{WRONG.hex()}:now:{LINK}:{GCS}:estop", repeat=400)
    rig.attack(genuine("estop"))
    elapsed = time.monotonic() - t0
    denied_acks = rig.acks() - 1  # the e-stop's ACCEPTED
    assert rig.calls == [Command.ESTOP]
    assert 0 < rig.bridge.refused["bad signature"] <= 400  # the kernel drops what overflows
    assert denied_acks <= DENIALS_PER_S * (1.0 + elapsed), (denied_acks, elapsed)


def test_links_bind_to_the_endpoint_address_not_every_interface(rig):
    assert rig.bridge._links["exc1"].port.getsockname()[0] == "127.0.0.1"
