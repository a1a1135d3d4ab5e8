"""Every kind of damage to a run's journal is a clear refusal of ``digsite run --resume`` (issue
13): exit 2, no traceback, the damaged file named and what is wrong with it, and the newest intact
checkpoint suggested. The run under test ended but lost its report, so an undamaged journal would
resume (and write the report): a refusal can only come from the damage."""

from __future__ import annotations

import json
import random
import shutil
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.executive.run_helpers import tiny_pile
from tests.robust.campaign import run_cli


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("journal")
    task = tiny_pile(d, at_route_point=True)
    out = d / "run"
    res = subprocess.run(
        [sys.executable, "-m", "app.cli", "run", str(task), "--out", str(out), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    (out / "summary.json").unlink()  # the report is lost: resume would complete it
    return out


def _sql(*statements: str) -> Callable[[Path], None]:
    def damage(run: Path) -> None:
        with sqlite3.connect(run / "journal.sqlite") as db:
            for s in statements:
                db.execute(s)

    return damage


def _garbage(*names: str, size: int | None = None) -> Callable[[Path], None]:
    def damage(run: Path) -> None:
        rng = random.Random(5)
        for name in names:
            p = run / name
            n = size if size is not None else max(p.stat().st_size if p.exists() else 0, 4096)
            p.write_bytes(rng.randbytes(n))

    return damage


def _truncate(run: Path) -> None:
    p = run / "journal.sqlite"
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _corrupt_page(run: Path) -> None:
    p = run / "journal.sqlite"
    data = bytearray(p.read_bytes())
    page = 4096
    data[2 * page + 8 : 3 * page] = random.Random(9).randbytes(page - 8)
    p.write_bytes(bytes(data))


def _journal_dir(run: Path) -> None:
    (run / "journal.sqlite").unlink()
    (run / "journal.sqlite").mkdir()


def _flip_checkpoint(run: Path) -> None:
    newest = sorted((run / "checkpoints").glob("*.ckpt"))[-1]
    data = bytearray(newest.read_bytes())
    data[len(data) // 2] ^= 0xFF
    newest.write_bytes(bytes(data))


def _drop_checkpoint(run: Path) -> None:
    sorted((run / "checkpoints").glob("*.ckpt"))[-1].unlink()


def _meta(key: str, value: str) -> Callable[[Path], None]:
    return _sql(f"UPDATE meta SET value = '{value}' WHERE key = '{key}'")


def _config(**changes: object) -> Callable[[Path], None]:
    def damage(run: Path) -> None:
        with sqlite3.connect(run / "journal.sqlite") as db:
            (raw,) = db.execute("SELECT value FROM meta WHERE key = 'config'").fetchone()
            config = json.loads(raw) | changes
            db.execute("UPDATE meta SET value = ? WHERE key = 'config'", (json.dumps(config),))

    return damage


DAMAGE: dict[str, tuple[Callable[[Path], None], list[str]]] = {
    "garbage-over-database": (_garbage("journal.sqlite"), ["journal.sqlite", "damaged"]),
    "garbage-over-database-and-wal": (
        _garbage("journal.sqlite", "journal.sqlite-wal"),
        ["journal.sqlite", "damaged"],
    ),
    "truncated": (_truncate, ["journal.sqlite", "damaged"]),
    "empty-file": (_garbage("journal.sqlite", size=0), ["journal.sqlite", "missing"]),
    "corrupt-page": (_corrupt_page, ["journal.sqlite", "damaged"]),
    "a-directory": (_journal_dir, ["journal.sqlite"]),
    "table-dropped": (_sql("DROP TABLE checkpoints"), ["journal.sqlite", "checkpoints"]),
    "junk-config-row": (_meta("config", '{"junk": 1}'), ["journal.sqlite", "config."]),
    "config-not-a-mapping": (_meta("config", "[1, 2]"), ["journal.sqlite", "config"]),
    "meta-not-json": (_meta("fingerprint", "{{{"), ["journal.sqlite", "damaged"]),
    "version-removed": (_sql("DELETE FROM meta WHERE key = 'version'"), ["version"]),
    "task-text-removed": (_sql("DELETE FROM meta WHERE key = 'task_text'"), ["task_text"]),
    "config-seed-negative": (_config(seed=-5), ["config.seed"]),
    "config-resolution-zero": (_config(resolution_m=0.0), ["config.resolution_m"]),
    "config-backend": (_config(backend="warp"), ["config.backend"]),
    "config-seed-a-bool": (_config(seed=True), ["config.seed"]),
    "checkpoint-file-damaged": (_flip_checkpoint, ["checkpoint", "damaged", "last good"]),
    "checkpoint-file-missing": (_drop_checkpoint, ["checkpoint", "missing", "last good"]),
    "checkpoints-dir-missing": (
        lambda run: shutil.rmtree(run / "checkpoints"),
        ["checkpoints", "missing"],
    ),
    "checkpoint-row-escapes": (
        _sql("UPDATE checkpoints SET file = '../../../../etc/passwd'"),
        ["passwd", "damaged"],
    ),
    "checkpoint-state-junk": (_sql("UPDATE checkpoints SET state = '[1]'"), ["state"]),
    "checkpoint-state-not-json": (_sql("UPDATE checkpoints SET state = 'x'"), ["damaged"]),
}


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_damage_is_a_clear_refusal(kind: str, finished_run: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    damage, expect = DAMAGE[kind]
    damage(run)
    outcome = run_cli(["run", "--resume", str(run)], tmp_path / "unrelated")
    assert not outcome.problems(expect=expect), outcome.problems(expect=expect)
    assert not (run / "summary.json").exists()  # nothing was resumed


def test_an_intact_copy_resumes(finished_run: Path, tmp_path: Path) -> None:
    """The control: the same copy, undamaged, completes its report (WAL checkpointed at each
    sub-task end, so a copy of the directory is consistent)."""
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    outcome = run_cli(["run", "--resume", str(run), "--json"], tmp_path / "unrelated")
    assert outcome.code == 0 and outcome.traceback is None, outcome
    assert json.loads((run / "summary.json").read_text())["status"] == "SUCCESS"
