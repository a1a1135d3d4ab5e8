"""The ``digsite`` command line.

Each sub-command lives in its own module under ``app/commands/`` exposing
``register(subparsers)``, which adds its parser and sets ``func``; add new commands to
``COMMANDS`` with the one-line help ``digsite --help`` shows. Only the chosen command's module is
imported (a command loads what it needs at module level, so ``digsite plan`` never pays for
SUMO's or ROS 2's imports, and ``digsite --help`` for nobody's). Errors a person can cause print
one line and exit non-zero, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from base.errors import DigsiteError

# name -> (module, the help line of ``digsite --help``)
COMMANDS: dict[str, tuple[str, str]] = {
    "plan": ("app.commands.plan", "divide a task into route points and sub-task regions"),
    "run": ("app.commands.run", "run a task end to end on the simulator"),
    "machines": ("app.commands.machines", "list the machine models --machine accepts"),
    "bench": ("app.commands.bench", "run benchmarks (medians; not tests)"),
    "demo": (
        "app.commands.demo",
        "run the bundled default site (full fidelity, one hour) and write its report",
    ),
    "trees": ("app.commands.trees", "check, draw and describe behaviour-tree XML files"),
    "replay": ("app.commands.replay", "summarise an MCAP recording and redraw its report"),
    "ros": ("app.commands.ros", "run the executive, simulator or fleet as ROS 2 nodes"),
    "fleet": ("app.commands.fleet", "simulate a site's excavators and haul trucks"),
}


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The parser, with the full sub-parser of the command ``argv`` names (if any) and the
    one-line entries of the others."""
    parser = argparse.ArgumentParser(
        prog="digsite",
        description="Behaviour-tree mission executive for excavators and the trucks they load.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, (module, help_line) in COMMANDS.items():
        if name == chosen:
            importlib.import_module(module).register(sub)
        else:
            sub.add_parser(name, help=help_line)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv).parse_args(argv)
    try:
        code = args.func(args)
    except DigsiteError as exc:
        print(f"digsite: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("digsite: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a disk full or a file that vanished mid-run: say so, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"digsite: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
