"""`digsite run` end to end on the simulator: a small task finishes, an authored XML tree runs
it too, and a run killed with SIGKILL resumes from its journal to the same final result."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

TASK = Path(__file__).with_name("data") / "tiny_pile.yaml"
TREE = Path(__file__).resolve().parents[2] / "trees" / "library" / "pile.xml"


def digsite(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted run of the tiny pile (seed 3)."""
    out = tmp_path_factory.mktemp("ref") / "run"
    res = digsite("run", str(TASK), "--seed", "3", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout), out


def test_task_finishes_with_the_end_condition_everywhere(reference):
    summary, out = reference
    assert summary["status"] == "SUCCESS"
    assert summary["coverage"] >= 0.98
    assert summary["regions_meeting_end_condition"] == summary["subtasks"]
    assert summary["mean_fill_ratio"] > 0 and summary["cycles"] > 0
    # the machine's limit over the median cycle: below 1 (no cycle beats the kinematic bound)
    phases = summary["cycle_phases_median_s"]
    assert 0 < summary["cycle_efficiency"] < 1
    assert summary["cycle_limit_s"] < summary["median_cycle_s"]
    assert phases["dig"] > 0 and phases["transfer"] > 0
    assert abs(summary["soil_budget_relative_error"]) < 1e-9
    for name in (
        "plan.json",
        "tree.xml",
        "journal.sqlite",
        "terrain_before.png",
        "terrain_after.png",
        "plan.png",
        "fill.png",
        "kpis.json",
    ):
        assert (out / name).stat().st_size > 0, name


def test_same_seed_same_result(reference, tmp_path):
    res = digsite("run", str(TASK), "--seed", "3", "--out", str(tmp_path / "again"), "--json")
    assert json.loads(res.stdout)["terrain_digest"] == reference[0]["terrain_digest"]


def _checkpoints(journal: Path) -> int:
    try:
        with sqlite3.connect(journal) as db:
            return int(db.execute("SELECT COUNT(*) FROM checkpoints").fetchone()[0])
    except sqlite3.Error:
        return 0


def test_sigkill_then_resume_gives_the_same_result(reference, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "run",
            str(TASK),
            "--seed",
            "3",
            "--out",
            str(out),
            "--no-progress",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 240
    while _checkpoints(out / "journal.sqlite") < 1:
        assert proc.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    res = digsite("run", "--resume", str(out), "--json")
    assert res.returncode == 0, res.stderr
    resumed = json.loads(res.stdout)
    assert resumed["resumed"] and resumed["status"] == "SUCCESS"
    assert resumed["terrain_digest"] == reference[0]["terrain_digest"]
    with sqlite3.connect(out / "journal.sqlite") as db:
        done = [
            r[0]
            for r in db.execute(
                "SELECT subtask FROM events WHERE kind='subtask' AND status='done' ORDER BY id"
            )
        ]
    assert sorted(done) == sorted(set(done)) == ["rp0/s0", "rp1/s0"]  # none twice, none skipped


def test_resume_refuses_a_finished_run(reference):
    res = digsite("run", "--resume", str(reference[1]))
    assert res.returncode == 2 and "already ended" in res.stderr and "Traceback" not in res.stderr


def test_authored_tree_runs_the_task(tmp_path):
    res = digsite(
        "run",
        str(TASK),
        "--tree",
        str(TREE),
        "--seed",
        "3",
        "--out",
        str(tmp_path / "xml"),
        "--json",
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["status"] == "SUCCESS" and summary["coverage"] >= 0.98


def test_bad_tree_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text('<root BTCPP_format="4"><BehaviorTree ID="T"><Dgi/></BehaviorTree></root>')
    res = digsite("run", str(TASK), "--tree", str(bad), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "Dgi" in res.stderr and "Traceback" not in res.stderr
