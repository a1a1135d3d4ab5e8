"""The ``digsite`` command line.

Each sub-command lives in its own module under ``app/commands/`` exposing
``register(subparsers)``, which adds its parser and sets ``func``; add new commands to ``COMMANDS``.
Errors a person can cause print one line and exit non-zero, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from base.errors import DigsiteError

COMMANDS = (
    "app.commands.plan",
    "app.commands.run",
    "app.commands.machines",
    "app.commands.bench",
    "app.commands.demo",
    "app.commands.trees",
    "app.commands.replay",
    "app.commands.ros",
    "app.commands.fleet",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="digsite",
        description="Behaviour-tree mission executive for excavators and the trucks they load.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
