"""``digsite ros excavator|sim|fleet``: digsite as ROS 2 nodes (see docs/ros.md).

- ``ros excavator --id exc1 TASK.yaml [--tree FILE]``: the executive of one excavator in
  namespace ``/exc1``, ticking its tree at 10 Hz against a ``RosMachine``;
- ``ros sim --id exc1 TASK.yaml``: the simulator served on the same topics (``SimNode``), with the
  fleet's trucks in truck mode (``SimTrucks``);
- ``ros fleet SITE.yaml``: the fleet coordinator as a node.

Each prints one JSON summary line on stdout when it ends (the tree finished; the shift ended;
SIGINT or SIGTERM). The nodes live in ``app.ros``; ``app.ros.nodes`` builds them.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from app.commands.common import add_backend_option, add_machine_options
from app.commands.plan import make_plan
from app.ros.nodes import RosOptions, run_executive, serve_sim, serve_task_sim, wait_for_stop
from app.ros.nodes import run_fleet as fleet_node
from app.ros.topics import check_id
from base.errors import InputError
from executive.kinds import load_task
from executive.scenario import is_truck_task
from fleet.site_file import load_site
from fleet.site_model import HaulModel
from skills.catalogue import get_machine
from trees.xml import load_tree

__all__ = ["register", "serve_sim", "wait_for_stop"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ros",
        help="run the executive, simulator or fleet as ROS 2 nodes",
        description="Run digsite over ROS 2 Jazzy (DDS): one executive per "
        "excavator, the simulator, or the fleet coordinator.",
    )
    nodes = p.add_subparsers(dest="ros_node", metavar="NODE")
    nodes.required = True
    exc = nodes.add_parser("excavator", help="an excavator's executive node")
    _common(exc, machine_id=True)
    exc.add_argument("task", metavar="TASK.yaml", nargs="?")
    exc.add_argument(
        "--tree",
        metavar="FILE",
        help="run this BehaviorTree.CPP XML tree (for the task's plan) instead of the compiled one",
    )
    exc.add_argument(
        "--truck-mode",
        action="store_true",
        help="subscribe the truck bed the fleet spots for this excavator "
        "(default: when the task dumps into trucks)",
    )
    add_backend_option(exc)
    exc.add_argument(
        "--wait-s",
        type=float,
        default=30.0,
        metavar="S",
        help="give up when the machine (and /clock) is not there after S wall seconds (default 30)",
    )
    add_machine_options(exc)
    exc.set_defaults(func=run_excavator)
    sim = nodes.add_parser("sim", help="the simulator served on an excavator's topics")
    _common(sim, machine_id=True, sim_time=False)
    sim.add_argument("task", metavar="TASK.yaml")
    sim.add_argument(
        "--real-time-factor",
        type=float,
        default=1.0,
        metavar="X",
        help="simulated seconds per wall second (default 1)",
    )
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument(
        "--resolution",
        type=float,
        default=0.1,
        metavar="M",
        help="terrain resolution of the simulated site [m]",
    )
    add_machine_options(sim)
    sim.set_defaults(func=run_sim)
    fleet = nodes.add_parser("fleet", help="the fleet coordinator node")
    _common(fleet, machine_id=False)
    fleet.add_argument("site", metavar="SITE.yaml")
    fleet.add_argument("--hours", type=float, metavar="H", help="shift length (overrides the file)")
    fleet.add_argument(
        "--travel",
        choices=("sumo", "distribution"),
        help="haul travel model (overrides the file's haul_travel.model)",
    )
    fleet.add_argument("--out", metavar="DIR", help="write the shift's report here")
    fleet.add_argument(
        "--machines",
        metavar="DIR",
        action="append",
        default=[],
        help="extra directory of machine model YAML files",
    )
    fleet.set_defaults(func=run_fleet)


def _common(p: argparse.ArgumentParser, *, machine_id: bool, sim_time: bool = True) -> None:
    if machine_id:
        p.add_argument("--id", required=True, metavar="ID", help="machine id and namespace")
    p.add_argument(
        "--domain-id",
        type=int,
        metavar="N",
        help="ROS_DOMAIN_ID (default: the environment's, else 0)",
    )
    p.add_argument(
        "--localhost-only",
        action="store_true",
        help="discover peers on this host only (ROS_AUTOMATIC_DISCOVERY_RANGE)",
    )
    if sim_time:
        p.add_argument(
            "--use-sim-time",
            action="store_true",
            help="run on /clock (the simulator's time) instead of the wall clock",
        )


def _ros(args: argparse.Namespace) -> Any:
    return RosOptions(args.domain_id, args.localhost_only, getattr(args, "use_sim_time", False))


def _task(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    plan = make_plan(args.task, args.machine, args.machines)
    task = load_task(args.task, machine=args.machine)
    return task, get_machine(task.machine, args.machines), plan


def _print(summary: dict[str, Any]) -> None:
    json.dump(summary, sys.stdout, default=str)
    sys.stdout.write("\n")
    sys.stdout.flush()


def run_excavator(args: argparse.Namespace) -> int:
    check_id(args.id)
    if args.task is None:
        raise InputError(
            "give the task file the tree works on",
            field="TASK.yaml",
            valid="`digsite ros excavator --id exc1 TASK.yaml [--tree tree.xml]`",
        )
    if args.tree:
        load_tree(args.tree, namespace=f"/{args.id}/", instantiate=False)  # errors before DDS
    task, model, plan = _task(args)
    summary = run_executive(
        task,
        model,
        plan,
        args.id,
        ros=_ros(args),
        tree_path=args.tree,
        truck_mode=args.truck_mode or is_truck_task(task),
        backend=args.backend,
        ready_timeout_s=args.wait_s,
    )
    _print(summary)
    return 0 if summary["status"] == "SUCCESS" else 1


def run_sim(args: argparse.Namespace) -> int:
    check_id(args.id)
    if not args.real_time_factor > 0:
        raise InputError(
            f"must be positive, got {args.real_time_factor}",
            field="--real-time-factor",
            valid="a number > 0, e.g. 1 or 4",
        )
    if not 0.02 <= args.resolution <= 1.0:
        raise InputError(
            f"{args.resolution:g} m is not a terrain grid",
            field="--resolution",
            valid="0.02 to 1 m",
        )
    task, model, plan = _task(args)
    _print(
        serve_task_sim(
            task,
            model,
            plan,
            args.id,
            ros=_ros(args),
            resolution_m=args.resolution,
            seed=args.seed,
            real_time_factor=args.real_time_factor,
        )
    )
    return 0


def run_fleet(args: argparse.Namespace) -> int:
    site = load_site(args.site, machine_dirs=tuple(args.machines))
    if args.hours is not None and not 0 < args.hours <= 24 * 7:
        raise InputError(
            f"--hours {args.hours:g} is not a shift length", field="--hours", valid="0 < H <= 168"
        )
    site = site.with_changes(
        shift_s=None if args.hours is None else args.hours * 3600.0,
        haul=HaulModel(args.travel) if args.travel else None,
    )
    _print(fleet_node(site, ros=_ros(args), out_dir=args.out))
    return 0
