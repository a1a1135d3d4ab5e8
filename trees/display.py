"""Draw a tree in BehaviorTree.CPP terms: ascii text, Graphviz DOT, or a PNG (matplotlib).

The PNG is laid out and drawn with matplotlib (Agg), so no Graphviz binary is needed; the DOT
text can be rendered elsewhere with ``dot -Tpng``.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path

from py_trees.common import Status

from trees._base import Behaviour
from trees.decorators import Scripted
from trees.nodes import describe
from trees.reasons import failure_reason

_MARK = {Status.SUCCESS: "[✓]", Status.FAILURE: "[✗]", Status.RUNNING: "[*]", Status.INVALID: ""}
_COLOURS = {
    "Control": "#cfe2f3",
    "Decorator": "#d9d2e9",
    "Action": "#d9ead3",
    "Condition": "#fff2cc",
    "SubTree": "#eeeeee",
    "?": "#f4cccc",
}
_SHAPES = {
    "Control": "box",
    "Decorator": "octagon",
    "Action": "box",
    "Condition": "ellipse",
    "SubTree": "component",
    "?": "box",
}


@dataclass
class _Item:
    node: Behaviour
    kind: str
    label: str
    children: list[_Item] = field(default_factory=list)


def label(node: Behaviour) -> tuple[str, str]:
    """(kind, one-line label) of a node: ``ID "name" port=value ...``."""
    d = describe(node)
    if d is None:
        return "?", f'{type(node).__name__} "{node.name}"'
    head = d.id + (f' "{d.name}"' if d.name != d.id else "")
    if d.id == "SubTree":
        sub_id = getattr(node, "subtree_id", "?")
        head = f"SubTree {sub_id}" + (f' "{d.name}"' if d.name != sub_id else "")
    attrs = " ".join(f"{k}={v}" for k, v in d.attrs.items())
    return d.kind, f"{head} {attrs}".strip()


def _items(node: Behaviour) -> _Item:
    kind, text = label(node)
    # a node with pre/post-condition scripts is drawn as the node, its scripts as attributes
    kids = node.decorated.children if isinstance(node, Scripted) else node.children
    return _Item(node, kind, text, [_items(c) for c in kids])


def ascii_tree(root: Behaviour, *, show_status: bool = False) -> str:
    """The tree as indented text, one node per line."""
    lines: list[str] = []

    def walk(item: _Item, prefix: str, tail: str) -> None:
        text = item.label
        if show_status and item.node.status != Status.INVALID:
            text += f" {_MARK[item.node.status]}"
            reason = failure_reason(item.node) if item.node.status == Status.FAILURE else None
            if reason and not item.children:
                text += f" {reason}"
        lines.append(prefix + tail + text)
        child_prefix = prefix + ("    " if tail == "└── " else "│   " if tail else "")
        for i, child in enumerate(item.children):
            walk(child, child_prefix, "└── " if i == len(item.children) - 1 else "├── ")

    walk(_items(root), "", "")
    return "\n".join(lines) + "\n"


def _dot_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def dot_tree(root: Behaviour, *, title: str = "tree") -> str:
    """Graphviz DOT text of the tree (top to bottom)."""
    out = [
        f'digraph "{_dot_escape(title)}" {{',
        "  rankdir=TB;",
        '  node [fontname="Helvetica", fontsize=11, style="filled,rounded"];',
    ]
    counter = 0

    def walk(item: _Item) -> str:
        nonlocal counter
        me = f"n{counter}"
        counter += 1
        out.append(
            f'  {me} [label="{_dot_escape(item.label)}", shape={_SHAPES[item.kind]}, '
            f'fillcolor="{_COLOURS[item.kind]}"];'
        )
        for child in item.children:
            out.append(f"  {me} -> {walk(child)};")
        return me

    walk(_items(root))
    out.append("}")
    return "\n".join(out) + "\n"


def _layout(
    item: _Item, depth: int, next_x: list[float], placed: list[tuple[_Item, float, int]]
) -> float:
    if not item.children:
        x = next_x[0]
        next_x[0] += 1.0
    else:
        xs = [_layout(c, depth + 1, next_x, placed) for c in item.children]
        x = (xs[0] + xs[-1]) / 2
    placed.append((item, x, depth))
    return x


def render_png(root: Behaviour, path: str | Path, *, title: str = "") -> Path:
    """Draw the tree to a PNG with matplotlib (nodes coloured by kind)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    placed: list[tuple[_Item, float, int]] = []
    top = _items(root)
    _layout(top, 0, [0.0], placed)
    positions = {id(item): (x, -depth) for item, x, depth in placed}
    n_leaves = max(1, sum(1 for item, _, _ in placed if not item.children))
    depth = max(d for _, _, d in placed) + 1
    width_in = min(60.0, max(6.0, 2.2 * n_leaves))
    fig, ax = plt.subplots(figsize=(width_in, max(3.0, 1.4 * depth + 1)))
    for item, _, _ in placed:
        x0, y0 = positions[id(item)]
        for child in item.children:
            x1, y1 = positions[id(child)]
            ax.plot([x0, x1], [y0 - 0.15, y1 + 0.15], color="#888888", lw=0.8, zorder=1)
    font = 8 if width_in < 60 else 6
    for item, x, d in placed:
        lines = textwrap.wrap(item.label, 26) or [""]
        text = "\n".join(lines[:3]) + ("\n..." if len(lines) > 3 else "")
        ax.text(
            x,
            -d,
            text,
            ha="center",
            va="center",
            fontsize=font,
            zorder=2,
            bbox={
                "boxstyle": "round,pad=0.3",
                "fc": _COLOURS[item.kind],
                "ec": "#555555",
                "lw": 0.6,
            },
        )
    ax.set_xlim(-0.7, n_leaves - 0.3)
    ax.set_ylim(-depth + 0.4, 0.6)
    ax.axis("off")
    if title:
        ax.set_title(title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
