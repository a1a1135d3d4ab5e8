"""Files digsite writes: checked before any work, written whole or not at all.

``check_output_file`` refuses, before anything runs, an output path that cannot be written (a
directory, a parent that is a file, no write permission, a format matplotlib cannot write);
``atomic_output`` yields a temporary name in the same directory (so the rename is atomic, on one
file system) that replaces the real name only when the block succeeds.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from base.errors import InputError

IMAGE_SUFFIXES = (".png", ".svg", ".pdf")


class OutputError(InputError):
    """An output path given on the command line cannot be written."""


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_file(
    path: str | Path, field: str, *, suffixes: tuple[str, ...] | None = None
) -> Path:
    """``path`` as a file digsite may create or replace, or an ``OutputError`` saying why not."""
    p = Path(path)
    if not str(path) or str(path).endswith(os.sep):
        raise OutputError("names a directory, not a file", file=p, field=field)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise OutputError(
            f"cannot write a '{p.suffix or '(no suffix)'}' file",
            file=p,
            field=field,
            valid="a file name ending in " + ", ".join(suffixes),
        )
    if p.is_dir():
        raise OutputError("is a directory", file=p, field=field, valid="a file name")
    if p.exists() and not p.is_file():
        raise OutputError("is not a regular file", file=p, field=field)
    _check_dir_writable(p.parent, p, field)
    return p


def check_output_dir(path: str | Path, field: str) -> Path:
    """``path`` as a directory digsite may create (or fill, if it exists and is empty)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError("exists and is not a directory", file=p, field=field)
    _check_dir_writable(p.parent if not p.exists() else p, p, field)
    return p


def _check_dir_writable(directory: Path, target: Path, field: str) -> None:
    anchor = _nearest_existing(directory)
    if not anchor.is_dir():
        raise OutputError(f"{anchor} is a file, not a directory", file=target, field=field)
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise OutputError(f"{anchor} is not writable", file=target, field=field)
    try:  # permissions say yes for root, a read-only or pseudo file system still says no
        fd, probe = tempfile.mkstemp(prefix=".digsite-probe-", dir=anchor)
    except OSError as exc:
        raise OutputError(
            f"{anchor} is not writable ({exc.strerror or exc})", file=target, field=field
        ) from None
    os.close(fd)
    os.unlink(probe)


def temp_name(path: Path) -> Path:
    """A hidden name beside ``path`` that keeps its suffix (matplotlib reads the format off it)."""
    return path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path; on success it is fsync'd and renamed to ``path``."""
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(final)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
