"""``digsite run TASK.yaml``: a whole task on the simulator, with journal and report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from app.commands.common import (
    SEED_MAX,
    add_backend_option,
    add_machine_options,
    bounded_float,
    bounded_int,
)
from app.commands.trees import add_nodes_model_option
from app.observers.options import (
    add_groot_options,
    add_observer_options,
    close_all,
    run_observers,
)
from base.errors import InputError
from executive import session


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a task end to end on the simulator",
        description="Plan a task, compile its tree (or load --tree), and tick it "
        "against the simulator until done; writes a report.",
    )
    p.add_argument("task", nargs="?", metavar="TASK.yaml")
    add_machine_options(p)
    p.add_argument("--tree", metavar="FILE.xml", help="run an authored BehaviorTree.CPP v4 tree")
    add_nodes_model_option(p)
    p.add_argument("--seed", type=bounded_int(0, SEED_MAX), default=0)
    p.add_argument("--out", metavar="DIR", help="run directory (default out/run-<task>)")
    p.add_argument("--resume", metavar="DIR", help="continue the killed run in DIR")
    p.add_argument("--json", action="store_true", help="print one summary JSON object")
    p.add_argument("--realtime", action="store_true", help="pace ticks to the wall clock")
    p.add_argument(
        "--resolution",
        type=bounded_float(0.02, 2.0, unit="m"),
        default=0.1,
        metavar="M",
        help="terrain resolution of the simulated site [m]",
    )
    add_backend_option(p)
    p.add_argument(
        "--max-sim-s",
        type=bounded_float(0.0, 30 * 86400.0, unit="s", lo_open=True),
        default=4 * 3600.0,
        metavar="S",
    )
    p.add_argument(
        "--hard-layer",
        type=bounded_float(0.0, 50.0, unit="m", lo_open=True),
        default=None,
        metavar="DEPTH_M",
        help="rock this deep under the design surface (fault tests)",
    )
    p.add_argument("--no-progress", action="store_true")

    add_observer_options(p)  # --record, --mavlink and its options (docs/recording.md, mavlink.md)
    add_groot_options(p)  # --groot [PORT]: live monitoring in Groot2's protocol
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    progress = False if (args.no_progress or args.json) else None
    observers = run_observers(args)
    try:
        summary = _start_or_resume(args, progress, observers)
    finally:
        close_all(observers)
    if args.json:
        json.dump(summary, sys.stdout, indent=2, default=str)
        sys.stdout.write("\n")
    else:
        _print(summary)
    return 0 if summary["status"] == "SUCCESS" else 1


def _start_or_resume(
    args: argparse.Namespace, progress: bool | None, observers: list[Any]
) -> dict[str, Any]:
    if args.resume:
        summary = session.resume(args.resume, progress=progress, observers=observers)
    else:
        if not args.task:
            raise InputError("give a TASK.yaml, or --resume DIR", field="TASK.yaml")
        out = args.out or f"out/run-{Path(args.task).stem}"
        cfg = session.RunConfig(
            args.task,
            out,
            machine=args.machine,
            machine_dirs=tuple(args.machines),
            tree_path=args.tree,
            nodes_models=tuple(args.nodes_model),
            seed=args.seed,
            resolution_m=args.resolution,
            realtime=args.realtime,
            progress=progress,
            max_sim_s=args.max_sim_s,
            backend=args.backend,
            hard_layer_depth_m=args.hard_layer,
        )
        summary = session.start(cfg, observers=observers)
    return summary


def _print(s: dict) -> None:
    print(f"{s['task']}: {s['status']}" + (f" ({s['reason']})" if s.get("reason") else ""))
    print(
        f"  sim {s['sim_time_s'] / 60:.1f} min in {s['wall_time_s']:.1f} s wall "
        f"(x{s['rtf'] or 0:.0f}); {s['cycles']} cycles, mean fill {s['mean_fill_ratio']:.2f}"
    )
    print(
        f"  removed {s['volume_removed_m3']:.2f} of {s['volume_target_m3']:.2f} m3 "
        f"(coverage {s['coverage']:.3f}); residual max {s['max_residual_m']:.3f} m, "
        f"mean {s['mean_residual_m']:.3f} m; regions meeting the end condition "
        f"{s['regions_meeting_end_condition']}/{s['subtasks']}"
    )
    print(f"  report in {s['out_dir']}")
