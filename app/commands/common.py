"""Options and helpers shared by sub-commands."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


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
