"""Options and helpers shared by sub-commands."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from skills.bmsp import BASE_MOVE_PLANNERS


def add_machine_options(p: argparse.ArgumentParser, *, machine: bool = True) -> None:
    if machine:
        p.add_argument(
            "--machine",
            metavar="NAME",
            help="machine model (see `digsite machines`); overrides the task file's",
        )
    p.add_argument(
        "--machines",
        metavar="DIR",
        action="append",
        default=[],
        help="extra directory of machine model YAML files (also DIGSITE_MACHINES)",
    )


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2)
    sys.stdout.write("\n")


def add_backend_option(p: argparse.ArgumentParser | Any) -> None:
    """``--backend NAME``: a registered base-move planner (plugins add their own)."""
    p.add_argument(
        "--backend",
        type=base_move_planner,
        default="hybrid_astar",
        metavar="NAME",
        help="BMSP base path planner: a registered one (hybrid_astar, ompl, or a plugin's)",
    )


def base_move_planner(name: str) -> str:
    """argparse type: the name of a registered base-move planner."""
    if name not in BASE_MOVE_PLANNERS:
        raise argparse.ArgumentTypeError(
            f"unknown base-move planner '{name}' (valid: {', '.join(BASE_MOVE_PLANNERS.names())})"
        )
    return name
