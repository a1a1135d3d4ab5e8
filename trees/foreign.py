"""Foreign nodes: the nodes of another executive's palette (a ``<TreeNodesModel>`` file).

``read_palette(path)`` turns every ``<Action|Condition|Control|Decorator ID=...>`` of a
TreeNodesModel (Nav2's ``nav2_tree_nodes.xml``, a Groot2 palette, digsite's own
``trees nodes-model``) into a spec that is not runnable: trees written for that executive
then validate structurally (IDs, kinds, child counts, port names, typed literals) while a run
refuses them, naming each node it cannot run. A palette cannot mark a port optional, and BT.CPP
does not require an input at load time either, so no foreign port is mandatory.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import py_trees

from base.errors import TreeFileError, TreeFileErrors
from trees._base import Behaviour
from trees.reasons import fail
from trees.specs import ControlSpec, LeafSpec, PortSpec, PortType
from trees.xml_document import PORT_TAGS as DOCUMENT_PORT_TAGS
from trees.xml_parse import XmlElement, read_xml

KINDS = ("Action", "Condition", "Control", "Decorator")
# BT.CPP's port tags, and Nav2's palette's ``bidirectional_port`` (BT.CPP 3's name for inout)
PORT_TAGS = {**DOCUMENT_PORT_TAGS, "bidirectional_port": "inout"}

# C++ port types a palette writes, as digsite port types (anything else: untyped).
_CPP_TYPES: dict[str, PortType] = {
    "bool": bool,
    "double": float,
    "float": float,
    "int": int,
    "unsigned int": int,
    "unsigned": int,
    "long": int,
    "unsigned long": int,
    "int64_t": int,
    "uint64_t": int,
    "int32_t": int,
    "uint32_t": int,
    "uint16_t": int,
    "uint8_t": int,
    "size_t": int,
    "std::string": str,
    "std::basic_string<char, std::char_traits<char>, std::allocator<char> >": str,
    "std::chrono::milliseconds": int,
}


@dataclass(frozen=True)
class Palette:
    """The nodes a palette file declares, as specs that validate but do not run."""

    file: str
    leaves: tuple[LeafSpec, ...] = ()
    controls: tuple[ControlSpec, ...] = ()
    subtrees: tuple[str, ...] = field(default_factory=tuple)

    def __len__(self) -> int:
        return len(self.leaves) + len(self.controls)


class ForeignNode(py_trees.composites.Composite):
    """Stands in for a foreign control or decorator in a tree that is only checked or drawn."""

    def __init__(
        self, name: str, node_id: str, children: list[Behaviour], origin: str = "a palette"
    ) -> None:
        super().__init__(name=name, children=list(children))
        self.node_id = node_id
        self.origin = origin
        self.failure_reason: str | None = None

    def tick(self) -> Iterator[Behaviour]:
        self.status = fail(self, f"{self.node_id} '{self.name}' is a foreign node: it cannot run")
        yield self


def port_type(cpp_type: str | None) -> PortType:
    """The digsite port type for a palette's C++ ``type`` attribute ("any" when unknown)."""
    if cpp_type is None:
        return "any"
    return _CPP_TYPES.get(" ".join(cpp_type.split()), "any")


def _port(el: XmlElement) -> PortSpec:
    name = el.attrs.get("name", "")
    try:
        return PortSpec(
            name,
            PORT_TAGS[el.tag],  # type: ignore[arg-type]
            port_type(el.attrs.get("type")),
            default=el.attrs.get("default"),
            required=False,
            description=" ".join(el.text.split()),
        )
    except (TypeError, ValueError) as exc:
        raise TreeFileError(
            f"<{el.tag} name={name!r}>: {exc}",
            file=el.file,
            line=el.line,
            field="name" if "name" in str(exc) else "default",
            valid="a port name (an identifier) and a default of the port's type",
        ) from None


def _entry(el: XmlElement, origin: str) -> LeafSpec | ControlSpec:
    node_id = el.attrs.get("ID", "")
    ports, problems = [], []
    for child in el.children:
        if child.tag in PORT_TAGS:
            try:
                ports.append(_port(child))
            except TreeFileError as exc:
                problems.append(exc)
    if problems:
        raise TreeFileErrors(problems)
    description = " ".join(
        " ".join(c.text.split()) for c in el.children if c.tag == "description"
    ).strip()
    try:
        if el.tag in ("Action", "Condition"):
            return LeafSpec(
                node_id,
                el.tag,  # type: ignore[arg-type]
                ports=tuple(ports),
                description=description,
                origin=origin,
                runnable=False,
            )
        return ControlSpec(
            node_id,
            el.tag,  # type: ignore[arg-type]
            ports=tuple(ports),
            description=description,
            origin=origin,
            runnable=False,
        )
    except ValueError as exc:
        raise TreeFileError(
            str(exc), file=el.file, line=el.line, field="ID", valid="an identifier"
        ) from None


def read_palette(path: str | Path) -> Palette:
    """Every node a TreeNodesModel file declares (``TreeFileErrors`` for each bad entry)."""
    file = Path(path)
    root = read_xml(file)
    origin = f"palette {file.name}"
    if root.tag != "root" or not root.child_elements("TreeNodesModel"):
        raise TreeFileError(
            "not a palette: no <TreeNodesModel> under <root>",
            file=file,
            line=root.line,
            valid='<root BTCPP_format="4"><TreeNodesModel> <Action ID="..."/> ...',
        )
    leaves: dict[str, LeafSpec] = {}
    controls: dict[str, ControlSpec] = {}
    subtrees: list[str] = []
    errors: list[TreeFileError] = []
    for model in root.child_elements("TreeNodesModel"):
        for el in model.children:
            if el.tag == "SubTree":
                subtrees.append(el.attrs.get("ID", ""))
                continue
            if el.tag not in KINDS:
                errors.append(
                    TreeFileError(
                        f"unexpected <{el.tag}> in <TreeNodesModel>",
                        file=el.file,
                        line=el.line,
                        valid=", ".join(f"<{k} ID=...>" for k in (*KINDS, "SubTree")),
                    )
                )
                continue
            try:
                spec = _entry(el, origin)
            except TreeFileErrors as exc:
                errors.extend(exc.errors)
                continue
            except TreeFileError as exc:
                errors.append(exc)
                continue
            if spec.id in leaves or spec.id in controls:
                errors.append(
                    TreeFileError(
                        f"{spec.id} is declared twice", file=el.file, line=el.line, field="ID"
                    )
                )
            elif isinstance(spec, LeafSpec):
                leaves[spec.id] = spec
            else:
                controls[spec.id] = spec
    if errors:
        raise errors[0] if len(errors) == 1 else TreeFileErrors(errors)
    return Palette(str(file), tuple(leaves.values()), tuple(controls.values()), tuple(subtrees))
