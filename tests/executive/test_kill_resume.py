"""Kill -9 at seeded random instants of a run and of its resume (issue 13): whatever the instant
(before the run directory exists, while its journal is being made, mid-run, after the journal's
end but before the report, after everything), finishing it -- by resuming, or by starting again
where nothing was left -- gives the uninterrupted result exactly, with a complete report."""

from __future__ import annotations

import json
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.executive.run_helpers import tiny_pile

SEED = 13
KILLS = 10
COMPARED = (
    "status",
    "sim_time_s",
    "terrain_digest",
    "cycles",
    "volume_removed_m3",
    "coverage",
    "mean_fill_ratio",
    "subtasks_done",
    "regions_meeting_end_condition",
    "base_travel_m",
    "soil_budget_relative_error",
    "max_residual_m",
)
REPORT = (
    "plan.json",
    "tree.xml",
    "journal.sqlite",
    "plan.png",
    "terrain_before.png",
    "terrain_after.png",
    "fill.png",
    "kpis.json",
    "summary.json",
)


def _task(directory: Path) -> Path:
    """Two sector sub-tasks at one route point: a checkpoint mid-run, about 3 s of CPU."""
    path = tiny_pile(directory, name="two.yaml", at_route_point=True)
    text = path.read_text().replace("kind: pile", "kind: large_pile")
    path.write_text(text + "sectors_per_route_point: 2\n")
    return path


def _cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", *args, "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _ended(journal: Path) -> bool:
    try:
        with sqlite3.connect(f"file:{journal}?mode=ro", uri=True, timeout=0.05) as db:
            q = "SELECT COUNT(*) FROM events WHERE kind='run' AND status IN ('SUCCESS','FAILURE')"
            return db.execute(q).fetchone()[0] > 0
    except sqlite3.Error:
        return False


def _kill(proc: subprocess.Popen[str], *, after_s: float | None, out: Path, when: str) -> None:
    """SIGKILL ``proc`` at the event ``when`` names: ``after_s`` seconds after its start
    ("time") or after its run directory appeared ("running"), while its journal is being made,
    or just after the journal records the run's end."""
    deadline = time.monotonic() + 120.0
    start = time.monotonic()
    while proc.poll() is None and time.monotonic() < deadline:
        if when == "running" and not (out / "journal.sqlite").exists():
            start = time.monotonic()  # the clock starts when the run directory appears
        elif when in ("time", "running") and time.monotonic() - start >= (after_s or 0.0):
            break
        if when == "journal-creation" and any(out.parent.glob(f".{out.name}.partial-*/journal*")):
            break
        if (
            when == "after-end"
            and (out / "journal.sqlite").exists()
            and _ended(out / "journal.sqlite")
        ):
            break
        time.sleep(0.002)
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    proc.wait()


def _phase(out: Path) -> str:
    if not (out / "journal.sqlite").exists():
        return "no run directory"
    if (out / "summary.json").exists():
        return "complete"
    return "ended, no report" if _ended(out / "journal.sqlite") else "mid-run"


def _finish(task: Path, out: Path) -> dict:
    """Finish a killed run as a user would: resume it, or start it again if nothing is left."""
    if (out / "journal.sqlite").exists():
        proc = _cli("run", "--resume", str(out))
    else:
        proc = _cli("run", str(task), "--seed", "3", "--out", str(out))
    _, err = proc.communicate(timeout=300)
    assert "Traceback" not in err, err
    if proc.returncode == 2:  # nothing to resume: the report was already complete
        assert "already ended" in err and "report is complete" in err, err
    else:
        assert proc.returncode == 0, err
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("kill-ref")
    task = _task(d)
    out = d / "run"
    proc = _cli("run", str(task), "--seed", "3", "--out", str(out))
    t0 = time.monotonic()
    while proc.poll() is None and not (out / "journal.sqlite").exists():
        time.sleep(0.005)
    t_dir = time.monotonic()
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    # the start-up (imports, planning) and the run proper, in wall seconds on this machine now
    return (
        task,
        json.loads((out / "summary.json").read_text()),
        (t_dir - t0, time.monotonic() - t_dir),
    )


@pytest.mark.timeout(900)  # about 40 s of CPU in some 25 processes; slow on a loaded machine
def test_kill_9_at_random_instants_then_resume_gives_the_same_result(reference, tmp_path):
    task, ref, (startup_s, running_s) = reference
    rng = random.Random(SEED)
    whens = ["time", "journal-creation", "after-end"] + ["running"] * (KILLS - 3)
    phases = []
    for k, when in enumerate(whens):
        out = tmp_path / f"run{k}"
        proc = _cli("run", str(task), "--seed", "3", "--out", str(out))
        after = rng.uniform(0.0, startup_s) if when == "time" else rng.uniform(0.0, running_s)
        _kill(proc, after_s=after, out=out, when=when)
        phases.append(_phase(out))
        if k % 2 == 1 and phases[-1] == "mid-run":  # kill its resume too, after its start-up
            resume = _cli("run", "--resume", str(out))
            after = startup_s + rng.uniform(0.0, running_s)
            _kill(resume, after_s=after, out=out, when="time")
            phases[-1] += " + resume killed"
        summary = _finish(task, out)
        assert {f: summary[f] for f in COMPARED} == {f: ref[f] for f in COMPARED}, (when, k)
        for name in REPORT:
            assert (out / name).stat().st_size > 0, (k, name)
        assert summary["wall_time_s"] > 0
        assert not list(tmp_path.glob(f".run{k}.partial-*")), "a killed start's leftovers stay"
    print("kill phases:", phases)
    assert any(p.startswith("mid-run") for p in phases), phases
