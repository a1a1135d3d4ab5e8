"""``digsite run --groot PORT``: the running tree in Groot2's protocol, read by real clients:
btview (PyPI, an independent implementation of Groot2's client) and a raw ZeroMQ REQ socket."""

from __future__ import annotations

import struct
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import msgpack
import pytest
import zmq

from app.observers.groot import free_port_pair
from tests.executive.run_helpers import digsite, tiny_pile
from trees.monitor import MonitorTree
from trees.xml import load_tree


def _request(sock: zmq.Socket, kind: str, *extra: bytes, uid: int = 7) -> list[bytes]:
    sock.send_multipart([struct.pack("<BBI", 2, ord(kind), uid), *extra])
    return sock.recv_multipart()


def _btview(port: int) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "btview", "snapshot", "--source", f"groot2://127.0.0.1:{port}"],
        capture_output=True,
        text=True,
        timeout=60,
        env={"COLUMNS": "140", "NO_COLOR": "1", "PATH": "/usr/bin:/bin"},
    )


@pytest.fixture
def live_run(tmp_path: Path):
    port = free_port_pair()
    task = tiny_pile(tmp_path)
    proc = digsite(
        "run", str(task), "--out", str(tmp_path / "run"), "--realtime", "--no-progress",
        "--groot", str(port), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        yield proc, port
    finally:
        proc.terminate()
        proc.communicate(timeout=30)


def test_btview_prints_the_running_tree_with_live_statuses(live_run):
    proc, port = live_run
    deadline, out = time.monotonic() + 60, None
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        out = _btview(port)
        if out.returncode == 0 and "RUNNING" in out.stdout and "BaseMove" in out.stdout:
            break
        time.sleep(0.5)
    assert out is not None and out.returncode == 0, out.stderr if out else "no snapshot"
    text = out.stdout
    for node in ("EStopClear", "PauseUnless", "BaseMove", "Dig", "Dump", "SubtaskDone"):
        assert node in text, text
    assert "RUNNING" in text and "SUCCESS" in text and "IDLE" in text, text
    assert "live" in text


def test_protocol_tree_status_blackboard_and_errors(live_run):
    _proc, port = live_run
    ctx = zmq.Context()
    sock = ctx.socket(zmq.REQ)
    sock.setsockopt(zmq.RCVTIMEO, 20_000)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(f"tcp://127.0.0.1:{port}")
    try:
        head, xml = _request(sock, "T", uid=123456)
        assert head[:6] == struct.pack("<BBI", 2, ord("T"), 123456) and len(head) == 22
        root = ET.fromstring(xml)
        uids = sorted(int(e.get("_uid")) for e in root.iter() if e.get("_uid"))
        assert uids == list(range(1, len(uids) + 1))  # numbered from 1, each once
        deadline, records = time.monotonic() + 30, []
        while time.monotonic() < deadline:  # the first snapshot is from before the first tick
            head2, status = _request(sock, "S")
            assert head2[6:] == head[6:]  # the same tree id in every reply
            records = [struct.unpack_from("<HB", status, i) for i in range(0, len(status), 3)]
            if 1 in {s for _, s in records}:
                break
            time.sleep(0.2)
        assert sorted(u for u, _ in records) == uids
        assert {s for _, s in records} <= {0, 1, 2, 3, 11, 12, 13}
        assert 1 in {s for _, s in records}  # something is RUNNING
        _, board = _request(sock, "B", b"")
        boards = msgpack.unpackb(board)
        assert "MainTree" in boards and isinstance(boards["MainTree"], dict)
        assert _request(sock, "Q")[0] == b"error"
        sock.send_multipart([b"\x02T"])  # a short header
        assert sock.recv_multipart()[0] == b"error"
    finally:
        sock.close(linger=0)
        ctx.term()


def test_uids_are_stable_and_follow_the_exported_xml(tmp_path: Path):
    lib = Path(__file__).resolve().parents[2] / "trees" / "library" / "pile.xml"
    a = MonitorTree(load_tree(lib, instantiate=False).root)
    b = MonitorTree(load_tree(lib, instantiate=False).root)
    assert a.xml == b.xml
    root = ET.fromstring(a.xml)
    by_uid = {int(e.get("_uid")): e for e in root.iter() if e.get("_uid")}
    assert len(by_uid) == len(a.nodes)
    for uid, node in enumerate(a.nodes, start=1):
        assert by_uid[uid].get("name") == node.name
    # one <BehaviorTree> block per SubTree instance, in creation order (as BT.CPP writes them)
    blocks = [e for e in root if e.tag == "BehaviorTree"]
    subtrees = [e for e in root.iter("SubTree")]
    assert len(blocks) == 1 + len(subtrees)
    assert [b.get("_fullpath") for b in blocks[1:]] == [s.get("_fullpath") for s in subtrees]
