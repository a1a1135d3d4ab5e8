"""Port bindings: how a leaf's ports reach literals or the (namespaced) py_trees blackboard.

A port text in a tree file is a literal (``"0.5"``), a blackboard pointer (``"{key}"``), the
same-name pointer (``"{=}"``) or a root-blackboard pointer (``"{@key}"``). ``Scope`` resolves a
key to an absolute py_trees blackboard key: the tree's namespace (``/exc1/``) for the main tree,
a private child namespace for each ``<SubTree>`` instance, with its remappings and
``_autoremap`` leading back to the parent scope, as BT.CPP v4 does with its blackboard stack.

``PortBinding`` is what a leaf receives: ``get(name)`` / ``set(name, value)`` through one
py_trees blackboard ``Client`` registered with READ for inputs, WRITE for outputs, both for
inout, each port registered under its own name and remapped to its resolved key.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import py_trees

from trees.entries import bump
from trees.specs import LeafSpec, PortSpec, check_value, is_pointer

KEY = re.compile(r"^@?[A-Za-z_][A-Za-z0-9_]*$")
_MISSING = object()


class PortValueError(TypeError):
    """A run-time port value is missing or of the wrong type."""


@dataclass(frozen=True)
class Literal:
    """A port bound to a literal (``text`` as written, ``value`` once typed, if known)."""

    text: str


@dataclass(frozen=True)
class BlackboardKey:
    """A port bound to an absolute py_trees blackboard key, e.g. ``/exc1/subtask``."""

    key: str


Binding = Literal | BlackboardKey


def normalise_namespace(namespace: str) -> str:
    """``exc1`` / ``/exc1`` / ``/exc1/`` -> ``/exc1/``; ``""`` and ``/`` -> ``/``."""
    parts = [p for p in namespace.strip().split("/") if p]
    for part in parts:
        if not re.match(r"^[A-Za-z0-9_\-]+$", part):
            raise ValueError(
                f"namespace {namespace!r}: '{part}' may only hold letters, digits, '_' and '-'"
            )
    return "/" + "".join(p + "/" for p in parts)


def pointer_key(text: str, port_name: str) -> str:
    """The key inside ``{...}``: ``{=}`` means the port's own name."""
    inner = text.strip()[1:-1].strip()
    return port_name if inner == "=" else inner


def check_key(key: str) -> str | None:
    """An error message if ``key`` is not a usable blackboard key, else None."""
    if KEY.match(key):
        return None
    return (
        f"blackboard key '{key}' must be letters, digits and '_' (optionally after '@'); "
        "'.' and '/' are not allowed"
    )


@dataclass
class Scope:
    """Where a tree's keys live: the main tree's namespace, or a ``<SubTree>`` instance's.

    ``remaps`` maps a key of this scope to what it is bound to in the parent scope (already
    resolved); ``autoremap`` sends every other key to the parent under the same name.
    """

    namespace: str
    root_namespace: str
    remaps: dict[str, Binding] = field(default_factory=dict)
    autoremap: bool = False
    parent: Scope | None = None

    @staticmethod
    def root(namespace: str) -> Scope:
        ns = normalise_namespace(namespace)
        return Scope(namespace=ns, root_namespace=ns)

    def child(self, component: str, remaps: dict[str, Binding], autoremap: bool) -> Scope:
        return Scope(
            namespace=f"{self.namespace}{component}/",
            root_namespace=self.root_namespace,
            remaps=remaps,
            autoremap=autoremap,
            parent=self,
        )

    def resolve(self, key: str) -> Binding:
        """The binding of ``key`` (``@key``: the root blackboard) in this scope."""
        if key.startswith("@"):
            return BlackboardKey(self.root_namespace + key[1:])
        if key in self.remaps:
            return self.remaps[key]
        if self.autoremap and self.parent is not None:
            return self.parent.resolve(key)
        return BlackboardKey(self.namespace + key)


def resolve_text(text: str, port_name: str, scope: Scope) -> Binding:
    """Resolve a port's text in ``scope`` (no validation; see ``check_key``)."""
    if is_pointer(text):
        return scope.resolve(pointer_key(text, port_name))
    return Literal(text)


class PortBinding:
    """A leaf's ports, resolved: literal values and blackboard keys, with typed access.

    ``raw`` keeps the port texts as the tree file wrote them (for export); ``bindings`` the
    resolved binding of every port that has one (written, or from a default); ``values`` the
    typed literal of every literal-bound port.
    """

    def __init__(
        self,
        spec: LeafSpec,
        *,
        raw: Mapping[str, str],
        bindings: Mapping[str, Binding],
        values: Mapping[str, Any],
        namespace: str = "/",
        client_name: str | None = None,
    ):
        self.spec = spec
        self.raw = dict(raw)
        self.bindings = dict(bindings)
        self.values = dict(values)
        self.namespace = normalise_namespace(namespace)
        self.client = py_trees.blackboard.Client(
            name=client_name or spec.id, namespace=self.namespace
        )
        for name, binding in self.bindings.items():
            if isinstance(binding, BlackboardKey):
                self._register(spec.port(name), binding.key)

    def _register(self, port: PortSpec | None, key: str) -> None:
        assert port is not None
        if port.reads:
            self.client.register_key(
                key=port.name, access=py_trees.common.Access.READ, remap_to=key
            )
        if port.writes:
            self.client.register_key(
                key=port.name, access=py_trees.common.Access.WRITE, remap_to=key
            )

    def _port(self, name: str) -> PortSpec:
        port = self.spec.port(name)
        if port is None:
            raise PortValueError(
                f"{self.spec.id} has no port '{name}' "
                f"(ports: {', '.join(self.spec.port_names) or 'none'})"
            )
        return port

    def key(self, name: str) -> str | None:
        """The absolute blackboard key of a port, or None (literal or unbound)."""
        binding = self.bindings.get(name)
        return binding.key if isinstance(binding, BlackboardKey) else None

    def get(self, name: str, default: Any = _MISSING) -> Any:
        """The typed value of an input (or inout) port.

        A blackboard key nobody has written yet falls back to the port's literal default, then
        to ``default``; without either it raises ``PortValueError``.
        """
        port = self._port(name)
        if name in self.values:
            return self.values[name]
        key = self.key(name)
        if key is not None:
            try:
                value = self.client.get(name)
            except KeyError:
                pass
            else:
                try:
                    return check_value(value, port.type)
                except TypeError as exc:
                    raise PortValueError(f"{self.spec.id}.{name} reads {key}: {exc}") from None
        if port.default is not None and not port.default_is_pointer:
            return port.default
        if default is not _MISSING:
            return default
        where = f"blackboard key {key} has not been written yet" if key else "it is not bound"
        raise PortValueError(f"{self.spec.id}.{name} has no value: {where}")

    def set(self, name: str, value: Any) -> None:
        """Write an output (or inout) port; an unbound optional output is ignored."""
        port = self._port(name)
        if not port.writes:
            raise PortValueError(f"{self.spec.id}.{name} is an input port; it cannot be written")
        key = self.key(name)
        if key is None:
            return
        try:
            typed = check_value(value, port.type)
        except TypeError as exc:
            raise PortValueError(f"{self.spec.id}.{name} -> {key}: {exc}") from None
        self.client.set(name, typed, overwrite=True)
        bump(key)  # BT.CPP's sequence id (WasEntryUpdated and friends)

    def __repr__(self) -> str:
        return f"PortBinding({self.spec.id}, {self.raw})"
