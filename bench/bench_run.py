"""``run_rtf``: real-time factor of whole tasks on the simulator; ``tick``: microseconds per tick
of the compiled large-scale tree (the tree's own machinery, leaves replaced by instant ones)."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import py_trees

from app.commands.plan import make_plan
from bench import Ctx, benchmark
from executive.compiler import compile_plan
from executive.runner import tick_root
from trees.clock import ManualClock
from trees.dry import DryWorld, dry_registry

ROOT = Path(__file__).resolve().parents[1]


def _run(task: Path) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = subprocess.run(
            [
                sys.executable,
                "-m",
                "app.cli",
                "run",
                str(task),
                "--out",
                f"{tmp}/run",
                "--json",
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        wall = time.perf_counter() - t0
    summary = json.loads(res.stdout)
    return {
        "sim_s": summary["sim_time_s"],
        "wall_s": summary["wall_time_s"],
        "process_s": wall,
        "status": summary["status"],
    }


@benchmark("run_rtf")
def run_rtf(ctx: Ctx) -> dict[str, Any]:
    tasks = (
        [ROOT / "tests/executive/data/tiny_pile.yaml"]
        if ctx.quick
        else [ROOT / "examples/paper_pile.yaml", ROOT / "examples/paper_trench.yaml"]
    )
    out: dict[str, Any] = {}
    rtfs = []
    for task in tasks:
        r = _run(task)
        rtf = r["sim_s"] / r["wall_s"]
        rtfs.append(rtf)
        out[task.stem] = {
            "rtf": round(rtf, 1),
            "sim_s": r["sim_s"],
            "wall_s": round(r["wall_s"], 2),
            "status": r["status"],
        }
    rtfs.sort()
    return {
        "median_s": sorted(v["wall_s"] for v in out.values())[len(out) // 2],
        "rtf": rtfs[len(rtfs) // 2],
        "goal_rtf": 100,
        "tasks": out,
    }


@benchmark("tick")
def tick(ctx: Ctx) -> dict[str, Any]:
    plan = make_plan(str(ROOT / "examples/paper_large_pile.yaml"), None, [])
    world = DryWorld(
        route_points={rp.index: [s.id for s in rp.subtasks] for rp in plan.route_points}, cycles=3
    )
    root = compile_plan(plan, registry=dry_registry(world))
    clock = ManualClock()
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(clock=clock, context=None)
    nodes = sum(1 for _ in root.iterate())
    ticks = ctx.repeats(3000, 300)

    samples = []
    for _ in range(ticks):
        t0 = time.perf_counter()
        tick_root(tree)
        samples.append(time.perf_counter() - t0)
        clock.advance(0.1)
        if root.status != py_trees.common.Status.RUNNING:
            break
    samples.sort()
    med = samples[len(samples) // 2]
    return {
        "median_s": med,
        "us_per_tick": med * 1e6,
        "p99_us": samples[int(0.99 * (len(samples) - 1))] * 1e6,
        "ticks": len(samples),
        "tree_nodes": nodes,
    }
