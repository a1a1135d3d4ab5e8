"""An author's tree in BT.CPP's own vocabulary (Script, ScriptCondition, IfThenElse, a
``_onSuccess`` counter, SetBlackboard with ``output_key`` as the entry's name) runs a task in
the simulator to SUCCESS. The tree ends with ``ScriptCondition cycles > 0``, so the run only
succeeds if the scripts really counted the dumps."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TREE = ROOT / "examples" / "trees" / "scripted_pile.xml"
TASK = ROOT / "tests" / "executive" / "data" / "tiny_pile.yaml"  # the cheapest pile (~20 s)


def test_the_scripted_tree_validates():
    res = subprocess.run(
        [sys.executable, "-m", "app.cli", "trees", "validate", str(TREE)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert "ScriptedPile" in res.stdout and res.stderr == ""


def test_the_scripted_tree_runs_a_pile_to_success(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "run",
            str(TASK),
            "--tree",
            str(TREE),
            "--seed",
            "3",
            "--out",
            str(tmp_path / "run"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["status"] == "SUCCESS"
    assert summary["regions_meeting_end_condition"] == summary["subtasks"] > 0
    assert summary["cycles"] > 0
