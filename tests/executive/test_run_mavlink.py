"""``digsite run --mavlink``: a ground station in a separate pymavlink process sees the run's
heartbeats, pauses it (the tree holds: no primitive completes while paused) and lets it continue
to the end; under signing an unsigned command is refused and a signed emergency stop ends it."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from base.errors import InputError
from executive.journal import Journal
from tests.executive.run_helpers import digsite, free_udp_port, tiny_pile

GCS = Path(__file__).with_name("gcs_peer.py")
ACCEPTED, DENIED = 0, 2
PAUSED = 2  # app.mavlink.VehicleMode.PAUSED.code


def _run_with_station(
    tmp_path: Path, steps: list[str], *, key: bytes | None = None, extra: tuple[str, ...] = ()
) -> tuple[dict, dict, Journal]:
    port = free_udp_port()
    keys = ["--key", key.hex()] if key is not None else []
    gcs_args = [sys.executable, str(GCS), "--port", str(port), "--expect", "1", *keys, *steps]
    gcs = subprocess.Popen(gcs_args, stdout=subprocess.PIPE, text=True)
    try:
        assert gcs.stdout is not None and gcs.stdout.readline().strip() == "ready"
        run = digsite(
            "run",
            str(tiny_pile(tmp_path)),
            "--resolution",
            "0.2",
            "--out",
            str(tmp_path / "run"),
            "--json",
            "--mavlink",
            f"udpout:127.0.0.1:{port}",
            *extra,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        out, err = run.communicate(timeout=120)
        station, _ = gcs.communicate(timeout=90)
    finally:
        for proc in (gcs,):
            if proc.poll() is None:
                proc.kill()
    assert out, err
    return json.loads(out), json.loads(station), Journal(tmp_path / "run", create=False)


def test_pause_holds_the_tree_and_continue_finishes_the_task(tmp_path):
    # the pause lands about 2 s into the run, while the base drives to its route point
    summary, station, journal = _run_with_station(
        tmp_path, ["seen", "hold:2", "send:1:pause", "hold:30", "send:1:resume", "drain"]
    )
    timeline = [(e["sim_time_s"], e["kind"], e["name"], e["status"]) for e in journal.events()]
    assert [a["result"] for a in station["acks"]] == [ACCEPTED, ACCEPTED], station
    exc1 = station["seen"]["1"]
    assert exc1["heartbeats"] >= 30 and PAUSED in exc1["modes"]
    assert exc1["modes"][-1] != PAUSED  # working again after continue
    ops = journal.events("operator")
    assert [(e["name"], e["reason"]) for e in ops] == [
        ("pause", "mavlink:255"),
        ("resume", "mavlink:255"),
    ]
    paused_s, resumed_s = ops[0]["sim_time_s"], ops[1]["sim_time_s"]
    assert paused_s > 0.5 and resumed_s - paused_s >= 29.0, timeline  # mid-work, for 30 s
    prims = journal.events("primitive")
    during = [
        e for e in prims if paused_s < e["sim_time_s"] < resumed_s and e["status"] == "SUCCEEDED"
    ]
    assert during == [], "a primitive completed while the run was paused"
    assert any(e["sim_time_s"] > resumed_s and e["status"] == "SUCCEEDED" for e in prims)
    assert summary["status"] == "SUCCESS", (summary["reason"], timeline)
    assert summary["volume_removed_m3"] >= 0.9 * summary["volume_target_m3"]


def test_under_signing_unsigned_commands_are_refused_and_a_signed_estop_stops(tmp_path):
    key_file = tmp_path / "site.key"
    key_file.write_text("digsite test site\n")
    key = hashlib.sha256(b"digsite test site").digest()
    summary, station, journal = _run_with_station(
        tmp_path,
        ["seen", "send:1:pause:unsigned", "send:1:estop", "drain"],
        key=key,
        extra=("--mavlink-key-file", str(key_file)),
    )
    assert [a["result"] for a in station["acks"]] == [DENIED, ACCEPTED]
    assert [e["name"] for e in journal.events("operator")] == ["estop"]
    assert summary["status"] == "FAILURE"
    assert "emergency stop" in (summary["reason"] or "")


def test_bad_mavlink_options_are_input_errors(tmp_path):
    from app.commands.run import register  # noqa: F401  (the flags exist)
    from app.observers.options import parse_origin, read_signing_key

    with pytest.raises(InputError, match="--mavlink-origin"):
        parse_origin("47.3,north")
    with pytest.raises(InputError, match="no such key file"):
        read_signing_key(tmp_path / "missing.key")
    run = digsite(
        "run",
        str(tiny_pile(tmp_path)),
        "--mavlink",
        "udp:127.0.0.1:1",
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    _, err = run.communicate(timeout=60)
    assert run.returncode == 2 and "--mavlink" in err and "Traceback" not in err


class _PauseAt:
    """Pause at ``t_s`` and continue 30 s later, straight through ``session.control``."""

    def __init__(self, t_s: float) -> None:
        self.t_s = t_s

    def on_start(self, session) -> None: ...

    def on_tick(self, session, t_s: float) -> None:
        if abs(t_s - self.t_s) < 1e-6:
            session.control.apply("pause", "test")
        elif abs(t_s - self.t_s - 30.0) < 1e-6:
            session.control.apply("resume", "test")

    def on_finish(self, session, summary) -> None: ...


def test_a_pause_in_the_middle_of_a_dig_continues_to_the_end(tmp_path):
    from executive import session

    cfg = session.RunConfig(
        str(tiny_pile(tmp_path)), str(tmp_path / "run"), resolution_m=0.2, progress=False
    )
    summary = session.start(cfg, observers=[_PauseAt(10.0)])  # the first dig runs 6.2-14.4 s
    assert summary["status"] == "SUCCESS", summary["reason"]
