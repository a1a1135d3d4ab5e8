"""Test doubles for behaviour-tree children (py_trees StatusQueue style) and test leaves.

``Scripted`` returns a scripted status per tick and records its lifecycle. The dry-run world
and leaves live in the package (``trees.dry``) and are re-exported here. These are doubles for
tree children only, as the house rules allow.
"""

from __future__ import annotations

from collections.abc import Iterable

import py_trees
from py_trees.common import Status

from trees.dry import DRY_LEAVES, DryLeaf, DryWorld, dry_registry
from trees.leaf import Leaf
from trees.registry import SkillRegistry

__all__ = ["DRY_LEAVES", "DryLeaf", "DryWorld", "Probe", "Scripted", "dry_registry", "tick"]

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING


class Scripted(py_trees.behaviour.Behaviour):
    """Return ``script[i]`` on its i-th update, then ``eventually``; FAILURE carries a reason."""

    def __init__(
        self,
        name: str,
        script: Iterable[Status],
        eventually: Status | None = None,
        reason: str | None = None,
    ) -> None:
        super().__init__(name=name)
        self.script = list(script)
        self.eventually = eventually
        self.reason = reason or f"{name} says no"
        self.updates = 0
        self.initialised = 0
        self.terminated: list[Status] = []
        self.failure_reason: str | None = None
        self.paused = 0
        self.resumed = 0

    def initialise(self) -> None:
        self.initialised += 1

    def update(self) -> Status:
        self.failure_reason = None
        i = self.updates
        self.updates += 1
        status = self.script[i] if i < len(self.script) else self.eventually
        if status is None:
            raise AssertionError(f"{self.name} ticked more often than scripted ({self.updates})")
        if status == F:
            self.failure_reason = self.reason
        return status

    def terminate(self, new_status: Status) -> None:
        self.terminated.append(new_status)

    def on_pause(self) -> None:
        self.paused += 1

    def on_resume(self) -> None:
        self.resumed += 1


def tick(root: py_trees.behaviour.Behaviour, n: int = 1) -> list[Status]:
    out = []
    for _ in range(n):
        root.tick_once()
        out.append(root.status)
    return out


class Probe(Leaf):
    """A leaf that records what it read; for port tests."""

    def update(self) -> Status:
        return S


def probe_registry(specs) -> SkillRegistry:
    return SkillRegistry(specs)
