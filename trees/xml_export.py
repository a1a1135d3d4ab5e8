"""Write a py_trees tree as BehaviorTree.CPP v4 XML, the way Groot2 saves files.

Every node is named in BT.CPP terms by ``trees.nodes.describe`` (compact syntax, ``name`` only
when it differs from the ID); each ``<SubTree>`` instance's tree is written once as its own
``<BehaviorTree>``; a ``<TreeNodesModel>`` lists the leaves and digsite controls used, so Groot2
can open the file. ``tree_signature`` is the same description as nested tuples: a tree and its
export loaded back have equal signatures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from base.errors import TreeExportError
from trees._base import Behaviour
from trees.decorators import SubTreeNode
from trees.nodes import BUILTIN_LEAVES, STANDARD, NodeDescription, describe
from trees.registry import SkillRegistry, model_entry_xml

Signature = tuple[Any, ...]


def _describe(node: Behaviour) -> NodeDescription:
    found = describe(node)
    if found is None:
        valid = ", ".join(STANDARD)
        raise TreeExportError(
            f"cannot export {type(node).__module__}.{type(node).__qualname__} "
            f"'{node.name}': BehaviorTree.CPP XML has no equivalent (export "
            f"trees built from registered leaves and: {valid})"
        )
    return found


def tree_signature(root: Behaviour) -> Signature:
    """``(ID, name, sorted attributes, child signatures)``, recursively."""
    d = _describe(root)
    return (
        d.id,
        d.name,
        tuple(sorted(d.attrs.items())),
        tuple(tree_signature(c) for c in d.children),
    )


class _Writer:
    def __init__(self) -> None:
        self.subtrees: dict[str, Behaviour] = {}
        self.subtree_signatures: dict[str, Signature] = {}
        self.pending: list[str] = []
        self.models: dict[str, str] = {}

    def element(self, node: Behaviour, depth: int) -> list[str]:
        d = _describe(node)
        pad = "  " * depth
        attrs = ""
        if d.id == "SubTree":
            attrs += f" ID={quoteattr(node.subtree_id)}"  # type: ignore[attr-defined]
            if d.name != node.subtree_id:  # type: ignore[attr-defined]
                attrs += f" name={quoteattr(d.name)}"
            self.note_subtree(node)  # type: ignore[arg-type]
        elif d.name != d.id:
            attrs += f" name={quoteattr(d.name)}"
        attrs += "".join(f" {k}={quoteattr(v)}" for k, v in d.attrs.items())
        self.note_model(node, d)
        if d.id == "SubTree" or not d.children:
            return [f"{pad}<{d.id}{attrs}/>"]
        lines = [f"{pad}<{d.id}{attrs}>"]
        for child in d.children:
            lines += self.element(child, depth + 1)
        return [*lines, f"{pad}</{d.id}>"]

    def note_subtree(self, node: SubTreeNode) -> None:
        body = node.decorated
        signature = tree_signature(body)
        known = self.subtree_signatures.setdefault(node.subtree_id, signature)
        if known != signature:
            raise TreeExportError(
                f"two SubTree instances of '{node.subtree_id}' differ; one "
                "BehaviorTree ID cannot hold both"
            )
        if node.subtree_id not in self.subtrees:
            self.subtrees[node.subtree_id] = body
            self.pending.append(node.subtree_id)

    def note_model(self, node: Behaviour, d: NodeDescription) -> None:
        spec = getattr(getattr(node, "ports", None), "spec", None)
        if d.id in BUILTIN_LEAVES:
            return
        if spec is not None:
            self.models[d.id] = model_entry_xml(spec.kind, spec.id, spec.ports, spec.description)
        elif d.id in STANDARD and not STANDARD[d.id].builtin:
            s = STANDARD[d.id]
            self.models[d.id] = model_entry_xml(s.kind, s.id, s.ports, s.description)


def export_xml(
    root: Behaviour, registry: SkillRegistry | None = None, *, tree_id: str = "MainTree"
) -> str:
    """BT.CPP v4 XML of the tree under ``root`` (``registry`` is accepted for symmetry with
    the loader; the models come from the specs the leaves were built from)."""
    del registry
    writer = _Writer()
    trees = [(tree_id, writer.element(root, 2))]
    while writer.pending:
        sub_id = writer.pending.pop(0)
        if sub_id == tree_id:
            raise TreeExportError(f"a SubTree is called '{tree_id}', the main tree's ID")
        trees.append((sub_id, writer.element(writer.subtrees[sub_id], 2)))
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<root BTCPP_format="4" main_tree_to_execute={quoteattr(tree_id)}>',
    ]
    for tid, body in trees:
        lines += [f"  <BehaviorTree ID={quoteattr(tid)}>", *body, "  </BehaviorTree>", ""]
    lines += ["  <!-- Description of Node Models (used by Groot) -->", "  <TreeNodesModel>"]
    lines += [writer.models[k] for k in sorted(writer.models)]
    lines += ["  </TreeNodesModel>", "</root>"]
    return "\n".join(lines) + "\n"


def write_tree_xml(root: Behaviour, path: str | Path, *, tree_id: str = "MainTree") -> Path:
    """Export ``root`` to a file (``digsite plan --tree-xml``), creating its directory."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(export_xml(root, tree_id=tree_id), encoding="utf-8")
    return out
