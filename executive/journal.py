"""The run journal: one SQLite file per run that records every sub-task and primitive outcome
and a world checkpoint at each completed sub-task, so a killed run resumes where it stopped.

Durability: WAL mode with ``synchronous=FULL``; a checkpoint file is written to a temporary name,
fsync'd and renamed before its row is committed, so after a SIGKILL the newest committed
checkpoint row always points at a complete file.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from base.errors import DigsiteError

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS events(
    id INTEGER PRIMARY KEY, sim_time_s REAL NOT NULL, wall_time_s REAL NOT NULL,
    kind TEXT NOT NULL, subtask TEXT, name TEXT, status TEXT, reason TEXT, data TEXT);
CREATE TABLE IF NOT EXISTS subtasks(
    id TEXT PRIMARY KEY, route_point INTEGER NOT NULL, status TEXT NOT NULL,
    started_s REAL, finished_s REAL, cycles INTEGER NOT NULL DEFAULT 0, data TEXT);
CREATE TABLE IF NOT EXISTS checkpoints(
    seq INTEGER PRIMARY KEY, subtask TEXT NOT NULL, sim_time_s REAL NOT NULL,
    file TEXT NOT NULL, sha256 TEXT NOT NULL, state TEXT NOT NULL);
"""


class JournalError(DigsiteError):
    """A journal that cannot be opened or resumed (missing, from another task, damaged)."""

    exit_code = 2


@dataclass(frozen=True)
class Checkpoint:
    seq: int
    subtask: str
    sim_time_s: float
    path: Path
    state: dict[str, Any]


class Journal:
    """Append-only record of a run in ``run_dir/journal.sqlite``."""

    def __init__(self, run_dir: str | Path, *, create: bool) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / "journal.sqlite"
        if not create and not self.path.exists():
            raise JournalError(f"{self.path}: no journal to resume (is this a run directory?)")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "checkpoints").mkdir(exist_ok=True)
        self.db = sqlite3.connect(self.path, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        self.db.executescript(SCHEMA)

    # -- meta ------------------------------------------------------------------------------
    def set_meta(self, **values: Any) -> None:
        with self._tx():
            for k, v in values.items():
                self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (k, json.dumps(v)))

    def meta(self) -> dict[str, Any]:
        return {k: json.loads(v) for k, v in self.db.execute("SELECT key, value FROM meta")}

    # -- events ----------------------------------------------------------------------------
    def event(
        self,
        sim_time_s: float,
        kind: str,
        *,
        subtask: str | None = None,
        name: str | None = None,
        status: str | None = None,
        reason: str | None = None,
        data: dict[str, Any] | None = None,
    ) -> None:
        self.db.execute(
            "INSERT INTO events(sim_time_s, wall_time_s, kind, subtask, name, status, reason, data)"
            " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (
                sim_time_s,
                time.time(),
                kind,
                subtask,
                name,
                status,
                reason,
                json.dumps(data) if data is not None else None,
            ),
        )

    def events(self, kind: str | None = None) -> list[dict[str, Any]]:
        sql = "SELECT sim_time_s, kind, subtask, name, status, reason, data FROM events"
        rows = self.db.execute(
            sql + (" WHERE kind = ?" if kind else "") + " ORDER BY id", (kind,) if kind else ()
        )
        keys = ("sim_time_s", "kind", "subtask", "name", "status", "reason", "data")
        out = []
        for row in rows:
            d = dict(zip(keys, row, strict=True))
            d["data"] = json.loads(d["data"]) if d["data"] else None
            out.append(d)
        return out

    # -- sub-tasks -------------------------------------------------------------------------
    def subtask_started(self, subtask: str, route_point: int, sim_time_s: float) -> None:
        with self._tx():
            self.db.execute(
                "INSERT INTO subtasks(id, route_point, status, started_s)"
                " VALUES (?, ?, 'running', ?) ON CONFLICT(id) DO UPDATE SET status='running'",
                (subtask, route_point, sim_time_s),
            )
            self.event(sim_time_s, "subtask", subtask=subtask, status="started")

    def subtask_finished(
        self,
        subtask: str,
        sim_time_s: float,
        status: str,
        *,
        cycles: int,
        data: dict[str, Any] | None = None,
        reason: str | None = None,
    ) -> None:
        with self._tx():
            self.db.execute(
                "UPDATE subtasks SET status=?, finished_s=?, cycles=?, data=? WHERE id=?",
                (status, sim_time_s, cycles, json.dumps(data or {}), subtask),
            )
            self.event(
                sim_time_s, "subtask", subtask=subtask, status=status, reason=reason, data=data
            )

    def subtasks(self) -> dict[str, dict[str, Any]]:
        rows = self.db.execute(
            "SELECT id, route_point, status, started_s, finished_s, cycles, data FROM subtasks"
        )
        return {
            r[0]: {
                "route_point": r[1],
                "status": r[2],
                "started_s": r[3],
                "finished_s": r[4],
                "cycles": r[5],
                "data": json.loads(r[6]) if r[6] else {},
            }
            for r in rows
        }

    # -- checkpoints -----------------------------------------------------------------------
    def checkpoint(
        self, subtask: str, sim_time_s: float, write: Callable[[Path], None], state: dict[str, Any]
    ) -> Checkpoint:
        """Write a world checkpoint with ``write(path)`` atomically, then commit its row."""
        seq = 1 + (self.db.execute("SELECT COALESCE(MAX(seq), 0) FROM checkpoints").fetchone()[0])
        final = self.run_dir / "checkpoints" / f"{seq:05d}.ckpt"
        tmp = final.with_suffix(".tmp")
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
            digest = hashlib.sha256(fh.read()).hexdigest()
        os.replace(tmp, final)
        with self._tx():
            self.db.execute(
                "INSERT INTO checkpoints VALUES (?, ?, ?, ?, ?, ?)",
                (seq, subtask, sim_time_s, final.name, digest, json.dumps(state)),
            )
            self.event(sim_time_s, "checkpoint", subtask=subtask, data={"seq": seq})
        return Checkpoint(seq, subtask, sim_time_s, final, state)

    def last_checkpoint(self) -> Checkpoint | None:
        row = self.db.execute(
            "SELECT seq, subtask, sim_time_s, file, sha256, state FROM checkpoints"
            " ORDER BY seq DESC LIMIT 1"
        ).fetchone()
        if row is None:
            return None
        path = self.run_dir / "checkpoints" / row[3]
        if not path.exists() or hashlib.sha256(path.read_bytes()).hexdigest() != row[4]:
            raise JournalError(f"{path}: checkpoint {row[0]} is missing or damaged")
        return Checkpoint(row[0], row[1], row[2], path, json.loads(row[5]))

    def close(self) -> None:
        self.db.close()

    # -- plumbing --------------------------------------------------------------------------
    def _tx(self) -> _Tx:
        return _Tx(self.db)


class _Tx:
    """BEGIN/COMMIT around a block; nested use joins the outer transaction."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db
        self.outer = False

    def __enter__(self) -> None:
        self.outer = not self.db.in_transaction
        if self.outer:
            self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, *_: object) -> None:
        if self.outer:
            self.db.execute("ROLLBACK" if exc_type else "COMMIT")
