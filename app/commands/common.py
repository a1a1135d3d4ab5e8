"""Options and helpers shared by sub-commands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import Any

from skills.bmsp import BASE_MOVE_PLANNERS

SEED_MAX = 2**32 - 1  # numpy's SeedSequence takes any non-negative int; runs record it in JSON


def bounded_float(
    lo: float, hi: float, *, unit: str = "", lo_open: bool = False
) -> Callable[[str], float]:
    """An argparse ``type``: a finite number in [lo, hi] (or (lo, hi]); the message says so."""
    shown = f"{'above ' if lo_open else ''}{lo:g} to {hi:g}{' ' + unit if unit else ''}"

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number (valid: {shown})") from None
        ok = math.isfinite(x) and (lo < x if lo_open else lo <= x) and x <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"{text} is out of range (valid: {shown})")
        return x

    parse.__name__ = "number"
    return parse


def bounded_int(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text[:40]!r} is not an integer (valid: {lo} to {hi})"
            ) from None
        if not lo <= n <= hi:
            raise argparse.ArgumentTypeError(f"{text[:40]} is out of range (valid: {lo} to {hi})")
        return n

    parse.__name__ = "integer"
    return parse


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
