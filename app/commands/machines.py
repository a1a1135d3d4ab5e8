"""``digsite machines``: the machine catalogue."""

from __future__ import annotations

import argparse
import sys

from rich.console import Console
from rich.table import Table

from app.commands.common import add_machine_options, print_json
from base.errors import InputError
from skills.catalogue import load_catalogue
from skills.cycle_limit import cycle_limit
from skills.machine_model import MachineModel
from skills.urdf import urdf


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("machines", help="list the machine models --machine accepts")
    add_machine_options(p, machine=False)
    p.add_argument("--json", action="store_true", help="print the catalogue as JSON")
    p.add_argument(
        "--cycle",
        action="store_true",
        help="each machine's limit: the kinematic lower bound of a dig-dump cycle with a 90 deg "
        "swing to a truck and to a spoil heap (skills/cycle_limit.py)",
    )
    p.add_argument(
        "--urdf",
        metavar="NAME",
        help="print machine NAME's URDF robot description (skills/urdf.py) and exit",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    catalogue = load_catalogue(args.machines)
    if args.urdf:
        if args.urdf not in catalogue:
            raise InputError(
                f"unknown machine '{args.urdf}'", field="--urdf", valid=", ".join(catalogue)
            )
        sys.stdout.write(urdf(catalogue[args.urdf]))
        return 0
    if args.cycle:
        return print_cycle_limits(list(catalogue.values()), as_json=args.json)
    if args.json:
        print_json([m.summary() for m in catalogue.values()])
        return 0

    table = Table(title="digsite machine catalogue")
    for col in (
        "name",
        "model",
        "mass [t]",
        "boom/stick/bucket [m]",
        "bucket [m3]",
        "band r_min..r_max (r_o) [m]",
        "d [m]",
        "q [m]",
        "estimates",
    ):
        table.add_column(col)
    for m in catalogue.values():
        table.add_row(
            m.name,
            m.display_name,
            f"{m.mass_t:g}",
            f"{m.boom_m:g}/{m.stick_m:g}/{m.bucket_m:g}",
            f"{m.bucket_heaped_m3:g}",
            f"{m.r_min_m:g}..{m.r_max_m:g} ({m.r_o_m:g})",
            f"{m.d_m:.2f}",
            f"{m.q_m:.2f}",
            str(len(m.estimates)),
        )
    Console().print(table)
    return 0


def print_cycle_limits(models: list[MachineModel], *, as_json: bool) -> int:
    limits = [cycle_limit(m, target=t) for m in models for t in ("truck", "spoil")]
    if as_json:
        print_json([c.to_dict() for c in limits])
        return 0
    table = Table(title="kinematic lower bound of one dig-dump cycle, 90 deg swing")
    for col in (
        "machine",
        "dump to",
        "layer x drag [m]",
        "fill",
        "dig [s]",
        "lift+swing+dump [s]",
        "return [s]",
        "cycle [s]",
    ):
        table.add_column(col)
    for c in limits:
        table.add_row(
            c.machine,
            c.target,
            f"{c.layer_m:.2f} x {c.drag_m:.2f}",
            f"{c.fill_ratio:.2f}",
            f"{c.dig_s:.1f}",
            f"{c.lift_swing_dump_s:.1f}",
            f"{c.return_s:.1f}",
            f"{c.total_s:.1f}",
        )
    Console().print(table)
    return 0
