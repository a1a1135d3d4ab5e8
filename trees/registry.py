"""The skill registry: every leaf a tree file may name, with its typed ports.

Gymnasium-style: a ``LeafSpec`` names its factory as a ``"module:Class"`` string, imported only
when a tree is instantiated, so validating a tree file or drawing Groot2's palette never
imports a skill. ``REGISTRY`` holds digsite's leaves (``trees/leaves.py``); tests build
variants whose factories are scripted test leaves (``with_factories``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import replace
from typing import Any
from xml.sax.saxutils import escape, quoteattr

from trees.binding import bind_ports, did_you_mean
from trees.leaf import LeafStub
from trees.leaves import DIGSITE_LEAVES
from trees.nodes import BUILTIN_LEAVES, STANDARD
from trees.ports import PortBinding, Scope
from trees.specs import LeafSpec, PortSpec, choices_of, format_literal, groot_type

__all__ = ["REGISTRY", "LeafSpec", "PortBinding", "PortSpec", "SkillRegistry", "nodes_model_xml"]


class SkillRegistry:
    """Leaf IDs to ``LeafSpec``s."""

    def __init__(self, specs: Iterable[LeafSpec] = ()) -> None:
        self._specs: dict[str, LeafSpec] = {}
        for spec in specs:
            self.register(spec)

    def register(self, spec: LeafSpec, *, replace: bool = False) -> LeafSpec:
        """Add a leaf; re-registering an ID is an error unless ``replace``."""

        if spec.id in STANDARD or spec.id in BUILTIN_LEAVES:
            raise ValueError(f"'{spec.id}' is a standard BehaviorTree.CPP node; pick another ID")
        if spec.id in self._specs and not replace:
            raise ValueError(f"leaf '{spec.id}' is already registered (pass replace=True)")
        self._specs[spec.id] = spec
        return spec

    def get(self, leaf_id: str) -> LeafSpec:
        try:
            return self._specs[leaf_id]
        except KeyError:
            raise KeyError(
                f"no leaf '{leaf_id}' is registered{did_you_mean(leaf_id, self.ids())}"
                f" (registered: {', '.join(self.ids())})"
            ) from None

    def ids(self) -> tuple[str, ...]:
        return tuple(sorted(self._specs))

    def __contains__(self, leaf_id: object) -> bool:
        return leaf_id in self._specs

    def __iter__(self) -> Iterator[LeafSpec]:
        return iter(self._specs[i] for i in self.ids())

    def __len__(self) -> int:
        return len(self._specs)

    def with_factories(self, factory: Callable[[LeafSpec], Any]) -> SkillRegistry:
        """A copy whose every factory is ``factory(spec)`` (e.g. scripted test leaves)."""
        return SkillRegistry(replace(spec, factory=factory(spec)) for spec in self)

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
    """Model elements for every registered leaf and digsite's own (non-BT.CPP) controls."""

    entries: list[tuple[str, str, tuple[PortSpec, ...], str]]
    entries = [(s.kind, s.id, s.ports, s.description) for s in registry]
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


def _default_registry() -> SkillRegistry:
    return SkillRegistry(DIGSITE_LEAVES)


REGISTRY = _default_registry()
