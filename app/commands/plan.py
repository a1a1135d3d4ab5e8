"""``digsite plan TASK.yaml``: the high-level task planner on its own."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from rich.console import Console
from rich.table import Table

from app.commands.common import add_machine_options
from base.plan import Plan
from executive.compiler import export_tree_xml
from executive.kinds import load_task
from executive.outputs import IMAGE_SUFFIXES, OutputError, atomic_output, check_output_file
from executive.planner import plan_task
from executive.plotting import plot_plan
from executive.team import Share, divide_plan, shares_by_subtask
from skills.catalogue import get_machine


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="divide a task into route points and sub-task regions",
        description="Run the high-level task planner (paper section 3) on a task file.",
    )
    p.add_argument("task", metavar="TASK.yaml")
    add_machine_options(p)
    p.add_argument("--json", action="store_true", help="print only the plan JSON on stdout")
    p.add_argument("-o", "--output", metavar="plan.json", help="write the plan JSON to a file")
    p.add_argument("--plot", metavar="plan.png", help="draw the plan's top view to a PNG")
    p.add_argument(
        "--team",
        metavar="EXC1,EXC2,...",
        help="divide the task between these excavators (executive/team.py): print each share; "
        "--plot colours the regions by share",
    )
    p.add_argument(
        "--tree-xml",
        metavar="out.xml",
        help="export the compiled behaviour tree as BehaviorTree.CPP v4 XML",
    )
    p.set_defaults(func=run)


def make_plan(task_path: str, machine: str | None, machine_dirs: list[str]) -> Plan:
    task = load_task(task_path, machine=machine)
    model = get_machine(
        task.machine,
        machine_dirs,
        file=None if machine else task_path,
        field="--machine" if machine else "machine",
        line=None if machine else task.field_lines.get("machine"),
    )
    return plan_task(task, model)


def _check_outputs(args: argparse.Namespace) -> None:
    """Every output path is checked before planning, and no two name the same file."""
    wanted = [
        (args.output, "--output", None),
        (args.plot, "--plot", IMAGE_SUFFIXES),
        (args.tree_xml, "--tree-xml", (".xml",)),
    ]
    seen: dict[Path, str] = {}
    for path, field, suffixes in wanted:
        if path is None:
            continue
        p = check_output_file(path, field, suffixes=suffixes).resolve()
        if p == Path(args.task).resolve():
            raise OutputError("would overwrite the task file", file=path, field=field)
        if p in seen:
            raise OutputError(f"is also given to {seen[p]}", file=path, field=field)
        seen[p] = field


def run(args: argparse.Namespace) -> int:
    _check_outputs(args)
    plan = make_plan(args.task, args.machine, args.machines)
    shares = divide_plan(plan, [e.strip() for e in args.team.split(",")]) if args.team else ()
    with contextlib.ExitStack() as stack:  # every output renamed into place only if all succeed
        if args.output:
            tmp = stack.enter_context(atomic_output(args.output))
            tmp.write_text(plan.to_json() + "\n", encoding="utf-8")
        if args.plot:
            by_subtask = shares_by_subtask(shares) if shares else None
            plot_plan(plan, stack.enter_context(atomic_output(args.plot)), shares=by_subtask)
        if args.tree_xml:
            export_tree_xml(plan, stack.enter_context(atomic_output(args.tree_xml)))
    if args.json:
        sys.stdout.write(plan.to_json() + "\n")
    else:
        print_table(plan)
        if shares:
            print_shares(shares)
    return 0


def print_shares(shares: Sequence[Share]) -> None:
    table = Table(title="the task's division between the team")
    for col in ("excavator", "route points", "sub-tasks", "volume [m3]"):
        table.add_column(col)
    for s in shares:
        table.add_row(
            s.excavator,
            f"{s.route_points[0]}..{s.route_points[-1]}",
            str(len(s.subtask_ids)),
            f"{s.volume_m3:.1f}",
        )
    Console().print(table)


def print_table(plan: Plan) -> None:
    console = Console()
    t = plan.task
    p = plan.parameters
    console.print(
        f"[bold]{t.name}[/bold]: {t.kind}"
        + (f" (requested {t.requested_kind})" if t.kind != t.requested_kind else "")
        + f" with {plan.machine}; zone {t.length_m:g} x {t.width_m:g} m, "
        f"{t.top_height_m:g} -> {t.target_height_m:g} m"
    )
    console.print(
        f"d = {p['d_m']:.2f} m, r_min = {p['r_min_m']:g} m, r_max = {p['r_max_m']:g} m, "
        f"r_o = {p['r_o_m']:g} m, q = {p['q_m']:.2f} m; {len(plan.route_points)} route "
        f"points, {len(plan.subtasks)} sub-tasks"
    )
    for note in plan.notes:
        console.print(f"[yellow]note:[/yellow] {note}")
    table = Table(show_lines=False)
    for col in (
        "rp",
        "kind",
        "x [m]",
        "y [m]",
        "heading [deg]",
        "sub-task",
        "shape",
        "alpha [deg]",
        "beta",
        "r_min..r_max [m]",
        "target [m]",
        "layer",
    ):
        table.add_column(
            col, justify="right" if col not in ("kind", "shape", "sub-task") else "left"
        )
    for rp in plan.route_points:
        head = [
            str(rp.index),
            rp.kind.value,
            f"{rp.pose.x:.2f}",
            f"{rp.pose.y:.2f}",
            f"{math.degrees(rp.pose.heading_rad):.1f}",
        ]
        if not rp.subtasks:
            table.add_row(*head, "-", "", "", "", "", "", "")
        for k, s in enumerate(rp.subtasks):
            r = s.region
            beta = (
                f"{math.degrees(r.beta):.1f} deg"
                if r.shape.value == "sector"
                else f"{r.beta:.2f} m"
            )
            table.add_row(
                *(head if k == 0 else [""] * 5),
                s.id,
                r.shape.value,
                f"{math.degrees(r.alpha_rad):.1f}",
                beta,
                f"{r.r_min_m:.2f}..{r.r_max_m:.2f}",
                f"{s.target_height_m:.2f}",
                str(s.layer),
            )
    console.print(table)
