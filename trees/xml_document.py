"""Collect a tree file and its ``<include>``s into one set of ``<BehaviorTree>`` definitions.

Includes resolve relative to the including file (as BT.CPP v4 does) and must stay inside the
allowed tree directories (real paths, so a symlink cannot escape); an include cycle is an
error and a file included twice is read once. ``<TreeNodesModel>`` (Groot2 saves one with
every tree) is accepted: its ``<SubTree>`` models give subtree ports and defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from base.errors import TreeFileError
from trees.binding import did_you_mean
from trees.xml_parse import XmlElement, read_xml

TOP_LEVEL = ("BehaviorTree", "include", "TreeNodesModel")
MODEL_KINDS = ("Action", "Condition", "Control", "Decorator", "SubTree")
PORT_TAGS = {"input_port": "input", "output_port": "output", "inout_port": "inout"}


def library_dir() -> Path:
    return Path(__file__).resolve().parent / "library"


@dataclass(frozen=True)
class SubtreePort:
    name: str
    direction: str
    default: str | None


@dataclass
class TreeDocument:
    """Every ``<BehaviorTree>`` reachable from one file, with where each came from."""

    main_file: str
    trees: dict[str, XmlElement] = field(default_factory=dict)
    main_file_trees: list[str] = field(default_factory=list)
    subtree_models: dict[str, dict[str, SubtreePort]] = field(default_factory=dict)
    node_models: dict[str, XmlElement] = field(default_factory=dict)
    main_tree_attr: tuple[str, XmlElement] | None = None
    files: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    errors: list[TreeFileError] = field(default_factory=list)

    def error(
        self, el: XmlElement, message: str, *, field: str | None = None, valid: str | None = None
    ) -> None:
        self.errors.append(
            TreeFileError(message, file=el.file, line=el.line, field=field, valid=valid)
        )


class _Collector:
    def __init__(self, doc: TreeDocument, tree_dirs: list[Path], reserved_ids: set[str]):
        self.doc = doc
        self.tree_dirs = [d.resolve() for d in tree_dirs]
        self.reserved_ids = reserved_ids
        self.seen: set[Path] = set()
        self.unnamed = 0

    def document(
        self, root: XmlElement, base_dir: Path, stack: list[Path], *, is_main: bool
    ) -> None:
        doc = self.doc
        doc.files.append(root.file)
        if root.tag != "root":
            doc.error(
                root,
                f"the document element is <{root.tag}>; a tree file starts with "
                '<root BTCPP_format="4">',
                valid='<root BTCPP_format="4">',
            )
            return
        self._format(root)
        if is_main and "main_tree_to_execute" in root.attrs:
            doc.main_tree_attr = (root.attrs["main_tree_to_execute"], root)
        models = root.child_elements("TreeNodesModel")
        for extra in models[1:]:
            doc.error(extra, "only one <TreeNodesModel> is allowed per file")
        unnamed = [t for t in root.child_elements("BehaviorTree") if "ID" not in t.attrs]
        for child in root.children:
            if child.tag == "include":
                self.include(child, base_dir, stack)
            elif child.tag == "BehaviorTree":
                self.behavior_tree(child, is_main, several=len(unnamed) > 1)
            elif child.tag == "TreeNodesModel":
                self.model(child)
            else:
                doc.error(
                    child,
                    f"unexpected <{child.tag}> at the top level"
                    f"{did_you_mean(child.tag, TOP_LEVEL)}",
                    valid=", ".join(f"<{t}>" for t in TOP_LEVEL),
                )

    def _format(self, root: XmlElement) -> None:
        fmt = root.attrs.get("BTCPP_format")
        if fmt is None:
            self.doc.warnings.append(
                f"{root.file}:{root.line}: <root> has no BTCPP_format "
                'attribute; reading it as BTCPP_format="4"'
            )
        elif fmt.strip() != "4":
            self.doc.error(
                root,
                f'BTCPP_format="{fmt}" is not supported',
                field="BTCPP_format",
                valid='BTCPP_format="4" (BehaviorTree.CPP v4 / Groot2)',
            )

    def behavior_tree(self, el: XmlElement, is_main: bool, *, several: bool) -> None:
        doc = self.doc
        tree_id = el.attrs.get("ID")
        if tree_id is None:
            if several:
                doc.error(
                    el,
                    "<BehaviorTree> needs an ID when a file holds several trees",
                    field="ID",
                    valid='<BehaviorTree ID="MainTree">',
                )
                return
            tree_id = f"BehaviorTree_{self.unnamed}"
            self.unnamed += 1
        if tree_id in self.reserved_ids:
            doc.error(
                el,
                f"BehaviorTree ID '{tree_id}' is the name of a node type; pick another ID",
                field="ID",
            )
            return
        if len(el.children) != 1:
            doc.error(
                el,
                f'<BehaviorTree ID="{tree_id}"> must have exactly one child, '
                f"it has {len(el.children)}",
                valid="one root node, e.g. <Sequence> around the others",
            )
        if tree_id in doc.trees:
            first = doc.trees[tree_id]
            doc.error(
                el,
                f"BehaviorTree '{tree_id}' is defined twice (first at {first.file}:{first.line})",
                field="ID",
            )
            return
        doc.trees[tree_id] = el
        if is_main:
            doc.main_file_trees.append(tree_id)

    def include(self, el: XmlElement, base_dir: Path, stack: list[Path]) -> None:
        doc = self.doc
        path_text = el.attrs.get("path")
        if not path_text:
            doc.error(
                el,
                "<include> needs a path attribute",
                field="path",
                valid='<include path="common.xml"/> (relative to this file)',
            )
            return
        if "ros_pkg" in el.attrs:
            doc.error(
                el,
                "<include ros_pkg=...> is not supported",
                field="ros_pkg",
                valid="a path relative to the including file",
            )
            return
        target = (base_dir / path_text).resolve()
        if not any(target.is_relative_to(d) for d in self.tree_dirs):
            doc.error(
                el,
                f"include '{path_text}' resolves to {target}, outside the allowed tree directories",
                field="path",
                valid=", ".join(str(d) for d in self.tree_dirs),
            )
            return
        if target in stack:
            chain = " -> ".join(p.name for p in [*stack, target])
            doc.error(
                el,
                f"include cycle: {chain}",
                field="path",
                valid="a file may not include itself, directly or through others",
            )
            return
        if target in self.seen:
            return
        self.seen.add(target)
        try:
            root = read_xml(target)
        except TreeFileError as exc:
            doc.error(el, f"include '{path_text}': {exc}", field="path")
            return
        self.document(root, target.parent, [*stack, target], is_main=False)

    def model(self, el: XmlElement) -> None:
        for entry in el.children:
            if entry.tag not in MODEL_KINDS:
                self.doc.error(
                    entry,
                    f"unexpected <{entry.tag}> in <TreeNodesModel>",
                    valid=", ".join(f"<{k} ID=...>" for k in MODEL_KINDS),
                )
                continue
            node_id = entry.attrs.get("ID")
            if not node_id:
                self.doc.error(entry, f"<{entry.tag}> in <TreeNodesModel> needs an ID", field="ID")
                continue
            ports = self.model_ports(entry)
            if entry.tag == "SubTree":
                self.doc.subtree_models[node_id] = ports
            else:
                self.doc.node_models[node_id] = entry

    def model_ports(self, entry: XmlElement) -> dict[str, SubtreePort]:
        ports: dict[str, SubtreePort] = {}
        for port in entry.children:
            if port.tag not in PORT_TAGS:
                continue  # <description>, <MetadataFields>: for Groot2 only
            name = port.attrs.get("name")
            if not name:
                self.doc.error(port, f"<{port.tag}> needs a name", field="name")
                continue
            ports[name] = SubtreePort(name, PORT_TAGS[port.tag], port.attrs.get("default"))
        return ports


def collect_document(
    root: XmlElement,
    *,
    base_dir: Path,
    tree_dirs: list[Path],
    reserved_ids: set[str],
    path: Path | None = None,
) -> TreeDocument:
    """Gather ``root``'s trees and those of its includes; problems go to ``doc.errors``."""
    doc = TreeDocument(main_file=root.file)
    collector = _Collector(doc, tree_dirs, reserved_ids)
    stack = [path.resolve()] if path is not None else []
    if path is not None:
        collector.seen.add(path.resolve())
    collector.document(root, base_dir, stack, is_main=True)
    return doc
