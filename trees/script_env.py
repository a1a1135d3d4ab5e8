"""Scripts and parameters inside a loaded tree: the blackboard as a script sees it.

``BlackboardEnv`` resolves a script's names in the node's ``Scope`` (SubTree remapping,
``@`` for the root blackboard) as BT.CPP resolves them in the node's blackboard; entries that a
port of the tree points at exist from the start (empty until written), as BT.CPP creates them
when it builds the tree. ``FromBlackboard`` is a standard-node parameter written as a pointer
(``Repeat num_cycles="{n}"``), read when the node needs it. ``attribute_span`` finds where an
attribute's text sits in its file, so script errors carry file:line:column.
"""

from __future__ import annotations

import enum
import functools
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trees import entries
from trees.ports import BlackboardKey, PortValueError, Scope
from trees.ports import Literal as LiteralBinding
from trees.scripting import EMPTY, SourceSpan
from trees.specs import PortType, check_value

# Scripting enums (BT.CPP's registerScriptingEnum): name -> int, shared by every tree.
ENUMS: dict[str, int] = {}


def register_enum(name: str, value: int) -> None:
    """Register one scripting enum; a name registered twice must keep its value."""
    if name in ENUMS and ENUMS[name] != value:
        raise ValueError(
            f"scripting enum '{name}' is already {ENUMS[name]}, cannot register it as {value}"
        )
    ENUMS[name] = int(value)


def register_enums(enum_type: type[enum.Enum]) -> None:
    """Register every member of an int-valued Enum under its name (registerScriptingEnums)."""
    for member in enum_type:
        register_enum(member.name, int(member.value))


def _literal_value(text: str) -> Any:
    """A SubTree literal as BT.CPP 4.9.1+ stores it: numbers typed, other text as text."""
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return text


@dataclass
class BlackboardEnv:
    """The ``scripting.Environment`` of one node: its scope, the tree's declared keys."""

    scope: Scope
    declared: set[str]
    enums: Mapping[str, int]

    def _binding(self, name: str) -> BlackboardKey | LiteralBinding:
        return self.scope.resolve(name)

    def exists(self, name: str) -> bool:
        b = self._binding(name)
        return isinstance(b, LiteralBinding) or b.key in self.declared or entries.exists(b.key)

    def get(self, name: str) -> Any:
        b = self._binding(name)
        if isinstance(b, LiteralBinding):
            return _literal_value(b.text)
        return entries.read(b.key, EMPTY)

    def set(self, name: str, value: Any) -> None:
        b = self._binding(name)
        if isinstance(b, LiteralBinding):
            raise ValueError(
                f"'{name}' is set to the literal '{b.text}' by the enclosing <SubTree>; a "
                "script cannot assign it"
            )
        self.declared.add(b.key)
        entries.write(b.key, value)

    def key(self, name: str) -> str | None:
        b = self._binding(name)
        return b.key if isinstance(b, BlackboardKey) else None


@dataclass(frozen=True)
class FromBlackboard:
    """A standard-node parameter read from the blackboard when the node needs it."""

    key: str
    text: str
    type: PortType
    node: str = ""

    def __str__(self) -> str:
        return self.text

    def read(self) -> Any:
        try:
            value = entries.read(self.key)
        except KeyError:
            raise PortValueError(
                f"{self.node}: parameter {self.text} has no value: blackboard key {self.key} "
                "has not been written yet"
            ) from None
        try:
            return check_value(value, self.type)
        except TypeError as exc:
            raise PortValueError(
                f"{self.node}: parameter {self.text} ({self.key}): {exc}"
            ) from None


def resolve(value: Any) -> Any:
    """A parameter's value now: literals as they are, ``FromBlackboard`` read."""
    return value.read() if isinstance(value, FromBlackboard) else value


_TEXTS: dict[str, str] = {}  # trees parsed from text (parse_tree_text), by their file name


def remember_text(file: str, text: str | bytes) -> None:
    """Keep the text of a tree parsed from a string, so its scripts' columns can be found."""
    if len(_TEXTS) > 64:
        _TEXTS.clear()
    _TEXTS[file] = text.decode("utf-8", "replace") if isinstance(text, bytes) else text


@functools.lru_cache(maxsize=64)
def _read(path: str, mtime_ns: int) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return ""


def _file_text(path: str) -> str:
    if path in _TEXTS:
        return _TEXTS[path]
    try:
        mtime_ns = Path(path).stat().st_mtime_ns
    except OSError:
        return ""
    return _read(path, mtime_ns)


_ENTITY = re.compile(r"&(#x[0-9a-fA-F]+|#[0-9]+|[A-Za-z]+);")


def attribute_span(file: str, line: int, attr: str, value: str) -> SourceSpan:
    """Where each character of attribute ``attr`` (parsed text ``value``) lies in ``file``.

    Looks for ``attr="`` from the element's line on; entities (``&amp;&amp;``) count as one
    character, newlines inside the attribute move to the next line. Falls back to the line.
    """
    text = _file_text(file)
    lines = text.splitlines(keepends=True)
    if not lines or line < 1 or line > len(lines):
        return SourceSpan(file=file, line=line)
    start_offset = sum(len(x) for x in lines[: line - 1])
    m = re.compile(rf"(?<![\w.:-]){re.escape(attr)}\s*=\s*([\"'])").search(text, start_offset)
    if m is None:
        return SourceSpan(file=file, line=line)
    quote, i = m.group(1), m.end()
    cur_line = text.count("\n", 0, i) + 1
    col = i - (text.rfind("\n", 0, i) + 1) + 1
    positions: list[tuple[int, int]] = []
    while i < len(text) and text[i] != quote and len(positions) <= len(value):
        positions.append((cur_line, col))
        ent = _ENTITY.match(text, i)
        step = len(ent.group(0)) if ent else 1
        if text[i] == "\n":
            cur_line, col, step = cur_line + 1, 1, 1
        else:
            col += step
        i += step
    positions.append((cur_line, col))  # the end of the script (errors "at end")
    return SourceSpan(file=file, line=line, positions=tuple(positions))


def int_param(value: Any) -> Any:
    """An integer parameter as given: an int literal, or a ``FromBlackboard`` kept as it is."""
    return value if isinstance(value, FromBlackboard) else int(value)


def int_now(value: Any, fallback: int) -> int:
    """The literal's value, or ``fallback`` until a ``FromBlackboard`` is read."""
    return fallback if isinstance(value, FromBlackboard) else int(value)
