"""``digsite trees validate|show|nodes-model``: BehaviorTree.CPP v4 tree files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from base.errors import TreeFileError, TreeFileErrors
from executive.outputs import (
    IMAGE_SUFFIXES,
    atomic_output,
    check_output_file,
    write_text_atomic,
)
from trees.display import ascii_tree, dot_tree, render_png
from trees.palette import with_palettes
from trees.registry import REGISTRY, nodes_model_xml
from trees.xml import load_tree, validate_file
from trees.xml_document import library_dir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "trees",
        help="check, draw and describe behaviour-tree XML files",
        description="BehaviorTree.CPP v4 tree files (as Groot2 writes them).",
    )
    tsub = p.add_subparsers(dest="trees_command", metavar="SUBCOMMAND")
    tsub.required = True

    v = tsub.add_parser(
        "validate",
        help="check tree files against the skill registry",
        description="Load every BehaviorTree of each file with stub leaves; "
        "exit 0 when all are valid, 2 with every problem found.",
    )
    v.add_argument("files", nargs="+", metavar="FILE")
    _tree_dirs(v)
    add_nodes_model_option(v)
    v.set_defaults(func=run_validate)

    s = tsub.add_parser("show", help="draw a tree (ascii; optionally DOT and PNG)")
    s.add_argument("file", metavar="FILE")
    s.add_argument("--tree", metavar="ID", help="which BehaviorTree (default: the main one)")
    s.add_argument("--dot", metavar="out.dot", help="also write Graphviz DOT")
    s.add_argument("--png", metavar="out.png", help="also draw a PNG (matplotlib)")
    _tree_dirs(s)
    add_nodes_model_option(s)
    s.set_defaults(func=run_show)

    m = tsub.add_parser(
        "nodes-model",
        help="Groot2 palette: TreeNodesModel of every leaf and control (plugins' too)",
    )
    m.add_argument("-o", "--output", metavar="FILE", help="write to a file instead of stdout")
    m.set_defaults(func=run_nodes_model)


def _tree_dirs(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--tree-dir",
        metavar="DIR",
        action="append",
        default=[],
        help="directory <include> may read from (default: the file's own directory "
        "and the bundled library); repeatable",
    )


def add_nodes_model_option(p: argparse.ArgumentParser) -> None:
    """``--nodes-model PALETTE.xml`` (repeatable): declare another executive's nodes."""
    p.add_argument(
        "--nodes-model",
        metavar="PALETTE.xml",
        action="append",
        default=[],
        help="declare every node of this TreeNodesModel file (Action, Condition, Control, "
        "Decorator, with ports), e.g. Nav2's nav2_tree_nodes.xml; trees using them validate "
        "but cannot run; repeatable",
    )


def _registry(args: argparse.Namespace) -> Any:
    return with_palettes(args.nodes_model) if args.nodes_model else REGISTRY


def _dirs(args: argparse.Namespace, file: str) -> list[Path] | None:
    if not args.tree_dir:
        return None

    return [Path(file).resolve().parent, library_dir(), *(Path(d) for d in args.tree_dir)]


def run_validate(args: argparse.Namespace) -> int:
    registry = _registry(args)
    failed = 0
    for file in args.files:
        try:
            loaded = validate_file(file, registry, tree_dirs=_dirs(args, file))
        except TreeFileErrors as exc:
            failed += 1
            for error in exc.errors:
                print(f"digsite: error: {error}", file=sys.stderr)
            continue
        except TreeFileError as exc:
            failed += 1
            print(f"digsite: error: {exc}", file=sys.stderr)
            continue
        for warning in sorted({w for t in loaded for w in t.warnings}):
            print(f"digsite: warning: {warning}", file=sys.stderr)
        trees = ", ".join(f"{t.tree_id} ({t.node_count} nodes)" for t in loaded)
        print(f"ok {file}: {trees or 'a TreeNodesModel, no trees'}")
    return 2 if failed else 0


def run_show(args: argparse.Namespace) -> int:
    if args.dot:
        check_output_file(args.dot, "--dot")
    if args.png:
        check_output_file(args.png, "--png", suffixes=IMAGE_SUFFIXES)
    loaded = load_tree(
        args.file,
        _registry(args),
        tree_dirs=_dirs(args, args.file),
        main_tree_id=args.tree,
        instantiate=False,
    )
    for warning in loaded.warnings:
        print(f"digsite: warning: {warning}", file=sys.stderr)
    sys.stdout.write(ascii_tree(loaded.root))
    if args.dot:
        write_text_atomic(args.dot, dot_tree(loaded.root, title=loaded.tree_id))
        print(f"wrote {args.dot}")
    if args.png:
        with atomic_output(args.png) as tmp:
            render_png(loaded.root, tmp, title=f"{Path(args.file).name}: {loaded.tree_id}")
        print(f"wrote {args.png}")
    return 0


def run_nodes_model(args: argparse.Namespace) -> int:
    if args.output:
        check_output_file(args.output, "--output")
    text = nodes_model_xml(REGISTRY)
    if args.output:
        write_text_atomic(args.output, text)
        controls = len(REGISTRY.control_specs())
        print(f"wrote {args.output} ({len(REGISTRY)} leaves, {controls} plugin controls)")
    else:
        sys.stdout.write(text)
    return 0
