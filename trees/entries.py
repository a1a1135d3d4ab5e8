"""Blackboard entries as BT.CPP sees them: written values with a sequence id per write.

BT.CPP counts every write of an entry (``Blackboard::Entry::sequence_id``); WasEntryUpdated,
SkipUnlessUpdated and WaitValueUpdate compare it with the id they saw last. py_trees'
blackboard keeps no such count, so every digsite writer (ports, scripts, SetBlackboard, Loop)
goes through ``write`` here, which stores the value in py_trees' blackboard and counts.
"""

from __future__ import annotations

from typing import Any

import py_trees

_SEQUENCE: dict[str, int] = {}
_MISSING = object()


def write(key: str, value: Any) -> None:
    """Store ``value`` under the absolute ``key`` and count the write."""
    py_trees.blackboard.Blackboard.set(key, value)
    bump(key)


def bump(key: str) -> None:
    """Count a write made elsewhere (through a py_trees client)."""
    _SEQUENCE[key] = _SEQUENCE.get(key, 0) + 1


def exists(key: str) -> bool:
    return bool(py_trees.blackboard.Blackboard.exists(key))


def read(key: str, default: Any = _MISSING) -> Any:
    """The value under ``key``; ``default`` (or KeyError) if nobody wrote it."""
    try:
        return py_trees.blackboard.Blackboard.get(key)
    except KeyError:
        if default is _MISSING:
            raise
        return default


def unset(key: str) -> None:
    py_trees.blackboard.Blackboard.unset(key)


def sequence_id(key: str) -> int | None:
    """How many times ``key`` was written, or None if it does not exist now."""
    if not exists(key):
        return None
    return _SEQUENCE.get(key, 0)
