"""Entry points: how third-party packages add to digsite's registries.

A plugin package declares, in its ``pyproject.toml``::

    [project.entry-points."digsite.nodes"]
    example = "digsite_example_plugin.nodes"

``load_entry_points(group)`` imports every entry point of a group (found by
``base.registry.plugin_entry_points``, in its stable order) and returns what each one names
with where it came from; the node registry walks that list and registers what it understands:
a leaf class, a spec, a module or list of them, or (the convention of ``base.registry``) a
function called with the registry. A plugin that fails to import is a ``RegistryError`` that
names the distribution, the entry point and the import error, never a silent skip.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from importlib.metadata import EntryPoint
from types import ModuleType
from typing import Any

from base.errors import RegistryError
from base.registry import plugin_entry_points

NODES_GROUP = "digsite.nodes"


@dataclass(frozen=True)
class Loaded:
    """One loaded entry point: what it names (``obj``) and who declared it (``origin``)."""

    obj: Any
    name: str
    value: str
    distribution: str

    @property
    def origin(self) -> str:
        return f"plugin {self.distribution} (entry point {self.name} = {self.value})"


def _distribution(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return str(getattr(dist, "name", None) or "?")


def load_entry_points(group: str) -> list[Loaded]:
    """Import every entry point of ``group`` (raises ``RegistryError`` naming a broken one)."""
    loaded = []
    for ep in plugin_entry_points(group):
        try:
            obj = ep.load()
        except Exception as exc:  # a plugin's import error, whatever it is, is the plugin's
            raise RegistryError(
                f"plugin {_distribution(ep)}: entry point '{ep.name} = {ep.value}' in group "
                f"'{group}' cannot be loaded: {type(exc).__name__}: {exc}"
            ) from exc
        loaded.append(Loaded(obj, ep.name, ep.value, _distribution(ep)))
    return loaded


def members(obj: Any) -> Iterable[Any]:
    """What an entry point contributes: a module's public attributes in definition order, the
    items of a list or tuple, else the object itself."""
    if isinstance(obj, ModuleType):
        names = getattr(obj, "__all__", None) or [n for n in vars(obj) if not n.startswith("_")]
        return [getattr(obj, n) for n in names]
    if isinstance(obj, list | tuple):
        return list(obj)
    return [obj]
