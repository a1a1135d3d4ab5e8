"""The node registry: every leaf, control and decorator a tree file may name, with typed ports.

One registry, Gymnasium-style. A leaf class carries its spec (``SPEC = LeafSpec(...)``);
``register_leaf(cls)`` records it with the class as a ``"module:Class"`` factory, imported only
when a tree is instantiated. ``REGISTRY`` is filled on first use: digsite's leaves
(``trees.leaves.DIGSITE_LEAF_MODULES``), then every plugin of the ``digsite.nodes`` entry-point
group (``trees.plugins``), whose objects may be leaf classes, ``LeafSpec``s, ``ControlSpec``s
(custom controls and decorators), or modules and lists of them. ``with_palette`` adds a foreign
palette's nodes (``trees.foreign``), which validate but do not run; tests build variants whose
factories are scripted test leaves (``with_factories``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import replace
from types import ModuleType
from typing import Any
from xml.sax.saxutils import escape, quoteattr

from base.errors import RegistryError
from trees.binding import bind_ports, did_you_mean
from trees.foreign import ForeignNode, Palette
from trees.leaf import Leaf, LeafStub
from trees.leaves import DIGSITE_LEAF_MODULES, leaf_classes
from trees.nodes import BUILTIN_LEAVES, STANDARD, StandardNode
from trees.plugins import NODES_GROUP, load_entry_points, members
from trees.ports import PortBinding, Scope
from trees.specs import ControlSpec, LeafSpec, PortSpec, choices_of, format_literal, groot_type

__all__ = [
    "REGISTRY",
    "ControlSpec",
    "LeafSpec",
    "PortBinding",
    "PortSpec",
    "SkillRegistry",
    "nodes_model_xml",
]

Loader = Callable[["SkillRegistry"], None]


def spec_of(cls: type) -> LeafSpec:
    """The spec a leaf class carries as ``SPEC``, with the class as its factory."""
    spec = cls.__dict__.get("SPEC")
    if not isinstance(spec, LeafSpec):
        raise RegistryError(
            f"{cls.__module__}.{cls.__qualname__} has no SPEC = LeafSpec(...) of its own"
        )
    if spec.factory:
        return spec
    return replace(spec, factory=f"{cls.__module__}:{cls.__qualname__}")


def _control_node(spec: ControlSpec) -> StandardNode:
    """A registered control as the loader's ``StandardNode`` (built from literal parameters)."""

    def build(name: str, children: list[Any], params: dict[str, Any]) -> Any:
        if not spec.runnable:
            return ForeignNode(name, spec.id, children, spec.origin)
        factory = spec.load_factory()
        if spec.kind == "Decorator":
            return factory(name=name, child=children[0], **params)
        return factory(name=name, children=children, **params)

    return StandardNode(
        spec.id,
        spec.kind,
        build,
        ports=spec.ports,
        min_children=spec.min_children,
        max_children=spec.max_children,
        builtin=False,
        description=spec.description,
    )


class SkillRegistry:
    """Node IDs to specs: leaves (``LeafSpec``) and controls/decorators (``ControlSpec``)."""

    def __init__(
        self,
        specs: Iterable[LeafSpec] = (),
        *,
        controls: Iterable[ControlSpec] = (),
        loader: Loader | None = None,
    ) -> None:
        self._specs: dict[str, LeafSpec] = {}
        self._controls: dict[str, ControlSpec] = {}
        self._nodes: dict[str, StandardNode] = {}
        self._loader = loader
        for spec in specs:
            self.register(spec)
        for control in controls:
            self.register_control(control)

    def _ensure(self) -> None:
        if self._loader is None:
            return
        loader, self._loader = self._loader, None
        try:
            loader(self)
        except Exception:
            # a broken plugin: every use of the registry says so, none sees half of it
            self._specs.clear()
            self._controls.clear()
            self._nodes.clear()
            self._loader = loader
            raise

    def _check_new(self, node_id: str, replace: bool) -> None:
        if node_id in STANDARD or node_id in BUILTIN_LEAVES:
            raise ValueError(f"'{node_id}' is a standard BehaviorTree.CPP node; pick another ID")
        if not replace and (node_id in self._specs or node_id in self._controls):
            raise ValueError(f"node '{node_id}' is already registered (pass replace=True)")

    # -- registering -------------------------------------------------------------------------
    def register(self, spec: LeafSpec, *, replace: bool = False) -> LeafSpec:
        """Add a leaf; re-registering an ID is an error unless ``replace``."""
        self._ensure()
        self._check_new(spec.id, replace)
        self._controls.pop(spec.id, None)
        self._nodes.pop(spec.id, None)
        self._specs[spec.id] = spec
        return spec

    def register_leaf(self, cls: type, *, origin: str | None = None) -> LeafSpec:
        """Add a leaf class that carries ``SPEC = LeafSpec(...)``."""
        if not (isinstance(cls, type) and issubclass(cls, Leaf)):
            raise RegistryError(f"{cls!r} is not a trees.leaf.Leaf subclass")
        spec = spec_of(cls)
        return self.register(spec if origin is None else replace(spec, origin=origin))

    def register_control(self, spec: ControlSpec, *, replace: bool = False) -> ControlSpec:
        """Add a control or decorator (Python API; plugins do it through entry points)."""
        self._ensure()
        self._check_new(spec.id, replace)
        self._specs.pop(spec.id, None)
        self._controls[spec.id] = spec
        self._nodes[spec.id] = _control_node(spec)
        return spec

    def register_object(self, obj: Any, *, origin: str) -> list[str]:
        """Register what a plugin names: a leaf class, a spec, or a module/list of them."""
        if isinstance(obj, ModuleType | list | tuple):
            ids: list[str] = []
            for member in members(obj):
                if isinstance(member, LeafSpec | ControlSpec) or (
                    isinstance(member, type)
                    and issubclass(member, Leaf)
                    and "SPEC" in member.__dict__
                    and (not isinstance(obj, ModuleType) or member.__module__ == obj.__name__)
                ):
                    ids += self.register_object(member, origin=origin)
            return ids
        if isinstance(obj, LeafSpec):
            return [self.register(replace(obj, origin=origin)).id]
        if isinstance(obj, ControlSpec):
            return [self.register_control(replace(obj, origin=origin)).id]
        if isinstance(obj, type) and issubclass(obj, Leaf):
            return [self.register_leaf(obj, origin=origin).id]
        raise RegistryError(
            f"{origin}: {obj!r} is not a leaf class with a SPEC, a LeafSpec, a ControlSpec, "
            "or a module or list of them"
        )

    def register_plugins(self, group: str = NODES_GROUP) -> list[str]:
        """Register every node of every installed plugin of ``group``."""
        ids: list[str] = []
        for loaded in load_entry_points(group):
            obj = loaded.obj
            try:
                if callable(obj) and not isinstance(obj, type | LeafSpec | ControlSpec):
                    before = {*self._specs, *self._controls}
                    obj(self)  # base.registry's convention: register(registry)
                    ids += sorted({*self._specs, *self._controls} - before)
                else:
                    ids += self.register_object(obj, origin=loaded.origin)
            except ValueError as exc:
                raise RegistryError(f"{loaded.origin}: {exc}") from exc
        return ids

    # -- looking up --------------------------------------------------------------------------
    def get(self, leaf_id: str) -> LeafSpec:
        self._ensure()
        try:
            return self._specs[leaf_id]
        except KeyError:
            raise KeyError(
                f"no leaf '{leaf_id}' is registered{did_you_mean(leaf_id, self.ids())}"
                f" (registered: {', '.join(self.ids())})"
            ) from None

    def ids(self) -> tuple[str, ...]:
        self._ensure()
        return tuple(sorted(self._specs))

    def control(self, node_id: str) -> StandardNode | None:
        """The loader's node type for a registered control or decorator (None: not one)."""
        self._ensure()
        return self._nodes.get(node_id)

    def control_specs(self) -> tuple[ControlSpec, ...]:
        self._ensure()
        return tuple(self._controls[i] for i in sorted(self._controls))

    def is_foreign(self, node_id: str) -> bool:
        """Whether ``node_id`` is declared (by a palette) but has no implementation here."""
        self._ensure()
        spec = self._specs.get(node_id) or self._controls.get(node_id)
        return spec is not None and not spec.runnable

    def origin(self, node_id: str) -> str:
        self._ensure()
        spec = self._specs.get(node_id) or self._controls.get(node_id)
        return spec.origin if spec is not None else "digsite"

    def __contains__(self, leaf_id: object) -> bool:
        self._ensure()
        return leaf_id in self._specs

    def __iter__(self) -> Iterator[LeafSpec]:
        return iter(self._specs[i] for i in self.ids())

    def __len__(self) -> int:
        self._ensure()
        return len(self._specs)

    # -- variants ----------------------------------------------------------------------------
    def with_factories(self, factory: Callable[[LeafSpec], Any]) -> SkillRegistry:
        """A copy whose every leaf factory is ``factory(spec)`` (e.g. scripted test leaves)."""
        return SkillRegistry(
            (replace(spec, factory=factory(spec)) for spec in self),
            controls=self.control_specs(),
        )

    def with_palette(self, palette: Palette) -> SkillRegistry:
        """A copy that also declares a palette's nodes; IDs digsite already knows keep digsite's
        node (a palette re-declaring ``RecoveryNode`` or a registered leaf changes nothing)."""
        copy = SkillRegistry(self, controls=self.control_specs())
        known = {*STANDARD, *BUILTIN_LEAVES, *copy._specs, *copy._controls}
        for spec in palette.leaves:
            if spec.id not in known:
                copy.register(spec)
        for control in palette.controls:
            if control.id not in known:
                copy.register_control(control)
        return copy

    def build(
        self,
        leaf_id: str,
        *,
        name: str | None = None,
        namespace: str = "/",
        instantiate: bool = True,
        **ports: Any,
    ) -> Any:
        """Build one leaf from Python, exactly as the XML loader would.

        Port values are texts as in a tree file (``"{key}"``, ``"{=}"``, ``"0.5"``) or plain
        values (``0.5``, ``3``, ``True``), which are written as literals.
        """
        spec = BUILTIN_LEAVES[leaf_id] if leaf_id in BUILTIN_LEAVES else self.get(leaf_id)
        texts = {k: v if isinstance(v, str) else format_literal(v) for k, v in ports.items()}
        bound = bind_ports(spec.id, spec.ports, texts, Scope.root(namespace))
        if bound.problems:
            raise ValueError("; ".join(p.message for p in bound.problems))
        binding = PortBinding(
            spec,
            raw=bound.raw,
            bindings=bound.bindings,
            values=bound.values,
            namespace=namespace,
            client_name=name or spec.id,
        )
        factory = spec.load_factory() if instantiate else LeafStub
        return factory(name=name or spec.id, ports=binding)


def _port_xml(port: PortSpec) -> str:
    tag = {"input": "input_port", "output": "output_port", "inout": "inout_port"}[port.direction]
    attrs = f"name={quoteattr(port.name)}"
    cpp_type = groot_type(port.type)
    if cpp_type:
        attrs += f" type={quoteattr(cpp_type)}"
    if port.default is not None:
        attrs += f" default={quoteattr(format_literal(port.default))}"
    text = port.description
    choices = choices_of(port.type)
    if choices:
        text = (text + " " if text else "") + f"(one of: {', '.join(choices)})"
    return f"<{tag} {attrs}>{escape(text)}</{tag}>" if text else f"<{tag} {attrs}/>"


def model_entry_xml(
    kind: str,
    node_id: str,
    ports: tuple[PortSpec, ...],
    description: str = "",
    indent: str = "    ",
) -> str:
    """One ``<Action ID=...>`` element of a ``<TreeNodesModel>``."""
    body = [f"{indent}  {_port_xml(p)}" for p in ports]
    if description:
        body.append(f"{indent}  <description>{escape(description)}</description>")
    head = f"{indent}<{kind} ID={quoteattr(node_id)}"
    return f"{head}>\n" + "\n".join(body) + f"\n{indent}</{kind}>" if body else f"{head}/>"


def model_entries(registry: SkillRegistry) -> list[str]:
    """Model elements for every registered leaf and control and digsite's own (non-BT.CPP)
    standard controls."""
    entries: list[tuple[str, str, tuple[PortSpec, ...], str]]
    entries = [(s.kind, s.id, s.ports, s.description) for s in registry]
    entries += [(c.kind, c.id, c.ports, c.description) for c in registry.control_specs()]
    entries += [(n.kind, n.id, n.ports, n.description) for n in STANDARD.values() if not n.builtin]
    return [model_entry_xml(*e) for e in sorted(entries, key=lambda e: e[1])]


def nodes_model_xml(registry: SkillRegistry) -> str:
    """A Groot2 ``<TreeNodesModel>`` of every registered leaf and digsite control."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<root BTCPP_format="4">',
        "  <TreeNodesModel>",
        *model_entries(registry),
        "  </TreeNodesModel>",
        "</root>",
    ]
    return "\n".join(lines) + "\n"


def _load_default(registry: SkillRegistry) -> None:
    # The leaf modules import the skills (scipy, OMPL): only a registry in use loads them.
    for module_name in DIGSITE_LEAF_MODULES:
        for cls in leaf_classes(importlib.import_module(module_name)):
            registry.register_leaf(cls)
    registry.register_plugins()


REGISTRY = SkillRegistry(loader=_load_default)
