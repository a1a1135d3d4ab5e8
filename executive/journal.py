"""The run journal: one SQLite file per run that records every sub-task and primitive outcome
and a world checkpoint at each completed sub-task, so a killed run resumes where it stopped.

Durability: WAL mode with ``synchronous=FULL``; a checkpoint file is written to a temporary name,
fsync'd and renamed before its row is committed, so after a SIGKILL the newest committed
checkpoint row always points at a complete file.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sqlite3
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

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


TABLES = ("checkpoints", "events", "meta", "subtasks")
_F = TypeVar("_F", bound=Callable[..., Any])


def _guarded(method: _F) -> _F:
    """SQLite and JSON failures of a damaged journal become a ``JournalError`` naming it."""

    @functools.wraps(method)
    def wrapper(self: Journal, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except sqlite3.DatabaseError as exc:
            raise self.damaged(f"SQLite says: {exc}") from None
        except (ValueError, TypeError, KeyError) as exc:  # JSON or a column of the wrong type
            raise self.damaged(f"unreadable entry ({type(exc).__name__}: {exc})") from None

    return wrapper  # type: ignore[return-value]


class Journal:
    """Append-only record of a run in ``run_dir/journal.sqlite``.

    Opening an existing journal runs ``PRAGMA integrity_check`` and checks its tables; any
    damage then or later is a ``JournalError`` that names the file, says what is wrong and
    which checkpoint is the newest intact one.
    """

    def __init__(self, run_dir: str | Path, *, create: bool) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / "journal.sqlite"
        if not create and not self.path.is_file():
            raise JournalError(f"{self.path}: no journal to resume (is this a run directory?)")
        if not create and not (self.run_dir / "checkpoints").is_dir():
            raise JournalError(f"{self.run_dir / 'checkpoints'}: missing; not a whole run")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "checkpoints").mkdir(exist_ok=True)
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None)
        except sqlite3.Error as exc:
            raise JournalError(f"{self.path}: cannot open: {exc}") from None
        self._open(create)

    @_guarded
    def _open(self, create: bool) -> None:
        if not create:
            result = [r[0] for r in self.db.execute("PRAGMA integrity_check(20)")]
            if result != ["ok"]:
                raise self.damaged("integrity check failed: " + "; ".join(map(str, result[:3])))
            found = {
                r[0] for r in self.db.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
            missing = [t for t in TABLES if t not in found]
            if missing:
                raise self.damaged(f"table(s) {', '.join(missing)} missing")
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        if create:
            self.db.executescript(SCHEMA)

    def damaged(self, what: str) -> JournalError:
        """The refusal for a damaged journal, naming the newest intact checkpoint file."""
        return JournalError(
            f"{self.path}: damaged journal: {what}. {self._last_good_hint()}"
            " Restore journal.sqlite (and journal.sqlite-wal) from a copy to resume, or start a"
            " new run with another --out"
        )

    def _last_good_hint(self) -> str:
        files = sorted((self.run_dir / "checkpoints").glob("*.ckpt"), reverse=True)
        for path in files:
            if zipfile.is_zipfile(path):  # a checkpoint is an .npz archive
                return f"The newest intact checkpoint file is {path}."
        return "No intact checkpoint file is left."

    # -- meta ------------------------------------------------------------------------------
    @_guarded
    def set_meta(self, **values: Any) -> None:
        with self._tx():
            for k, v in values.items():
                self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (k, json.dumps(v)))

    @_guarded
    def meta(self) -> dict[str, Any]:
        return {str(k): json.loads(v) for k, v in self.db.execute("SELECT key, value FROM meta")}

    # -- events ----------------------------------------------------------------------------
    @_guarded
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

    @_guarded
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
    @_guarded
    def subtask_started(self, subtask: str, route_point: int, sim_time_s: float) -> None:
        with self._tx():
            self.db.execute(
                "INSERT INTO subtasks(id, route_point, status, started_s)"
                " VALUES (?, ?, 'running', ?) ON CONFLICT(id) DO UPDATE SET status='running'",
                (subtask, route_point, sim_time_s),
            )
            self.event(sim_time_s, "subtask", subtask=subtask, status="started")

    @_guarded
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

    @_guarded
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
    @_guarded
    def checkpoint(
        self,
        subtask: str,
        sim_time_s: float,
        write: Callable[[Path], None],
        state: dict[str, Any],
        *,
        meta: dict[str, Any] | None = None,
        run_event: dict[str, Any] | None = None,
    ) -> Checkpoint:
        """Write a world checkpoint with ``write(path)`` atomically, then commit its row, with
        ``meta`` entries and a ``run`` event (the run's end) in the same transaction; then copy
        the WAL into the database, so a copy of the run directory is consistent."""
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
            if meta:
                self.set_meta(**meta)
            if run_event is not None:
                self.event(sim_time_s, "run", **run_event)
        self.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        return Checkpoint(seq, subtask, sim_time_s, final, state)

    @_guarded
    def last_checkpoint(self) -> Checkpoint | None:
        row = self.db.execute(
            "SELECT seq, subtask, sim_time_s, file, sha256, state FROM checkpoints"
            " ORDER BY seq DESC LIMIT 1"
        ).fetchone()
        if row is None:
            return None
        path = self.run_dir / "checkpoints" / str(row[3])
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != row[4]:
            raise JournalError(
                f"{path}: checkpoint {row[0]} is missing or damaged. {self._last_good_row(row[0])}"
            )
        state = json.loads(row[5])
        if not isinstance(state, dict):
            raise self.damaged(f"checkpoint {row[0]}'s state is not a mapping")
        return Checkpoint(row[0], row[1], row[2], path, state)

    def _last_good_row(self, bad_seq: int) -> str:
        rows = self.db.execute(
            "SELECT seq, subtask, file, sha256 FROM checkpoints WHERE seq < ? ORDER BY seq DESC",
            (bad_seq,),
        )
        for seq, subtask, name, digest in rows:
            path = self.run_dir / "checkpoints" / str(name)
            if path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == digest:
                return (
                    f"The last good checkpoint is {seq} ({path}, after sub-task {subtask}); "
                    "restore the damaged file from a copy to resume"
                )
        return "No earlier checkpoint is intact; start a new run"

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
