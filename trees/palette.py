"""Palettes on the command line: a registry that also declares foreign nodes, and the check
that a tree about to run holds none of them.

``with_palettes(paths)`` is the registry plus every node of each palette file (``--nodes-model``);
``cannot_run(loaded)`` lists, with file:line, every node of a loaded tree that digsite has no
implementation of (``digsite run --tree`` refuses the tree with all of them).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from base.errors import TreeFileError, TreeFileErrors
from trees.foreign import ForeignNode, read_palette
from trees.registry import REGISTRY, SkillRegistry
from trees.xml_loader import LoadedTree


def with_palettes(
    paths: Iterable[str | Path], registry: SkillRegistry | None = None
) -> SkillRegistry:
    """``registry`` (default: digsite's) plus the nodes each palette file declares."""
    reg = REGISTRY if registry is None else registry
    for path in paths:
        reg = reg.with_palette(read_palette(path))
    return reg


def cannot_run(loaded: LoadedTree) -> list[TreeFileError]:
    """One error per node of ``loaded`` that is foreign (declared, not implemented)."""
    errors = []
    for node in loaded.root.iterate():
        spec = getattr(getattr(node, "ports", None), "spec", None)
        if isinstance(node, ForeignNode):
            node_id, origin = node.node_id, node.origin
        elif spec is not None and not spec.runnable:
            node_id, origin = spec.id, spec.origin
        else:
            continue
        where = loaded.where(node)
        errors.append(
            TreeFileError(
                f"{node_id} '{node.name}' cannot run: it is a foreign node (declared by "
                f"{origin}) that digsite has no implementation of",
                file=where.file if where else None,
                line=where.line if where else None,
                valid="digsite's nodes (digsite trees nodes-model) or a plugin's",
            )
        )
    return sorted(errors, key=lambda e: (str(e.file), e.line or 0))


def refuse_foreign(loaded: LoadedTree) -> None:
    """Raise every ``cannot_run`` problem of ``loaded`` at once (nothing when it can run)."""
    errors = cannot_run(loaded)
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise TreeFileErrors(errors)
