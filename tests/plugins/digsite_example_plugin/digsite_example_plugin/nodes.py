"""The nodes this plugin adds to digsite: registered through the ``digsite.nodes`` entry point.

Every public leaf class with a ``SPEC`` and every ``ControlSpec`` of this module is registered
(see ``pyproject.toml``); a tree file then names them like digsite's own nodes, and
``digsite trees nodes-model`` lists them in Groot2's palette.
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status

from trees.leaf import Leaf
from trees.specs import ControlSpec, LeafSpec, PortSpec

__all__ = ["COUNT_TWICE", "HOLD_FOR", "CountTicks", "SoilIsDry"]


class CountTicks(Leaf):
    """SUCCESS on every tick, after writing how often it was ticked to ``count``."""

    SPEC = LeafSpec(
        "CountTicks",
        "Action",
        ports=(
            PortSpec("start", "input", int, default=0, description="first count"),
            PortSpec("count", "output", int, description="ticks so far"),
        ),
        description="count the ticks (an example plugin leaf)",
    )

    def setup(self, **kwargs: Any) -> None:
        self.ticks = 0

    def update(self) -> Status:
        self.ticks += 1
        self.ports.set("count", int(self.ports.get("start")) + self.ticks)
        return Status.SUCCESS


class SoilIsDry(Leaf):
    """SUCCESS unless the ``moisture`` port is above ``limit``."""

    SPEC = LeafSpec(
        "SoilIsDry",
        "Condition",
        ports=(
            PortSpec("moisture", "input", float, default=0.1, description="water share"),
            PortSpec("limit", "input", float, default=0.3, description="wettest dry soil"),
        ),
        description="SUCCESS while the soil is dry enough to dig (an example plugin leaf)",
    )

    def setup(self, **kwargs: Any) -> None:
        pass

    def update(self) -> Status:
        if float(self.ports.get("moisture")) > float(self.ports.get("limit")):
            return self.fail("the soil is too wet")
        return Status.SUCCESS


def _twice(name: str, children: list[Any]) -> Any:
    """A control that runs its children in order, twice (a py_trees Sequence in a Repeat)."""
    body = py_trees.composites.Sequence(f"{name} body", memory=True, children=children)
    return py_trees.decorators.Repeat(name=name, child=body, num_success=2)


def _hold_for(name: str, child: Any, ticks: int) -> Any:
    """A decorator that keeps its child's SUCCESS RUNNING for ``ticks`` ticks (a Repeat)."""
    return py_trees.decorators.Repeat(name=name, child=child, num_success=max(1, ticks))


COUNT_TWICE = ControlSpec(
    "CountTwice",
    "Control",
    _twice,
    min_children=1,
    description="run the children in order, twice (an example plugin control)",
)

HOLD_FOR = ControlSpec(
    "HoldFor",
    "Decorator",
    _hold_for,
    ports=(PortSpec("ticks", "input", int, default=2, description="successes to hold for"),),
    description="succeed after the child succeeded `ticks` times (an example plugin decorator)",
)
