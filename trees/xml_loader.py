"""Load BehaviorTree.CPP v4 XML (as Groot2 writes it) into a py_trees tree.

Both node syntaxes (``<Dig .../>`` and ``<Action ID="Dig" .../>``), standard nodes from
``trees.nodes``, leaves from the skill registry with their ports type-checked, ``<SubTree>``
with port remapping (``{key}``, ``{=}``, literals, ``_autoremap``, SubTree models) and ``@``
root-blackboard keys. Every problem is reported with file:line and what would be valid; all
problems of a file are collected and raised together (``TreeFileErrors``).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

from base.errors import TreeFileError, TreeFileErrors
from trees._base import Behaviour
from trees.binding import did_you_mean
from trees.nodes import BUILTIN_LEAVES, STANDARD, UNSUPPORTED
from trees.ports import Scope, normalise_namespace
from trees.registry import REGISTRY, SkillRegistry
from trees.script_env import remember_text
from trees.xml_builder import EXPLICIT, Builder, SourceLocation
from trees.xml_document import TreeDocument, collect_document, library_dir
from trees.xml_parse import XmlElement, parse_xml, read_xml


@dataclass
class LoadedTree:
    """A loaded tree: its py_trees root and where every node came from."""

    root: Behaviour
    tree_id: str
    ids: tuple[str, ...]
    sources: dict[uuid.UUID, SourceLocation]
    namespace: str = "/"
    warnings: tuple[str, ...] = ()
    files: tuple[str, ...] = ()

    def where(self, node: Behaviour) -> SourceLocation | None:
        return self.sources.get(node.id)

    @property
    def node_count(self) -> int:
        return sum(1 for _ in self.root.iterate())


def _reserved(registry: SkillRegistry) -> set[str]:
    controls = {c.id for c in registry.control_specs()}
    return {*STANDARD, *BUILTIN_LEAVES, *UNSUPPORTED, *registry.ids(), *controls, *EXPLICIT} | {
        "SubTree",
        "root",
    }


def _main_tree(doc: TreeDocument, main_tree_id: str | None) -> str:
    """The tree to run: explicit ID, else main_tree_to_execute, else the first of the file."""
    chosen, el = main_tree_id, None
    if chosen is None and doc.main_tree_attr is not None:
        chosen, el = doc.main_tree_attr
    if chosen is not None:
        if chosen not in doc.trees:
            hint = did_you_mean(chosen, list(doc.trees))
            raise TreeFileError(
                f"no BehaviorTree '{chosen}'{hint}",
                file=el.file if el else doc.main_file,
                line=el.line if el else None,
                field="main_tree_to_execute" if el else "--tree",
                valid=", ".join(doc.trees) or "no trees defined",
            )
        return chosen
    if doc.main_file_trees:
        return doc.main_file_trees[0]
    if doc.trees:
        return next(iter(doc.trees))
    raise TreeFileError(
        "no <BehaviorTree> in this file or its includes",
        file=doc.main_file,
        valid='<BehaviorTree ID="MainTree"> ... </BehaviorTree>',
    )


def _raise(errors: list[TreeFileError]) -> None:
    unique: dict[tuple[str | None, int | None, str], TreeFileError] = {}
    for e in errors:
        unique.setdefault((e.file, e.line, e.message), e)
    found = list(unique.values())
    if len(found) == 1:
        raise found[0]
    if found:
        raise TreeFileErrors(found)


def read_document(
    root: XmlElement,
    registry: SkillRegistry,
    *,
    base_dir: Path,
    tree_dirs: list[Path] | None,
    path: Path | None = None,
) -> TreeDocument:
    dirs = list(tree_dirs) if tree_dirs is not None else [base_dir, library_dir()]
    return collect_document(
        root,
        base_dir=base_dir,
        tree_dirs=[Path(d) for d in dirs],
        reserved_ids=_reserved(registry),
        path=path,
    )


def build_from_document(
    doc: TreeDocument,
    registry: SkillRegistry,
    *,
    namespace: str = "/",
    main_tree_id: str | None = None,
    instantiate: bool = True,
) -> LoadedTree:
    """Build one tree of a collected document (raises every problem found)."""
    _raise(doc.errors)
    tree_id = _main_tree(doc, main_tree_id)
    ns = normalise_namespace(namespace)
    builder = Builder(doc, registry, ns, instantiate)
    root = builder.main(tree_id, Scope.root(ns))
    _raise(builder.errors)
    assert root is not None
    return LoadedTree(
        root=root,
        tree_id=tree_id,
        ids=tuple(doc.trees),
        sources=builder.sources,
        namespace=ns,
        warnings=tuple(doc.warnings),
        files=tuple(doc.files),
    )


def load_tree(
    path: str | Path,
    registry: SkillRegistry | None = None,
    *,
    namespace: str = "/",
    tree_dirs: list[Path] | list[str] | None = None,
    main_tree_id: str | None = None,
    instantiate: bool = True,
) -> LoadedTree:
    """Load a tree file (and its includes) into a py_trees tree.

    ``tree_dirs`` bound what ``<include>`` may reach (default: the file's own directory and the
    bundled library); ``namespace`` prefixes every blackboard key (``/exc1/``);
    ``instantiate=False`` builds ``LeafStub``s instead of importing the leaves (check / draw).
    """
    registry = registry or REGISTRY
    file = Path(path)
    root_el = read_xml(file)
    doc = read_document(
        root_el,
        registry,
        base_dir=file.resolve().parent,
        tree_dirs=[Path(d) for d in tree_dirs] if tree_dirs is not None else None,
        path=file,
    )
    return build_from_document(
        doc, registry, namespace=namespace, main_tree_id=main_tree_id, instantiate=instantiate
    )


def parse_tree_text(
    text: str | bytes,
    registry: SkillRegistry | None = None,
    *,
    file: str = "<string>",
    base_dir: str | Path | None = None,
    namespace: str = "/",
    tree_dirs: list[Path] | list[str] | None = None,
    main_tree_id: str | None = None,
    instantiate: bool = True,
) -> LoadedTree:
    """``load_tree`` for XML text; includes resolve against ``base_dir`` (default: cwd)."""
    registry = registry or REGISTRY
    remember_text(file, text)
    root_el = parse_xml(text, file)
    base = Path(base_dir).resolve() if base_dir is not None else Path.cwd()
    doc = read_document(
        root_el,
        registry,
        base_dir=base,
        tree_dirs=[Path(d) for d in tree_dirs] if tree_dirs is not None else None,
    )
    return build_from_document(
        doc, registry, namespace=namespace, main_tree_id=main_tree_id, instantiate=instantiate
    )


def validate_file(
    path: str | Path,
    registry: SkillRegistry | None = None,
    *,
    tree_dirs: list[Path] | list[str] | None = None,
) -> list[LoadedTree]:
    """Check every BehaviorTree defined in ``path`` (built as a main tree, with stub leaves).

    A file holding only a ``<TreeNodesModel>`` (a Groot2 palette) has no tree to build: ``[]``.
    """
    registry = registry or REGISTRY
    file = Path(path)
    root_el = read_xml(file)
    doc = read_document(
        root_el,
        registry,
        base_dir=file.resolve().parent,
        tree_dirs=[Path(d) for d in tree_dirs] if tree_dirs is not None else None,
        path=file,
    )
    _raise(doc.errors)
    ids = doc.main_file_trees or list(doc.trees)
    if not ids and (doc.node_models or doc.subtree_models):
        return []  # a palette (``digsite trees nodes-model``): its <TreeNodesModel> is valid
    if not ids:
        _main_tree(doc, None)  # raises "no <BehaviorTree>"
    loaded, errors = [], []
    for tree_id in ids:
        try:
            loaded.append(
                build_from_document(doc, registry, main_tree_id=tree_id, instantiate=False)
            )
        except TreeFileErrors as exc:
            errors.extend(exc.errors)
        except TreeFileError as exc:
            errors.append(exc)
    _raise(errors)
    return loaded


__all__ = [
    "LoadedTree",
    "SourceLocation",
    "build_from_document",
    "load_tree",
    "parse_tree_text",
    "read_document",
    "validate_file",
]
