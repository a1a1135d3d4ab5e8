"""``digsite bench``: run the benchmarks under ``bench/``."""

from __future__ import annotations

import argparse
import importlib


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run benchmarks (medians; not tests)")
    p.add_argument("names", nargs="*", metavar="NAME", help="benchmarks to run (default: all)")
    p.add_argument("--json", action="store_true", help="one JSON object per benchmark per line")
    p.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    p.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # bench/ sits above the application edge (it times every layer, this one included), so the
    # command finds it by name rather than importing it.
    run_benchmarks = importlib.import_module("bench").run_benchmarks
    return int(run_benchmarks(args.names, as_json=args.json, list_only=args.list, quick=args.quick))
