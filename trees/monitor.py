"""A running tree as Groot2 sees it: the tree XML with ``_uid``s and the status of each node.

``MonitorTree(root)`` numbers every node in the order BehaviorTree.CPP creates them when it
loads the same XML (depth first, a node before its children, a ``<SubTree>`` node before the
tree it calls, from 1), so the uids are stable for a tree and match what BT.CPP gives the
exported file. ``xml`` is what ``Groot2Publisher`` answers a full-tree request with
(``WriteTreeToXML(tree, true)``): one ``<BehaviorTree>`` per subtree instance, in creation
order, each node with ``_uid`` and ``_fullpath``, and the ``<TreeNodesModel>`` of the nodes
Groot2 does not know. ``status_buffer()`` is the status reply: per node a little-endian
``uint16`` uid and a ``uint8`` status (BT.CPP's IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3; an
idle node that ran before is ``10 +`` its last status, as BT.CPP's publisher writes it).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any
from xml.sax.saxutils import quoteattr

import py_trees
from py_trees.common import Status

from trees._base import Behaviour
from trees.decorators import SubTreeNode
from trees.nodes import STANDARD, describe
from trees.registry import model_entry_xml

IDLE, RUNNING, SUCCESS, FAILURE = 0, 1, 2, 3
IDLE_AFTER = 10  # BT.CPP's publisher: an idle node that ran shows 10 + its last status
_CODES = {Status.RUNNING: RUNNING, Status.SUCCESS: SUCCESS, Status.FAILURE: FAILURE}
_RECORD = struct.Struct("<HB")


@dataclass
class _Block:
    tree_id: str
    fullpath: str
    namespace: str
    lines: list[str] = field(default_factory=list)


class MonitorTree:
    """The uids, XML and live statuses of one py_trees tree (built once, read every tick)."""

    def __init__(self, root: Behaviour, *, tree_id: str = "MainTree", namespace: str = "/"):
        self.root = root
        self.tree_id = tree_id
        self.nodes: list[Behaviour] = []  # index i holds uid i + 1
        self.models: dict[str, str] = {}
        self.blocks: list[_Block] = []
        self._last = bytearray()
        main = _Block(tree_id, "", namespace)
        self.blocks.append(main)
        self._element(root, main, 2, "")
        self._last = bytearray(len(self.nodes))
        self.xml = self._document()

    # -- building ----------------------------------------------------------------------------
    def _element(self, node: Behaviour, block: _Block, depth: int, path: str) -> None:
        self.nodes.append(node)
        uid = len(self.nodes)
        d = describe(node)
        node_id = d.id if d is not None else type(node).__name__
        name = d.name if d is not None else node.name
        attrs = dict(d.attrs) if d is not None else {}
        fullpath = f"{path}{name}::{uid}"
        pad = "  " * depth
        text = f"{pad}<{node_id}"
        if isinstance(node, SubTreeNode):
            text += f" ID={quoteattr(node.subtree_id)}"
        text += f" name={quoteattr(name)} _uid={quoteattr(str(uid))}"
        text += f" _fullpath={quoteattr(fullpath)}"
        text += "".join(f" {k}={quoteattr(v)}" for k, v in attrs.items())
        self._model(node, node_id)
        if isinstance(node, SubTreeNode):
            block.lines.append(text + "/>")
            inner = _Block(node.subtree_id, fullpath, node.namespace)
            self.blocks.append(inner)
            self._element(node.decorated, inner, 2, fullpath + "/")
            return
        children = list(d.children) if d is not None else list(node.children)
        if not children:
            block.lines.append(text + "/>")
            return
        block.lines.append(text + ">")
        for child in children:
            self._element(child, block, depth + 1, path)
        block.lines.append(f"{pad}</{node_id}>")

    def _model(self, node: Behaviour, node_id: str) -> None:
        spec = getattr(getattr(node, "ports", None), "spec", None)
        if spec is not None and node_id not in ("SetBlackboard",):
            self.models[node_id] = model_entry_xml(spec.kind, spec.id, spec.ports, "")
        elif node_id in STANDARD and not STANDARD[node_id].builtin:
            s = STANDARD[node_id]
            self.models[node_id] = model_entry_xml(s.kind, s.id, s.ports, "")

    def _document(self) -> str:
        lines = [f'<root BTCPP_format="4" main_tree_to_execute={quoteattr(self.tree_id)}>']
        for b in self.blocks:
            lines.append(
                f"  <BehaviorTree ID={quoteattr(b.tree_id)} _fullpath={quoteattr(b.fullpath)}>"
            )
            lines += [*b.lines, "  </BehaviorTree>"]
        lines += ["  <TreeNodesModel>", *(self.models[k] for k in sorted(self.models))]
        lines += ["  </TreeNodesModel>", "</root>"]
        return "\n".join(lines) + "\n"

    # -- live state --------------------------------------------------------------------------
    def status_buffer(self) -> bytes:
        """The status of every node, by uid, as Groot2's status reply carries it."""
        out = bytearray()
        for i, node in enumerate(self.nodes):
            code = _CODES.get(node.status)
            if code is None:
                last = self._last[i]
                code = IDLE_AFTER + last if last else IDLE
            else:
                self._last[i] = code
            out += _RECORD.pack(i + 1, code)
        return bytes(out)

    def blackboards(self, names: list[str]) -> dict[str, dict[str, Any]]:
        """Blackboard entries of the named trees (a tree ID or a subtree's ``_fullpath``; none
        named: every tree), keys relative to the tree's namespace, values JSON-ready."""
        storage = py_trees.blackboard.Blackboard.storage
        chosen = [b for b in self.blocks if not names or b.fullpath in names or b.tree_id in names]
        out: dict[str, dict[str, Any]] = {}
        for b in chosen:
            ns = b.namespace if b.namespace.endswith("/") else b.namespace + "/"
            entries = {k[len(ns) :]: _plain(v) for k, v in storage.items() if k.startswith(ns)}
            out[b.fullpath or b.tree_id] = {k: v for k, v in entries.items() if "/" not in k}
        return out


def _plain(value: Any) -> Any:
    """A blackboard value as msgpack/JSON can carry it (anything else as its text)."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return str(value)
