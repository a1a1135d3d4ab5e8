"""Where digsite's leaves live, and the helpers their ``SPEC``s are written with.

Every leaf class carries its own spec (``SPEC = LeafSpec("Dig", "Action", ports=...)``, see
``trees/behaviours.py``); the registry collects the classes of ``DIGSITE_LEAF_MODULES`` that
define one (``leaf_classes``). Route points are plan indices (``int``); sub-tasks are plan
sub-task IDs (``str``, e.g. ``"rp2/s0"``). Iteration over the plan is explicit in the trees:
``NextRoutePoint`` and ``NextSubtask`` pop the next item and fail when none is left.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from trees.specs import PortSpec

DIGSITE_LEAF_MODULES: tuple[str, ...] = ("trees.behaviours",)


def leaf_classes(module: ModuleType) -> list[type]:
    """The classes defined in ``module`` that carry a ``SPEC`` of their own, in order."""
    return [
        obj
        for obj in vars(module).values()
        if isinstance(obj, type) and obj.__module__ == module.__name__ and "SPEC" in obj.__dict__
    ]


def in_port(name: str, type_: Any, description: str, **kw: Any) -> PortSpec:
    return PortSpec(name, "input", type_, description=description, **kw)


def out_port(name: str, type_: Any, description: str, **kw: Any) -> PortSpec:
    return PortSpec(name, "output", type_, description=description, **kw)


def inout_port(name: str, type_: Any, description: str, **kw: Any) -> PortSpec:
    return PortSpec(name, "inout", type_, description=description, **kw)


MAX_AGE_PORT = in_port("max_age_s", float, "oldest acceptable message age [s]", default=0.5)
