"""``digsite machines``: the machine catalogue."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from app.commands.common import add_machine_options, print_json
from skills.catalogue import load_catalogue


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("machines", help="list the machine models --machine accepts")
    add_machine_options(p, machine=False)
    p.add_argument("--json", action="store_true", help="print the catalogue as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    catalogue = load_catalogue(args.machines)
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
