"""Live monitoring of a run in Groot2's protocol (``digsite run --groot [PORT]``).

``GrootObserver`` serves the running tree the way BehaviorTree.CPP's ``Groot2Publisher`` does
(``include/behaviortree_cpp/loggers/groot2_protocol.h``): a ZeroMQ REP socket on ``PORT``
(default 1667) and a PUB socket on ``PORT + 1``. Every request starts with a 6-byte header
(protocol id 2, request type, a little-endian uint32 unique id); every reply echoes it followed
by the 16-byte id of this tree, then the payload: ``T`` the tree XML with ``_uid``s
(``trees.monitor``), ``S`` the status of every node by uid, ``B`` the blackboards named in the
request's second frame (``;``-separated) as MessagePack. ``H`` (hooks dump) answers ``[]`` and
``A``/``D`` (remove / disable all hooks) succeed: digsite sets no breakpoints. Anything else is
an ``error`` reply. Each request counts as the client's heartbeat (``client_alive``).

The ZeroMQ thread only reads snapshots that the run's thread takes after its ticks (at most
every ``snapshot_s`` of wall time), so the tree is never read while it is being ticked.
``pyzmq`` and ``msgpack`` are imported when the observer starts (extra ``groot``).
"""

from __future__ import annotations

import os
import socket
import struct
import threading
import time
from typing import Any

from app.observers.taps import tree_root
from base.errors import InputError
from executive.session import EXCAVATOR_ID
from trees.monitor import MonitorTree

DEFAULT_PORT = 1667
PROTOCOL_ID = 2
HEARTBEAT_S = 5.0  # BT.CPP's publisher: a client silent this long is gone
_HEADER = struct.Struct("<BBI")


def load_zmq() -> Any:
    try:
        import zmq
    except ImportError:
        raise InputError(
            "live monitoring needs pyzmq",
            field="--groot",
            valid="pip install 'digsite[groot]' (pyzmq, msgpack)",
        ) from None
    return zmq


class GrootObserver:
    """A run observer that answers Groot2 clients (Groot2, btview) on ``port``."""

    def __init__(
        self, port: int = DEFAULT_PORT, *, host: str = "127.0.0.1", snapshot_s: float = 0.02
    ) -> None:
        if not 1 <= port <= 65534:
            raise InputError(f"{port} is not a port", field="--groot", valid="1 to 65534")
        self.port, self.host, self.snapshot_s = port, host, snapshot_s
        self.tree_uuid = os.urandom(16)
        self.monitor: Any = None
        self.requests = 0
        self.last_request_s: float | None = None
        self._status = b""
        self._blackboards: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._snapshot_at = 0.0
        self._zmq: Any = None
        self._ctx: Any = None
        self._rep: Any = None
        self._pub: Any = None

    # -- the run's side ----------------------------------------------------------------------
    def on_start(self, session: Any) -> None:
        root = tree_root(session)
        if root is None:
            raise RuntimeError("--groot: the session's tree root was not found")
        self.monitor = MonitorTree(root, namespace=f"/{EXCAVATOR_ID}/")
        self.start()
        self.snapshot(force=True)

    def on_tick(self, session: Any, t_s: float) -> None:
        self.snapshot()

    def on_finish(self, session: Any, summary: dict[str, Any]) -> None:
        self.snapshot(force=True)
        summary["groot"] = {"port": self.port, "requests": self.requests}

    def snapshot(self, *, force: bool = False) -> None:
        """Take the statuses (and blackboards) now, unless one was taken ``snapshot_s`` ago."""
        now = time.monotonic()
        if self.monitor is None or (not force and now - self._snapshot_at < self.snapshot_s):
            return
        self._snapshot_at = now
        status = self.monitor.status_buffer()
        boards = self.monitor.blackboards([])
        with self._lock:
            self._status, self._blackboards = status, boards

    # -- the server --------------------------------------------------------------------------
    def start(self) -> None:
        zmq = self._zmq = load_zmq()
        self._ctx = zmq.Context()
        self._rep = self._ctx.socket(zmq.REP)
        self._pub = self._ctx.socket(zmq.PUB)
        for sock in (self._rep, self._pub):
            sock.setsockopt(zmq.LINGER, 0)
        try:
            self._rep.bind(f"tcp://{self.host}:{self.port}")
            self._pub.bind(f"tcp://{self.host}:{self.port + 1}")
        except zmq.ZMQError as exc:
            self.close()
            raise InputError(
                f"cannot serve Groot2 on {self.host}:{self.port}/{self.port + 1}: {exc}",
                field="--groot",
                valid="a free port (and the one after it)",
            ) from None
        self._thread = threading.Thread(target=self._serve, name="groot2", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        zmq = self._zmq
        poller = zmq.Poller()
        poller.register(self._rep, zmq.POLLIN)
        while not self._stop.is_set():
            if not dict(poller.poll(100)):
                continue
            frames = self._rep.recv_multipart()
            self._rep.send_multipart(self.reply(frames))

    def reply(self, frames: list[bytes]) -> list[bytes]:
        """The reply frames for one request (also what the benchmark times)."""
        self.requests += 1
        self.last_request_s = time.monotonic()
        head = frames[0] if frames else b""
        if len(head) != _HEADER.size:
            return [b"error", b"wrong request size"]
        protocol, kind, _unique_id = _HEADER.unpack(head)
        if protocol != PROTOCOL_ID:
            return [b"error", f"protocol {protocol}, this publisher speaks {PROTOCOL_ID}".encode()]
        header = head + self.tree_uuid
        tag = chr(kind)
        if tag == "T":
            return [header, self.monitor.xml.encode("utf-8")]
        if tag == "S":
            with self._lock:
                return [header, self._status]
        if tag == "B":
            import msgpack

            names = [n for n in (frames[1] if len(frames) > 1 else b"").decode().split(";") if n]
            with self._lock:
                boards = dict(self._blackboards)
            chosen = {k: v for k, v in boards.items() if not names or k in names}
            return [header, msgpack.packb(chosen, use_bin_type=True)]
        if tag == "H":
            return [header, b"[]"]
        if tag in "AD":
            return [header]
        return [b"error", f"request type {tag!r} is not supported by digsite".encode()]

    @property
    def client_alive(self) -> bool:
        """Whether a client has asked for anything in the last ``HEARTBEAT_S``."""
        last = self.last_request_s
        return last is not None and time.monotonic() - last < HEARTBEAT_S

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for sock in (self._rep, self._pub):
            if sock is not None:
                sock.close(linger=0)
        self._rep = self._pub = None
        if self._ctx is not None:
            self._ctx.term()
            self._ctx = None


def free_port_pair(host: str = "127.0.0.1") -> int:
    """A port whose successor is free too, on ``host``: the publisher takes PORT (requests) and
    PORT + 1 (the event stream), as BT.CPP's Groot2Publisher does."""
    for _ in range(50):
        with socket.socket() as a:
            a.bind((host, 0))
            port = int(a.getsockname()[1])
        with socket.socket() as b:
            try:
                b.bind((host, port + 1))
                return port
            except OSError:
                continue
    raise RuntimeError(f"no two free consecutive ports on {host}")
