"""Standard BT.CPP leaves digsite provides itself (``Sleep``, ``SetBlackboard``, ``Script``,
``ScriptCondition``, ``UnsetBlackboard``, ``WasEntryUpdated``; AlwaysSuccess/AlwaysFailure map
to py_trees' ``Success``/``Failure``)."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status

from trees import entries
from trees.clock import Timed, reached
from trees.leaf import Leaf
from trees.script_env import int_now, int_param, resolve
from trees.specs import LiteralError, convert_literal, is_pointer


class Sleep(Timed, py_trees.behaviour.Behaviour):
    """RUNNING for ``msec`` of clock time, then SUCCESS."""

    bt_id = "Sleep"

    def __init__(self, name: str, msec: Any) -> None:
        super().__init__(name=name)
        self.msec_param = int_param(msec)  # an int, or FromBlackboard (read when the sleep starts)
        self.msec = int_now(msec, 0)
        self._start_s = 0.0
        self.failure_reason: str | None = None

    def initialise(self) -> None:
        self.msec = int(resolve(self.msec_param))
        self._start_s = self.now_s()

    def update(self) -> Status:
        if reached(self.now_s() - self._start_s, self.msec / 1000.0):
            return Status.SUCCESS
        return Status.RUNNING

    def bt_params(self) -> dict[str, Any]:
        return {"msec": self.msec_param}


class SetBlackboard(Leaf):
    """BT.CPP ``SetBlackboard`` (``actions/set_blackboard_node.h``): write ``value`` to the
    entry *named* ``output_key``.

    ``value`` is text, or ``{other}`` to copy another entry's value (FAILURE-free: a missing
    source raises, as BT.CPP throws). Text written to an entry that a typed port declares is
    converted to that type, as BT.CPP parses it for a typed entry. digsite's old form
    ``output_key="{name}"`` (deprecated, warned at load) writes to ``name`` itself.
    """

    target_key: str | None = None  # the builder resolves output_key in the node's scope
    key_types: Any = None  # the tree's {key: use with .type}, shared with the builder

    def _target(self) -> str:
        raw = self.ports.raw.get("output_key", "")
        if is_pointer(raw):
            key = self.ports.key("output_key")
            if key is None:
                raise RuntimeError(f"SetBlackboard '{self.name}': {raw} is not a blackboard key")
            return key
        if self.target_key is not None:
            return self.target_key
        name = raw.strip()
        return name[1:] if name.startswith("@") else self.ports.namespace + name

    def update(self) -> Status:
        raw_value = self.ports.raw.get("value", "")
        if is_pointer(raw_value):
            source = self.ports.key("value")
            if source is None or not entries.exists(source):
                raise RuntimeError(
                    f"SetBlackboard '{self.name}': can't find the entry referred by "
                    f"value={raw_value}"
                )
            value: Any = entries.read(source)
        else:
            value = raw_value
        key = self._target()
        use = self.key_types.get(key) if self.key_types else None
        if use is not None and isinstance(value, str) and use.type is not str:
            try:
                value = convert_literal(value, use.type)
            except LiteralError as exc:
                raise RuntimeError(
                    f"SetBlackboard '{self.name}': can't convert '{value}' for {key} "
                    f"({use.who}): {exc}"
                ) from None
        entries.write(key, value)
        return Status.SUCCESS


class ScriptNode(py_trees.behaviour.Behaviour):
    """BT.CPP ``Script`` (``actions/script_node.h``): run ``code`` on the blackboard, SUCCESS.

    A script that fails at run time raises ``ScriptRuntimeError`` (BT.CPP throws too).
    """

    bt_id = "Script"

    def __init__(self, name: str, script: Any, env: Any) -> None:
        super().__init__(name=name)
        self.script, self.env = script, env
        self.failure_reason: str | None = None

    def update(self) -> Status:
        self.script.run(self.env)
        return Status.SUCCESS

    def bt_params(self) -> dict[str, Any]:
        return {"code": self.script.code}


class ScriptCondition(py_trees.behaviour.Behaviour):
    """BT.CPP ``ScriptCondition`` (``actions/script_condition.h``): SUCCESS if ``code`` is
    true, else FAILURE."""

    bt_id = "ScriptCondition"

    def __init__(self, name: str, script: Any, env: Any) -> None:
        super().__init__(name=name)
        self.script, self.env = script, env
        self.failure_reason: str | None = None

    def update(self) -> Status:
        if self.script.run_bool(self.env):
            self.failure_reason = None
            return Status.SUCCESS
        self.failure_reason = f"{self.name}: [{self.script.code}] is false"
        return Status.FAILURE

    def bt_params(self) -> dict[str, Any]:
        return {"code": self.script.code}


class UnsetBlackboard(py_trees.behaviour.Behaviour):
    """BT.CPP ``UnsetBlackboard`` (``actions/unset_blackboard_node.h``): remove entry ``key``
    (nothing happens if it is not there), SUCCESS."""

    bt_id = "UnsetBlackboard"

    def __init__(self, name: str, key: str, entry_key: str, declared: set[str]) -> None:
        super().__init__(name=name)
        self.key, self.entry_key, self.declared = key, entry_key, declared

    def update(self) -> Status:
        entries.unset(self.entry_key)
        self.declared.discard(self.entry_key)  # gone, as BT.CPP's Blackboard::unset removes it
        return Status.SUCCESS

    def bt_params(self) -> dict[str, Any]:
        return {"key": self.key}


class WasEntryUpdated(py_trees.behaviour.Behaviour):
    """BT.CPP ``WasEntryUpdated`` (``src/actions/updated_action.cpp``): SUCCESS if ``entry``
    was written since this node last looked (its sequence id changed), else FAILURE."""

    bt_id = "WasEntryUpdated"

    def __init__(self, name: str, entry: str, entry_key: str) -> None:
        super().__init__(name=name)
        self.entry, self.entry_key = entry, entry_key
        self.seen = 0
        self.failure_reason: str | None = None

    def update(self) -> Status:
        current = entries.sequence_id(self.entry_key)
        if current is None:
            self.failure_reason = f"{self.name}: {self.entry_key} does not exist"
            return Status.FAILURE
        previous, self.seen = self.seen, current
        if previous != current:
            return Status.SUCCESS
        self.failure_reason = f"{self.name}: {self.entry_key} was not written since last time"
        return Status.FAILURE

    def bt_params(self) -> dict[str, Any]:
        return {"entry": self.entry}
