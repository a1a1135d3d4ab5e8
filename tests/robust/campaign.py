"""The bad-input campaign's machinery: run the CLI in-process on one bad input and judge it.

A case passes when ``digsite`` exits 2, no exception escapes ``main`` (no traceback), stderr
names the file (or the option) and, where there is one, the field, nothing in the output
directory changed, and it finished within ``LIMIT_S`` (a hang is a failure, not a wait).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import signal
import traceback
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from app.cli import main

LIMIT_S = 20


class Hang(Exception):
    pass


@dataclass(frozen=True)
class Outcome:
    code: int | None
    stderr: str
    traceback: str | None
    hung: bool
    touched: tuple[str, ...]

    def problems(self, *, expect: Sequence[str]) -> list[str]:
        """What is wrong with this outcome for a bad input (empty: nothing)."""
        out = []
        if self.hung:
            out.append(f"hang (over {LIMIT_S} s)")
        if self.traceback:
            out.append("traceback:\n" + self.traceback[-1500:])
        elif self.code != 2:
            out.append(f"exit {self.code}, not 2")
        if "Traceback" in self.stderr:
            out.append("traceback on stderr")
        missing = [e for e in expect if e not in self.stderr]
        if missing and not self.traceback:
            out.append(f"message lacks {missing}: {self.stderr.strip()[-400:]!r}")
        if self.touched:
            out.append(f"outputs touched: {list(self.touched)}")
        return out


def snapshot(directory: Path) -> dict[str, str]:
    """Every path under ``directory`` with a digest of its bytes (hidden temporaries too)."""
    if not directory.exists():
        return {}
    out = {}
    for p in sorted(directory.rglob("*")):
        rel = str(p.relative_to(directory))
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "<dir>"
    return out


@contextlib.contextmanager
def _time_limit(seconds: int) -> Iterator[None]:
    def alarm(_sig: int, _frame: Any) -> None:
        raise Hang()

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def run_cli(argv: Sequence[str], watch: Path) -> Outcome:
    """``digsite ARGV`` in this process; ``watch`` is the output directory that must not change."""
    before = snapshot(watch)
    err, out = io.StringIO(), io.StringIO()
    code: int | None = None
    tb = None
    hung = False
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            with _time_limit(LIMIT_S):
                code = main(list(argv))
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 1
        except Hang:
            hung = True
        except BaseException:  # any escape is what the campaign counts
            tb = traceback.format_exc()
    after = snapshot(watch)
    touched = tuple(sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k)))
    return Outcome(code, err.getvalue(), tb, hung, touched)


# -- mutations of YAML files -----------------------------------------------------------------

BAD_NUMBERS: dict[str, Any] = {
    "nan": float("nan"),
    "inf": float("inf"),
    "-inf": float("-inf"),
    "400 digits": int("9" * 400),
    "1e300": 1e300,
    "-1e300": -1e300,
    "string": "twelve",
    "list": [1, 2, 3, 4, 5],
    "mapping": {"a": 1},
    "bool": True,
}


def numeric_leaves(data: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Paths (keys and list indices) of every number in a parsed YAML document."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from numeric_leaves(v, (*path, k))
    elif isinstance(data, list):
        if data and all(isinstance(v, int | float) and not isinstance(v, bool) for v in data):
            yield path  # a vector: replaced whole
            return
        for i, v in enumerate(data):
            yield from numeric_leaves(v, (*path, i))
    elif isinstance(data, int | float) and not isinstance(data, bool):
        yield path


def keys(data: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Paths of every mapping key."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield (*path, k)
            yield from keys(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from keys(v, (*path, i))


def set_at(data: Any, path: tuple[Any, ...], value: Any) -> Any:
    """A deep copy of ``data`` with the value at ``path`` replaced; a ``{value: ...}`` figure
    (machine files) has its value replaced."""
    import copy

    doc = copy.deepcopy(data)
    node = doc
    for p in path[:-1]:
        node = node[p]
    old = node[path[-1]]
    if isinstance(old, dict) and "value" in old:
        old["value"] = value
    else:
        node[path[-1]] = value
    return doc


def rename_at(data: Any, path: tuple[Any, ...], suffix: str = "_typo") -> Any:
    import copy

    doc = copy.deepcopy(data)
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[f"{path[-1]}{suffix}"] = node.pop(path[-1])
    return doc


def field_name(path: tuple[Any, ...]) -> str:
    """The last mapping key on ``path`` (what a message must name)."""
    for p in reversed(path):
        if isinstance(p, str) and p != "value":
            return p
    return ""


def dump(doc: Any) -> str:
    return yaml.safe_dump(doc, sort_keys=False, width=10_000)


def figure_paths(data: Any) -> list[tuple[Any, ...]]:
    """Numeric leaves, with a machine file's ``{value: x}`` figures as their mapping's path."""
    out = []
    for path in numeric_leaves(data):
        if path and path[-1] == "value":
            path = path[:-1]
        out.append(path)
    return out
