"""Build py_trees nodes from parsed tree-file elements (the loader's workhorse).

``Builder`` walks a ``<BehaviorTree>``: standard nodes from ``trees.nodes``, leaves from the
skill registry with their ports bound and type-checked, ``<SubTree>`` instances in their own
blackboard scopes. Problems are collected (``errors``) so a file reports all of them at once.
"""

from __future__ import annotations

import re
import uuid
from dataclasses import dataclass, field
from typing import Any

from base.errors import RegistryError, TreeFileError
from trees._base import Behaviour
from trees.binding import bind_ports, did_you_mean
from trees.decorators import Scripted, SubTreeNode
from trees.leaf import LeafStub
from trees.nodes import (
    BUILTIN_LEAVES,
    SKIP_AWARE,
    STANDARD,
    UNSUPPORTED,
    BuildContext,
    StandardNode,
    can_skip,
)
from trees.ports import (
    Binding,
    BlackboardKey,
    Literal,
    PortBinding,
    Scope,
    check_key,
    pointer_key,
)
from trees.registry import SkillRegistry
from trees.script_env import ENUMS, BlackboardEnv, FromBlackboard, attribute_span
from trees.scripting import Script, ScriptError, parse_script
from trees.specs import IDENTIFIER, LeafSpec, LiteralError, convert_literal, is_pointer, type_name
from trees.xml_document import TreeDocument
from trees.xml_parse import XmlElement

EXPLICIT = ("Action", "Condition", "Control", "Decorator")
METADATA = frozenset({"_uid", "_fullpath", "_description"})  # Groot2 / logger bookkeeping
SCRIPTED = frozenset(
    {
        "_skipIf",
        "_successIf",
        "_failureIf",
        "_while",
        "_onSuccess",
        "_onFailure",
        "_onHalted",
        "_post",
    }
)
MAX_NODES = 50_000
MAX_ERRORS = 50


@dataclass(frozen=True)
class SourceLocation:
    file: str
    line: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}"


@dataclass
class _KeyUse:
    type: Any
    who: str
    where: SourceLocation


@dataclass
class Builder:
    doc: TreeDocument
    registry: SkillRegistry
    namespace: str
    instantiate: bool
    errors: list[TreeFileError] = field(default_factory=list)
    sources: dict[uuid.UUID, SourceLocation] = field(default_factory=dict)
    key_uses: dict[str, _KeyUse] = field(default_factory=dict)
    node_count: int = 0
    subtree_count: int = 0
    # Keys a port of the tree points at: BT.CPP creates these entries when it builds the tree,
    # so a script may assign them with '=' before anyone wrote them.
    declared: set[str] = field(default_factory=set)

    # -- reporting ---------------------------------------------------------------------------
    def error(
        self, el: XmlElement, message: str, *, field: str | None = None, valid: str | None = None
    ) -> None:
        if len(self.errors) < MAX_ERRORS:
            self.errors.append(
                TreeFileError(message, file=el.file, line=el.line, field=field, valid=valid)
            )

    def added(self, node: Behaviour, el: XmlElement) -> Behaviour:
        self.node_count += 1
        if self.node_count > MAX_NODES:
            raise TreeFileError(
                f"the tree expands to more than {MAX_NODES} nodes (SubTrees "
                "are copied where they are used)",
                file=el.file,
                line=el.line,
            )
        self.sources[node.id] = SourceLocation(el.file, el.line)
        return node

    # -- trees and nodes ---------------------------------------------------------------------
    def tree(self, tree_id: str, scope: Scope, stack: list[str]) -> Behaviour | None:
        el = self.doc.trees[tree_id]
        if len(el.children) != 1:
            return None  # reported while collecting
        return self.node(el.children[0], scope, [*stack, tree_id])

    def main(self, tree_id: str, scope: Scope) -> Behaviour | None:
        """The main tree; one with a SubTree model runs as if called with its defaults."""
        model = self.doc.subtree_models.get(tree_id, {})
        defaults = {p.name: p.default for p in model.values() if p.default is not None}
        if not defaults:
            return self.tree(tree_id, scope, [])
        el = self.doc.trees[tree_id]
        remaps = self.resolve_remaps(el, defaults, scope)
        child = self.tree(tree_id, scope.child(f"{tree_id}_0", remaps or {}, True), [])
        if child is None or remaps is None:
            return None
        node = SubTreeNode(
            tree_id,
            child,
            tree_id,
            remapping=defaults,
            autoremap=True,
            namespace=f"{scope.namespace}{tree_id}_0/",
        )
        return self.added(node, el)

    def node(self, el: XmlElement, scope: Scope, stack: list[str]) -> Behaviour | None:
        built = self.plain_node(el, scope, stack)
        scripts = self.conditions(el)
        if built is None or not scripts:
            return built
        return Scripted(built, scripts, self.env(scope))

    def env(self, scope: Scope) -> BlackboardEnv:
        return BlackboardEnv(scope, self.declared, ENUMS)

    def script(self, el: XmlElement, attr: str) -> Script:
        text = el.attrs[attr]
        return parse_script(text, span=attribute_span(el.file, el.line, attr, text), field=attr)

    def conditions(self, el: XmlElement) -> dict[str, Script]:
        """The pre/post-condition scripts written on a node (``_skipIf``, ``_post``, ...)."""
        scripts = {}
        for attr in SCRIPTED:
            if attr in el.attrs:
                try:
                    scripts[attr] = self.script(el, attr)
                except ScriptError as exc:
                    if len(self.errors) < MAX_ERRORS:
                        self.errors.append(exc)
        return scripts

    def plain_node(self, el: XmlElement, scope: Scope, stack: list[str]) -> Behaviour | None:
        if el.tag == "SubTree":
            return self.subtree(el, scope, stack)
        node_id = self.node_id(el)
        if node_id is None:
            return None
        texts = self.port_texts(el, node_id)
        name = el.attrs.get("name", node_id)
        if self.instantiate and self.registry.is_foreign(node_id):
            self.foreign(el, node_id, scope, stack)
            return None
        if node_id in STANDARD:
            return self.standard(STANDARD[node_id], el, name, texts, scope, stack)
        control = self.registry.control(node_id)
        if control is not None:
            return self.standard(control, el, name, texts, scope, stack)
        if node_id in BUILTIN_LEAVES:
            return self.leaf(BUILTIN_LEAVES[node_id], el, name, texts, scope, builtin=True)
        if node_id in self.registry:
            return self.leaf(self.registry.get(node_id), el, name, texts, scope)
        self.unknown(el, node_id)
        for child in el.children:  # still report what is wrong below an unknown node
            self.node(child, scope, stack)
        return None

    def node_id(self, el: XmlElement) -> str | None:
        if el.tag in EXPLICIT:
            node_id = el.attrs.get("ID")
            if not node_id:
                self.error(
                    el,
                    f"<{el.tag}> needs an ID attribute",
                    field="ID",
                    valid=f'<{el.tag} ID="..."/> or the compact <NodeID .../>',
                )
                return None
            kind = self.kind_of(node_id)
            if kind is not None and kind != el.tag:
                article = "an" if kind[0] in "AEIOU" else "a"
                self.error(
                    el,
                    f"{node_id} is {article} {kind}, not a {el.tag}",
                    field="ID",
                    valid=f'<{kind} ID="{node_id}"/> or <{node_id}/>',
                )
            return node_id
        if "ID" in el.attrs:
            self.error(
                el,
                f"<{el.tag}> must not have an ID attribute (only <Action>, "
                "<Condition>, <Control>, <Decorator> and <SubTree> take one)",
                field="ID",
                valid=f"<{el.tag} .../>",
            )
        return el.tag

    def kind_of(self, node_id: str) -> str | None:
        if node_id in STANDARD:
            return STANDARD[node_id].kind
        control = self.registry.control(node_id)
        if control is not None:
            return control.kind
        if node_id in BUILTIN_LEAVES:
            return BUILTIN_LEAVES[node_id].kind
        if node_id in self.registry:
            return self.registry.get(node_id).kind
        return None

    def port_texts(self, el: XmlElement, node_id: str) -> dict[str, str]:
        texts = {}
        for key, value in el.attrs.items():
            if key in ("ID", "name") or key in METADATA:
                continue
            if key in SCRIPTED:
                continue  # evaluated around the node (Scripted), see conditions()
            texts[key] = value
        return texts

    def unknown(self, el: XmlElement, node_id: str) -> None:
        if node_id in self.doc.trees:
            self.error(
                el,
                f"'{node_id}' is a BehaviorTree; call it as a subtree",
                valid=f'<SubTree ID="{node_id}"/>',
            )
        elif node_id in UNSUPPORTED:
            self.error(el, f"{node_id}: {UNSUPPORTED[node_id]}", valid=self.valid_ids())
        else:
            options = [
                *STANDARD,
                *BUILTIN_LEAVES,
                *self.registry.ids(),
                *(c.id for c in self.registry.control_specs()),
                *self.doc.trees,
            ]
            self.error(
                el,
                f"unknown node '{node_id}'{did_you_mean(node_id, options)}",
                valid=self.valid_ids(),
            )

    def valid_ids(self) -> str:
        controls = [c.id for c in self.registry.control_specs()]
        return (
            f"standard nodes: {', '.join([*STANDARD, *BUILTIN_LEAVES])}; registered leaves: "
            f"{', '.join(self.registry.ids())}; "
            + (f"registered controls: {', '.join(controls)}; " if controls else "")
            + f"SubTree IDs: {', '.join(self.doc.trees) or 'none'}"
        )

    def foreign(self, el: XmlElement, node_id: str, scope: Scope, stack: list[str]) -> None:
        """A node a palette declares but digsite cannot run: refused (with those below it)."""
        self.error(
            el,
            f"{node_id} cannot run: it is a foreign node (declared by "
            f"{self.registry.origin(node_id)}) that digsite has no implementation of",
            valid="a tree of digsite's nodes (digsite trees nodes-model); foreign nodes "
            "only validate (digsite trees validate --nodes-model)",
        )
        for child in el.children:
            self.node(child, scope, stack)

    def children_count(self, spec: StandardNode, el: XmlElement) -> bool:
        n, lo, hi = len(el.children), spec.min_children, spec.max_children
        if n >= lo and (hi is None or n <= hi):
            return True
        wanted = (
            f"exactly {lo}" if lo == hi else f"at least {lo}" if hi is None else f"{lo} to {hi}"
        )
        if hi == 0:
            wanted = "no"
        self.error(
            el, f"{spec.id} takes {wanted} child node(s), it has {n}", valid=spec.description
        )
        return False

    def standard(
        self,
        spec: StandardNode,
        el: XmlElement,
        name: str,
        texts: dict[str, str],
        scope: Scope,
        stack: list[str],
    ) -> Behaviour | None:
        before = len(self.errors)
        # standard nodes read a {key} parameter when they need it (FromBlackboard); a registered
        # control's parameters are literals, a foreign control's may point anywhere (validated)
        literal_only = spec.id not in STANDARD and not self.registry.is_foreign(spec.id)
        bound = bind_ports(spec.id, spec.ports, texts, scope, literal_only=literal_only)
        for p in bound.problems:
            self.error(el, p.message, field=p.field, valid=p.valid)
        values = self.parameters(spec, el, bound.values, bound.bindings)
        counted = self.children_count(spec, el)
        children = [self.node(child, scope, stack) for child in el.children]
        if not bound.problems and counted and spec.check is not None:
            problem = spec.check(values, len(el.children))
            if problem:
                self.error(el, f"{spec.id}: {problem}")
        if len(self.errors) > before or any(c is None for c in children):
            return None
        kids = [c for c in children if c is not None]
        try:
            if spec.id in SKIP_AWARE and any(can_skip(c) for c in kids):
                built = SKIP_AWARE[spec.id](name, kids)
            elif (build_ctx := getattr(spec, "build_ctx", None)) is not None:  # controls: none
                ctx = BuildContext(
                    scope, self.env(scope), dict(texts), lambda a: self.script(el, a)
                )
                built = build_ctx(name, kids, values, ctx)
            else:
                built = spec.build(name, kids, values)
        except ScriptError as exc:
            self.errors.append(exc)
            return None
        except ValueError as exc:
            self.error(el, f"{spec.id}: {exc}")
            return None
        return self.added(built, el)

    def parameters(
        self, spec: StandardNode, el: XmlElement, values: dict[str, Any], bindings: dict[str, Any]
    ) -> dict[str, Any]:
        """Typed literals, and ``FromBlackboard`` for parameters written as ``{key}`` (BT.CPP
        reads those with getInput when it needs them)."""
        out = dict(values)
        for port_name, binding in bindings.items():
            if port_name in out or not isinstance(binding, BlackboardKey):
                continue
            text = el.attrs.get(port_name, "")
            if port_name in getattr(spec, "literal_ports", ()):
                self.error(
                    el,
                    f"{spec.id}.{port_name}={text} must be written in the tree file, not read "
                    "from the blackboard",
                    field=port_name,
                    valid=f'{port_name}="..."',
                )
                continue
            port = next(p for p in spec.ports if p.name == port_name)
            out[port_name] = FromBlackboard(binding.key, text, port.type, f"{spec.id} '{el.line}'")
            self.declared.add(binding.key)
        return out

    def leaf(
        self,
        spec: LeafSpec,
        el: XmlElement,
        name: str,
        texts: dict[str, str],
        scope: Scope,
        *,
        builtin: bool = False,
    ) -> Behaviour | None:
        if el.children:
            self.error(
                el,
                f"{spec.id} is a leaf ({spec.kind}) and takes no child nodes, it has "
                f"{len(el.children)}",
            )
        bound = bind_ports(spec.id, spec.ports, texts, scope)
        for p in bound.problems:
            self.error(el, p.message, field=p.field, valid=p.valid)
        typed_ok = self.check_key_types(spec, bound.bindings, el)
        if bound.problems or el.children or not typed_ok:
            return None
        binding = PortBinding(
            spec,
            raw=bound.raw,
            bindings=bound.bindings,
            values=bound.values,
            namespace=self.namespace,
            client_name=name,
        )
        self.declared.update(b.key for b in bound.bindings.values() if isinstance(b, BlackboardKey))
        if self.instantiate or builtin:
            factory: Any = spec.load_factory()
            node = factory(name=name, ports=binding)
            if not isinstance(node, Behaviour):
                raise RegistryError(
                    f"leaf {spec.id}: its factory returned a "
                    f"{type(node).__name__}, not a py_trees Behaviour"
                )
        else:
            node = LeafStub(name=name, ports=binding)
        if spec.id == "SetBlackboard":
            self.set_blackboard(node, el, texts, scope)
        return self.added(node, el)

    def set_blackboard(
        self, node: Behaviour, el: XmlElement, texts: dict[str, str], scope: Scope
    ) -> None:
        """BT.CPP's SetBlackboard: ``output_key`` is the entry's name, resolved in the node's
        scope; digsite's old ``output_key="{name}"`` still writes ``name``, with a warning."""
        text = texts.get("output_key", "").strip()
        node.key_types = self.key_uses  # type: ignore[attr-defined]
        if is_pointer(text):
            self.doc.warnings.append(
                f'{el.file}:{el.line}: SetBlackboard output_key="{text}" is digsite\'s old form '
                "(deprecated): BT.CPP reads output_key as the entry's name and refuses this "
                f'tree; write output_key="{pointer_key(text, "output_key")}"'
            )
            return
        binding = scope.resolve(text)
        if isinstance(binding, BlackboardKey):
            node.target_key = binding.key  # type: ignore[attr-defined]
            self.declared.add(binding.key)
        else:
            self.error(
                el,
                f"SetBlackboard output_key='{text}' is set to the literal '{binding.text}' by the "
                "enclosing <SubTree>; it needs an entry to write",
                field="output_key",
            )

    def check_key_types(self, spec: LeafSpec, bindings: dict[str, Binding], el: XmlElement) -> bool:
        ok = True
        for port_name, binding in bindings.items():
            port = spec.port(port_name)
            if not isinstance(binding, BlackboardKey) or port is None or port.type == "any":
                continue
            use = _KeyUse(port.type, f"{spec.id}.{port_name}", SourceLocation(el.file, el.line))
            first = self.key_uses.setdefault(binding.key, use)
            if first.type != port.type and first.type != "any":
                ok = False
                self.error(
                    el,
                    f"blackboard key {binding.key} is {type_name(first.type)} for "
                    f"{first.who} ({first.where}) but {type_name(port.type)} for "
                    f"{use.who}",
                    field=port_name,
                    valid="one type per blackboard key (use another key)",
                )
        return ok

    # -- subtrees ----------------------------------------------------------------------------
    def subtree(self, el: XmlElement, scope: Scope, stack: list[str]) -> Behaviour | None:
        sub_id = el.attrs.get("ID")
        if not sub_id:
            self.error(
                el, "<SubTree> needs an ID attribute", field="ID", valid='<SubTree ID="TreeID"/>'
            )
            return None
        if el.children:
            self.error(
                el, f'<SubTree ID="{sub_id}"> must not have child nodes, it has {len(el.children)}'
            )
        if sub_id not in self.doc.trees:
            hint = did_you_mean(sub_id, list(self.doc.trees))
            self.error(
                el,
                f"no BehaviorTree '{sub_id}'{hint}",
                field="ID",
                valid=", ".join(self.doc.trees) or "no trees defined",
            )
            return None
        if sub_id in stack:
            self.error(
                el,
                f"SubTree '{sub_id}' includes itself: {' -> '.join([*stack, sub_id])}",
                field="ID",
                valid="a tree may not contain itself, directly or through others",
            )
            return None
        remapping, autoremap = self.remapping(el, sub_id)
        remaps = self.resolve_remaps(el, remapping, scope)
        if remaps is None or el.children:
            return None
        name = el.attrs.get("name", sub_id)
        self.subtree_count += 1
        component = f"{re.sub(r'[^A-Za-z0-9_]', '_', name)}_{self.subtree_count}"
        child_scope = scope.child(component, remaps, autoremap)
        child = self.tree(sub_id, child_scope, stack)
        if child is None:
            return None
        node = SubTreeNode(
            name,
            child,
            sub_id,
            remapping=remapping,
            autoremap=autoremap,
            namespace=child_scope.namespace,
        )
        return self.added(node, el)

    def remapping(self, el: XmlElement, sub_id: str) -> tuple[dict[str, str], bool]:
        autoremap = False
        remapping: dict[str, str] = {}
        for key, value in self.port_texts(el, f"SubTree {sub_id}").items():
            if key == "_autoremap":
                try:
                    autoremap = bool(convert_literal(value, bool))
                except LiteralError as exc:
                    self.error(el, f"_autoremap: {exc}", field="_autoremap", valid="true or false")
                continue
            if not IDENTIFIER.match(key) or key.startswith("_"):
                self.error(
                    el,
                    f"'{key}' is not a port name a SubTree can remap",
                    field=key,
                    valid="letters, digits and '_', not starting with '_'",
                )
                continue
            remapping[key] = value
        model = self.doc.subtree_models.get(sub_id, {})
        for port in model.values():
            if port.name in remapping or autoremap:
                continue
            if port.default is None:
                self.error(
                    el,
                    f"SubTree '{sub_id}' declares the port '{port.name}' in its "
                    "<TreeNodesModel> without a default, and it is not remapped here",
                    field=port.name,
                    valid=f'{port.name}="{{{port.name}}}"',
                )
            else:
                remapping[port.name] = port.default
        return remapping, autoremap

    def resolve_remaps(
        self, el: XmlElement, remapping: dict[str, str], scope: Scope
    ) -> dict[str, Binding] | None:
        remaps: dict[str, Binding] = {}
        ok = True
        for key, text in remapping.items():
            if not is_pointer(text):
                remaps[key] = Literal(text)
                continue
            parent_key = pointer_key(text, key)
            problem = check_key(parent_key)
            if problem:
                ok = False
                self.error(
                    el, f"SubTree port '{key}': {problem}", field=key, valid="{key}, {=} or {@key}"
                )
                continue
            remaps[key] = scope.resolve(parent_key)
        return remaps if ok else None
