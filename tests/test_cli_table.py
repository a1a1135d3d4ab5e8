"""The CLI's table of commands agrees with the command modules, and ``--help`` imports none."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app.cli import COMMANDS, build_parser


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_each_command_module_registers_its_own_name(name: str) -> None:
    parser = build_parser([name])
    action = next(a for a in parser._actions if a.dest == "command")
    assert name in action.choices
    assert len(action.choices[name]._actions) > 1  # the full parser, not the one-line entry


def test_top_level_help_imports_no_command() -> None:
    code = (
        "import sys, contextlib, io\n"
        "from app.cli import main\n"
        "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['--help'])\n"
        "print(sorted(m for m in sys.modules if m.startswith(('app.commands.', 'fleet', 'sim'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
