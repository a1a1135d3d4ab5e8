"""Named registries that third-party packages extend through entry points (Gymnasium-style).

One ``Registry`` per kind of extension: task kinds (``executive.kinds``), base-move planners
(``skills.bmsp``), dispatch policies (``fleet.dispatch``), behaviour-tree nodes (``trees``). Each
entry is registered under a name by the module that defines it; a package installed beside
digsite adds its own by declaring an entry point in the registry's group, e.g. in its
``pyproject.toml``::

    [project.entry-points."digsite.task_kinds"]
    terrace = "digsite_terrace:register"

An entry point names a function that takes the registry and registers what its package brings
(any number of entries, under names it chooses). Entry points load once, the first time a
registry is asked for a name it does not hold or for its names, so importing digsite stays
cheap and a broken plugin names itself in the error.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from importlib.metadata import EntryPoint, entry_points
from typing import Generic, TypeVar

from base.errors import InputError, RegistryError

T = TypeVar("T")


class Registry(Generic[T]):
    """Entries of one kind by name; ``group`` is the entry-point group that extends it."""

    def __init__(
        self,
        what: str,
        group: str,
        *,
        check: Callable[[str, T], None] | None = None,
        builtins: tuple[str, ...] = (),
    ) -> None:
        self.what = what  # "task kind", "base-move planner", ... (for messages)
        self.group = group
        self._check = check
        # modules of digsite's own entries, imported on first use like a plugin's (they may sit
        # in a layer above the registry's, which then never imports them by name)
        self._builtins = builtins
        self._entries: dict[str, T] = {}
        self._plugins_loaded = False

    def register(self, name: str, entry: T, *, replace: bool = False) -> T:
        """Add ``entry`` under ``name``; a second registration of a name is an error unless
        ``replace`` (so two plugins cannot silently shadow each other)."""
        if not isinstance(name, str) or not name.isidentifier():
            raise RegistryError(
                f"{self.what} name {name!r} is not a valid identifier (valid: letters, digits "
                "and underscores, not starting with a digit)"
            )
        if name in self._entries and not replace:
            raise RegistryError(
                f"{self.what} '{name}' is already registered (valid: another name, or "
                "register(..., replace=True) to override it on purpose)"
            )
        if self._check is not None:
            self._check(name, entry)
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        self._entries.pop(name, None)

    def get(self, name: str, *, field: str | None = None, file: str | None = None) -> T:
        """The entry named ``name``, else an ``InputError`` listing the valid names."""
        if name not in self._entries:
            self.load_plugins()
        if name not in self._entries:
            raise InputError(
                f"unknown {self.what} '{name}'",
                file=file,
                field=field,
                valid=", ".join(self.names()) or "(none registered)",
            )
        return self._entries[name]

    def __contains__(self, name: object) -> bool:
        if name not in self._entries:
            self.load_plugins()
        return name in self._entries

    def names(self) -> tuple[str, ...]:
        self.load_plugins()
        return tuple(sorted(self._entries))

    def items(self) -> Iterator[tuple[str, T]]:
        self.load_plugins()
        yield from sorted(self._entries.items())

    def load_plugins(self) -> None:
        """Import the built-in modules, then run every entry point of ``group``, once (a failing
        one raises ``RegistryError``)."""
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        for module in self._builtins:
            importlib.import_module(module)
        for ep in plugin_entry_points(self.group):
            load_entry_point(ep, self)


def plugin_entry_points(group: str) -> list[EntryPoint]:
    """The installed entry points of ``group``, sorted by name so loading is deterministic."""
    return sorted(entry_points(group=group), key=lambda ep: (ep.name, ep.value))


def load_entry_point(ep: EntryPoint, registry: Registry[T]) -> None:
    """Load one plugin: its entry point is a function called with the registry."""
    where = f"entry point '{ep.name} = {ep.value}' of group '{ep.group}'"
    try:
        register = ep.load()
    except Exception as exc:  # a plugin's import error is reported as the plugin's, not ours
        raise RegistryError(f"{where} failed to load: {type(exc).__name__}: {exc}") from exc
    if not callable(register):
        raise RegistryError(
            f"{where} is a {type(register).__name__}, not a function (valid: a function "
            "register(registry) that registers the plugin's entries)"
        )
    try:
        register(registry)
    except RegistryError:
        raise
    except Exception as exc:
        raise RegistryError(f"{where} failed to register: {type(exc).__name__}: {exc}") from exc
