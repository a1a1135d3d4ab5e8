"""Strict reading of user YAML files into typed values, with errors that name file, field and line.

``read_yaml`` keeps the line of every mapping key; ``Fields`` reads one mapping, checks types,
ranges and units, and ``done()`` rejects unknown keys with a did-you-mean suggestion.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from base.errors import InputError

E = TypeVar("E", bound=InputError)
_MISSING: Any = object()

MAX_FILE_BYTES = 1 << 20  # every YAML file a person writes is far below 1 MiB
MAX_ABS = 1.0e6  # no figure in a task, site or machine file is larger (1000 km, 1e6 s, ...)
MAX_INT = 2**32 - 1


class LineDict(dict[str, Any]):
    """A mapping read from YAML that remembers the line (1-based) of each key."""

    line: int = 0
    key_lines: dict[str, int]


class _LineLoader(yaml.SafeLoader):
    pass


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode) -> LineDict:
    out = LineDict()
    out.line = node.start_mark.line + 1
    out.key_lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, str | int | float | bool):
            raise yaml.constructor.ConstructorError(
                None, None, "mapping keys must be plain scalars", key_node.start_mark
            )
        key = str(key)
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key '{key}'", key_node.start_mark
            )
        out[key] = loader.construct_object(value_node, deep=True)
        out.key_lines[key] = key_node.start_mark.line + 1
    return out


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_yaml(path: str | Path, error: type[E]) -> Any:
    """Parse a YAML file safely; syntax errors become ``error`` with the file and line."""
    path = Path(path)
    return parse_yaml(read_text(path, error), path, error)


def read_text(path: str | Path, error: type[E], *, max_bytes: int = MAX_FILE_BYTES) -> str:
    """A UTF-8 text file of at most ``max_bytes``, or ``error`` saying which limit it breaks.

    Reads at most ``max_bytes + 1`` bytes, so ``/dev/zero`` or a huge file cannot exhaust memory.
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_dir() and not path.is_file():
            # a FIFO would block open(), a device never ends
            raise error("is not a regular file", file=path, valid="a YAML text file")
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise error("file not found", file=path) from None
    except IsADirectoryError:
        raise error("is a directory, not a file", file=path) from None
    except OSError as exc:
        raise error(f"cannot read file: {exc.strerror or exc}", file=path) from None
    if len(data) > max_bytes:
        raise error(
            f"file is larger than {max_bytes} bytes",
            file=path,
            valid=f"a text file of at most {max_bytes // 1024} KiB",
        )
    return decode_text(data, path, error)


def decode_text(data: bytes, path: str | Path, error: type[E]) -> str:
    """``data`` as UTF-8 text without NUL bytes, else ``error`` with the line of the bad byte."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise error(
            f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
            file=path,
            line=line,
            valid="a UTF-8 text file",
        ) from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise error("holds a NUL byte: not a text file", file=path, line=line) from None
    return text


def parse_yaml(text: str, path: str | Path, error: type[E]) -> Any:
    """Parse YAML text (see ``read_yaml``)."""
    if len(text) > MAX_FILE_BYTES:
        raise error(f"text is longer than {MAX_FILE_BYTES} characters", file=path)
    try:
        return yaml.load(text, Loader=_LineLoader)
    except RecursionError:
        raise error("invalid YAML: nested too deeply", file=path) from None
    except (ValueError, TypeError, OverflowError) as exc:  # e.g. int("9" * 5000), a bad date
        raise error(f"invalid YAML value: {_short(str(exc), 120)}", file=path) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        context = ""
        if exc.context and exc.context_mark is not None:
            context = f" ({exc.context} started at line {exc.context_mark.line + 1})"
        raise error(f"invalid YAML: {exc.problem or exc}{context}", file=path, line=line) from None
    except yaml.YAMLError as exc:
        raise error(f"invalid YAML: {exc}", file=path) from None


def _type_name(value: object) -> str:
    if value is None:
        return "nothing (null)"
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        LineDict: "a mapping",
        dict: "a mapping",
    }.get(type(value), type(value).__name__)


def _num(x: float) -> str:
    return f"{x:g}"


def _short(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a 400-digit number or a huge list)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**18:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value) if not isinstance(value, str) else value
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Fields:
    """Reads the keys of one YAML mapping; every read key is marked used.

    ``prefix`` is the dotted path of this mapping in the file (``zone.centre_m``), used in
    messages. Call ``done()`` after reading to reject unknown keys.
    """

    def __init__(
        self,
        data: Any,
        *,
        file: str | Path,
        error: type[InputError],
        prefix: str = "",
        line: int | None = None,
    ) -> None:
        self.file = str(file)
        self.error = error
        self.prefix = prefix
        if not isinstance(data, dict):
            raise error(
                f"expected a mapping of fields, got {_type_name(data)}",
                file=file,
                field=prefix or None,
                line=line,
            )
        self.data: dict[str, Any] = data
        self.line = getattr(data, "line", line)
        self._used: set[str] = set()

    # -- plumbing -------------------------------------------------------------------------
    def path(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def line_of(self, key: str) -> int | None:
        lines = getattr(self.data, "key_lines", None)
        return lines.get(key, self.line) if lines else self.line

    def fail(self, key: str | None, message: str, valid: str | None = None) -> InputError:
        """Build (not raise) an error about ``key`` of this mapping."""
        field = self.path(key) if key else (self.prefix or None)
        line = self.line_of(key) if key else self.line
        return self.error(message, file=self.file, field=field, line=line, valid=valid)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self._used.add(key)
        if key not in self.data or (self.data[key] is None and default is not _MISSING):
            if default is _MISSING:
                typo = difflib.get_close_matches(key, [k for k in self.data if k != key], n=1)
                if typo:  # a misspelt key explains the missing one better
                    raise self.fail(typo[0], f"unknown field '{typo[0]}'; did you mean '{key}'?")
                raise self.fail(None, f"missing required field '{self.path(key)}'")
            return default
        return self.data[key]

    def done(self) -> None:
        """Reject keys nobody read, suggesting the closest known one."""
        unknown = [k for k in self.data if k not in self._used]
        if not unknown:
            return
        key = unknown[0]
        close = difflib.get_close_matches(key, sorted(self._used), n=1)
        hint = f"did you mean '{close[0]}'?" if close else None
        valid = ", ".join(sorted(self._used))
        message = f"unknown field '{key}'" + (f"; {hint}" if hint else "")
        raise self.fail(key, message, valid=valid)

    # -- typed readers --------------------------------------------------------------------
    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        positive: bool = False,
        non_negative: bool = False,
        lo: float | None = None,
        hi: float | None = None,
        unit: str = "",
    ) -> float:
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        return self._check_number(
            key, value, positive=positive, non_negative=non_negative, lo=lo, hi=hi, unit=unit
        )

    def _check_number(
        self,
        key: str,
        value: Any,
        *,
        positive: bool,
        non_negative: bool,
        lo: float | None,
        hi: float | None,
        unit: str,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(
                key,
                f"expected a number{' in ' + unit if unit else ''}, "
                f"got {_type_name(value)} {_short(value)}",
            )
        lo_, hi_ = lo, hi
        if lo_ is None:
            lo_ = 0.0 if (positive or non_negative) else -MAX_ABS
        if hi_ is None:
            hi_ = MAX_ABS
        bounds = f"{_num(lo_)} to {_num(hi_)}{' ' + unit if unit else ''}"
        shown = _short(value)
        try:
            x = float(value)
        except OverflowError:  # an integer of hundreds of digits
            raise self.fail(key, f"out of range: {shown}", valid=bounds) from None
        if not math.isfinite(x):
            raise self.fail(key, f"must be a finite number, got {shown}", valid=bounds)
        if positive and x <= 0:
            raise self.fail(key, f"must be positive, got {shown}", valid=f"{bounds}, above 0")
        if non_negative and x < 0:
            raise self.fail(key, f"must not be negative, got {shown}", valid=bounds)
        if x < lo_ or x > hi_:
            raise self.fail(key, f"out of range: {shown}", valid=bounds)
        return x

    def integer(
        self, key: str, default: Any = _MISSING, *, lo: int | None = None, hi: int | None = None
    ) -> int:
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {_type_name(value)} {_short(value)}")
        lo_ = -MAX_INT if lo is None else lo
        hi_ = MAX_INT if hi is None else hi
        if not lo_ <= value <= hi_:
            raise self.fail(
                key, f"out of range: {_short(value)}", valid=f"an integer from {lo_} to {hi_}"
            )
        return value

    def string(
        self, key: str, default: Any = _MISSING, choices: Sequence[str] | None = None
    ) -> str:
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {_type_name(value)} {_short(value)}")
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, list(choices), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise self.fail(key, f"unknown value '{_short(value)}'{hint}", valid=", ".join(choices))
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {_type_name(value)} {_short(value)}")
        return value

    def vector(
        self,
        key: str,
        n: int,
        default: Any = _MISSING,
        *,
        unit: str = "",
        positive: bool = False,
        lo: float | None = None,
        hi: float | None = None,
    ) -> tuple[float, ...]:
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        if not isinstance(value, list | tuple) or len(value) != n:
            raise self.fail(
                key,
                f"expected a list of {n} numbers{' in ' + unit if unit else ''}, "
                f"got {_type_name(value)} {_short(value)}",
            )
        return tuple(
            self._check_number(
                key, v, positive=positive, non_negative=False, lo=lo, hi=hi, unit=unit
            )
            for v in value
        )

    def child(self, key: str, default: Any = _MISSING) -> Fields:
        value = self.raw(key, default)
        if value is default and default is not _MISSING and not isinstance(value, dict):
            value = LineDict()
        return Fields(
            value, file=self.file, error=self.error, prefix=self.path(key), line=self.line_of(key)
        )

    def children(self, key: str, default: Any = _MISSING) -> Iterator[Fields]:
        """Each item of a list of mappings, as ``Fields`` with ``key[i]`` prefixes."""
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            value = []
        if not isinstance(value, list):
            raise self.fail(key, f"expected a list, got {_type_name(value)}")
        for i, item in enumerate(value):
            yield Fields(
                item,
                file=self.file,
                error=self.error,
                prefix=f"{self.path(key)}[{i}]",
                line=self.line_of(key),
            )

    def one_of(self, keys: Sequence[str]) -> str:
        """Exactly one of ``keys`` must be present; returns it."""
        present = [k for k in keys if k in self.data]
        if len(present) != 1:
            what = "both " + " and ".join(present) if present else "none"
            raise self.fail(None, f"give exactly one of {', '.join(keys)} (got {what})")
        return present[0]


def check(condition: bool, make: Callable[[], InputError]) -> None:
    """Raise ``make()`` unless ``condition``; keeps validation lines short."""
    if not condition:
        raise make()
