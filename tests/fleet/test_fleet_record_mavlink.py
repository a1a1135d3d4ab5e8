"""``digsite fleet simulate --record / --mavlink``: the recording read back with rosbags, the
same schedule as without observers, and a ground station in a separate pymavlink process that
sees every vehicle of the site and pauses an excavator's loading."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.observers.fleet import PausableLoader
from fleet.loading import PassEvent
from tests.executive.run_helpers import digsite, free_udp_port

SITE = Path(__file__).resolve().parents[2] / "examples" / "site_default.yaml"
GCS = Path(__file__).resolve().parents[1] / "executive" / "gcs_peer.py"
ACCEPTED, DENIED, PAUSED = 0, 2, 2


def _simulate(out: Path, *extra: str) -> dict:
    proc = digsite(
        "fleet",
        "simulate",
        str(SITE),
        "--hours",
        "0.1",
        "--travel",
        "distribution",
        "--out",
        str(out),
        "--json",
        *extra,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return json.loads(stdout)


def test_recording_holds_trucks_beds_events_and_kpis_and_changes_nothing(tmp_path):
    from rosbags.highlevel import AnyReader

    plain = _simulate(tmp_path / "plain")
    recorded = _simulate(tmp_path / "rec", "--record", str(tmp_path / "shift.mcap"))
    drop = {"wall_s", "rtf"}
    assert {k: v for k, v in recorded.items() if k not in drop} == {
        k: v for k, v in plain.items() if k not in drop
    }
    counts: dict[str, int] = {}
    beds, kpis = [], None
    with AnyReader([tmp_path / "shift.mcap"]) as reader:
        for conn, _t, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/exc2/truck/bed":
                beds.append(reader.deserialize(raw, conn.msgtype))
            elif conn.topic == "/site/kpis":
                kpis = json.loads(reader.deserialize(raw, conn.msgtype).data)
    assert {counts[f"/site/trucks/t{k}/pose"] for k in range(1, 7)} == {361}  # 1 Hz over 360 s
    assert counts["/exc1/pose"] == counts["/exc2/pose"] == 1
    loaded = [b for b in beds if b.action == 0]
    assert loaded and max(json.loads(b.text)["payload_t"] for b in loaded) > 25.0
    assert counts["/site/events"] >= plain["truck_cycles"]
    assert kpis is not None and kpis["production_t_per_h"] == plain["production_t_per_h"]


def test_a_ground_station_sees_every_vehicle_and_pauses_a_loader(tmp_path):
    port = free_udp_port()
    # system ids: exc1 1, exc2 2, t1..t6 3..8 (sorted names); exc2 loads the trucks
    gcs = subprocess.Popen(
        [
            sys.executable,
            str(GCS),
            "--port",
            str(port),
            "--expect",
            ",".join(str(i) for i in range(1, 9)),
            "seen",
            "hold:100",
            "send:2:pause",
            "hold:60",
            "send:2:resume",
            "send:3:pause",
            "drain",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert gcs.stdout is not None and gcs.stdout.readline().strip() == "ready"
        kpis = _simulate(
            tmp_path / "out", "--mavlink", f"udpout:127.0.0.1:{port}", "--real-time-factor", "100"
        )
        station = json.loads(gcs.communicate(timeout=60)[0])
    finally:
        if gcs.poll() is None:
            gcs.kill()
    assert set(station["seen"]) == {str(i) for i in range(1, 9)}
    assert all(v["heartbeats"] > 0 and v["positions"] > 0 for v in station["seen"].values())
    assert [a["result"] for a in station["acks"]] == [ACCEPTED, ACCEPTED, DENIED]
    assert PAUSED in station["seen"]["2"]["modes"]
    ops = kpis["operator_commands"]
    assert [(o["vehicle"], o["command"]) for o in ops] == [("exc2", "pause"), ("exc2", "resume")]
    paused_s, resumed_s = ops[0]["t_s"], ops[1]["t_s"]
    assert resumed_s - paused_s >= 59.0
    with (tmp_path / "out" / "passes.csv").open() as f:
        passes = [
            (float(r["t_s"]), float(r["cycle_s"]))
            for r in csv.DictReader(f)
            if r["excavator"] == "exc2"
        ]
    assert not [t for t, _ in passes if paused_s < t <= resumed_s], "a pass landed while paused"
    after = [(t, c) for t, c in passes if t > resumed_s]
    # the first shift's truck is under the bucket at 100 s: its pass under way lands 60 s late
    assert after and after[0][1] >= resumed_s - paused_s


class _Passes:
    """A loader double: one pass pending at ``at_s`` (like ``ScheduleLoader`` after a spot)."""

    excavator_id = "exc"

    def __init__(self, at_s: float) -> None:
        self.pending: PassEvent | None = PassEvent("exc", "t1", at_s, 2.0, 15.0)

    def advance(self, t_s: float) -> list[PassEvent]:
        if self.pending is None or self.pending.t_s > t_s:
            return []
        p, self.pending = self.pending, None
        return [p]

    def next_event_s(self) -> float:
        return self.pending.t_s if self.pending else float("inf")


def test_a_paused_loader_lands_its_pass_later_by_the_time_held():
    loader = PausableLoader(_Passes(20.0))  # type: ignore[arg-type]
    loader.pause(10.0)
    assert loader.advance(25.0) == [] and loader.next_event_s() == float("inf")
    loader.resume(40.0)  # held 30 s
    assert loader.next_event_s() == pytest.approx(50.0)
    assert loader.advance(49.9) == []
    (p,) = loader.advance(50.0)
    assert p.t_s == pytest.approx(50.0) and p.cycle_s == pytest.approx(45.0)
    stopped = PausableLoader(_Passes(20.0))  # type: ignore[arg-type]
    stopped.estop(5.0)
    stopped.resume(6.0)  # an emergency stop is not undone by continue
    assert stopped.advance(1e6) == [] and stopped.paused


def test_a_held_pass_lands_when_due_despite_rounding():
    # 247.718 + 44.949 - 44.949 < 247.718 in floating point: asked at the time it reported
    # as due, the pass must land (else the coordinator steps to it forever)
    loader = PausableLoader(_Passes(247.718))  # type: ignore[arg-type]
    loader.pause(0.0)
    loader.resume(44.949)
    due = loader.next_event_s()
    assert len(loader.advance(due)) == 1
