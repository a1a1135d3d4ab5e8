"""``task_kinds``: the design-surface task kinds' examples run to the end on the simulator:
status, simulated and wall time, the share of the task area within its tolerance of the design
surface, the soil budget error (issue 11's targets for the new kinds)."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench import Ctx, benchmark

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {
    "pit": ROOT / "examples/pit.yaml",
    "grade": ROOT / "examples/grade_pad.yaml",
    "backfill": ROOT / "examples/backfill_trench.yaml",
}


def _run(task: Path, seed: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "app.cli", "run", str(task), "--out", f"{tmp}/run"]
        res = subprocess.run(
            [*cmd, "--json", "--seed", str(seed)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            check=False,
        )
    if res.returncode not in (0, 1) or not res.stdout.strip():
        raise RuntimeError(f"digsite run {task} failed: {res.stderr[-2000:]}")
    s = json.loads(res.stdout)
    return {
        "status": s["status"],
        "sim_s": round(s["sim_time_s"], 1),
        "wall_s": round(s["wall_time_s"], 1),
        "cycles": s["cycles"],
        "within_tolerance": round(s["within_tolerance"], 3),
        "tolerance_m": s["tolerance_m"],
        "above_tolerance": round(s.get("above_tolerance", 0.0), 3),
        "below_tolerance": round(s.get("below_tolerance", 0.0), 3),
        "design_rms_m": round(s.get("design_rms_m", 0.0), 3),
        "soil_budget_relative_error": s["soil_budget_relative_error"],
    }


@benchmark("task_kinds")
def task_kinds(ctx: Ctx) -> dict[str, Any]:
    seeds = [0] if ctx.quick else [0, 1, 2]
    out: dict[str, Any] = {}
    walls = []
    for name, path in EXAMPLES.items():
        runs = [_run(path, seed) for seed in seeds]
        walls += [r["wall_s"] for r in runs]
        out[name] = runs if len(runs) > 1 else runs[0]
    walls.sort()
    return {"median_s": walls[len(walls) // 2], "kinds": out}
