"""``digsite demo``: the bundled default site in the full fidelity, with its report.

Two excavators run their behaviour trees on the simulator (exc1 digs a trench, exc2 loads six
haul trucks from a pile) while the trucks drive the haul roads in SUMO, for one hour of site
time (``examples/site_default.yaml``); the report (schedule, KPIs, Gantt, terrain before and
after, each excavator's run) goes into ``--out``. The paper's four task plans are drawn into
``--out/plans`` as a cheap extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from app.commands.fleet import DEFAULT_SITE, _print_summary, simulate_full_mode
from app.commands.plan import make_plan
from base.errors import InputError
from executive.plotting import plot_plan
from fleet.site_file import load_site

if TYPE_CHECKING:
    from fleet.simulate import RunResult

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PAPER_TASKS = ("paper_trench", "paper_pile", "paper_large_pile", "paper_large_pile_sim")
DEMO_HOURS = 1.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="run the bundled default site (full fidelity, one hour) and write its report",
    )
    p.add_argument("--out", default="out/demo", metavar="DIR")
    p.add_argument(
        "--hours",
        type=float,
        default=DEMO_HOURS,
        metavar="H",
        help=f"site time to simulate (default {DEMO_HOURS:g}; about a minute of wall per hour)",
    )
    p.add_argument("--seed", type=int, default=None, metavar="N", help="overrides the site's seed")
    p.add_argument("--no-plans", action="store_true", help="skip drawing the paper's plans")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = run_default_site(out, hours=args.hours, seed=args.seed)
    if not args.no_plans:
        write_paper_plans(out / "plans")
    print(f"report: {result.files['report']}")
    return 0


def run_default_site(out: Path, *, hours: float, seed: int | None = None) -> RunResult:
    if not 0 < hours <= 24:
        raise InputError(
            f"--hours {hours:g} is not a demo length", field="--hours", valid="0 < H <= 24"
        )
    site = load_site(DEFAULT_SITE).with_changes(shift_s=hours * 3600.0, seed=seed)
    result = simulate_full_mode(site, out)
    _print_summary(result)
    return result


def write_paper_plans(out: Path) -> None:
    """The paper's tasks planned and drawn (JSON + PNG per task)."""

    out.mkdir(parents=True, exist_ok=True)
    for name in PAPER_TASKS:
        plan = make_plan(str(EXAMPLES / f"{name}.yaml"), None, [])
        (out / f"{name}.plan.json").write_text(plan.to_json() + "\n", encoding="utf-8")
        png = plot_plan(plan, out / f"{name}.plan.png")
        print(
            f"{plan.task.name}: {len(plan.route_points)} route points, "
            f"{len(plan.subtasks)} sub-tasks; wrote {png}"
        )
