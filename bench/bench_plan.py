"""``plan``: the high-level task planner on the paper's 36 x 22.5 m large-scale pile."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bench import Ctx, benchmark
from executive.kinds import load_task
from executive.planner import plan_task
from skills.catalogue import get_machine

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@benchmark("plan")
def plan_large_pile(ctx: Ctx) -> dict[str, Any]:
    task = load_task(EXAMPLES / "paper_large_pile.yaml")
    model = get_machine(task.machine)
    cold = Ctx.time(lambda: plan_task(task, get_machine(task.machine)), ctx.repeats(5, 2), warmup=0)
    warm = Ctx.time(lambda: plan_task(task, model), ctx.repeats(200, 10))
    plan = plan_task(task, model)
    return {
        **warm,
        "cold_median_s": cold["median_s"],
        "route_points": len(plan.route_points),
        "subtasks": len(plan.subtasks),
        "goal_median_s": 0.010,
    }
