"""``trees_load``, ``trees_tick``, ``trees_roundtrip``: the behaviour-tree layer.

``trees_load`` parses and builds the bundled truck-loading tree (include, five SubTrees);
``trees_tick`` ticks the trench tree while its base move runs, per tick and per visited node
(py_trees' own cost is about 5-6 us per visited node here); ``trees_roundtrip`` exports a
loaded tree and loads the XML back.
"""

from __future__ import annotations

from typing import Any

from py_trees.common import Status
from py_trees.visitors import VisitorBase

from bench import Ctx, benchmark
from trees.clock import ManualClock, setup_tree
from trees.leaf import Leaf
from trees.library import LIBRARY_DIR
from trees.registry import REGISTRY
from trees.xml import export_xml, load_tree, parse_tree_text


def _running_registry() -> Any:
    class Running(Leaf):
        """Conditions hold, the plan yields route point 0, every other action keeps running."""

        def update(self) -> Status:
            if self.ports.spec.id == "NextRoutePoint":
                self.ports.set("route_point", 0)
                return Status.SUCCESS
            return Status.RUNNING if self.ports.spec.kind == "Action" else Status.SUCCESS

    return REGISTRY.with_factories(lambda spec: Running)


@benchmark("trees_load")
def trees_load(ctx: Ctx) -> dict[str, Any]:
    path = LIBRARY_DIR / "truck_loading.xml"
    stats = Ctx.time(lambda: load_tree(path, instantiate=False), ctx.repeats(50, 3))
    return {**stats, "nodes": load_tree(path, instantiate=False).node_count}


@benchmark("trees_tick")
def trees_tick(ctx: Ctx) -> dict[str, Any]:
    tree = load_tree(LIBRARY_DIR / "trench.xml", _running_registry(), namespace="/bench/")
    setup_tree(tree.root, clock=ManualClock())

    class Count(VisitorBase):
        def __init__(self) -> None:
            super().__init__(full=True)
            self.n = 0

        def run(self, behaviour: Any) -> None:
            self.n += 1

    tree.root.tick_once()  # reach the running base move
    counter = Count()
    for node in tree.root.tick():
        counter.run(node)
    ticks = ctx.repeats(2000, 50)
    stats = Ctx.time(tree.root.tick_once, ticks)
    return {
        **stats,
        "visited_nodes_per_tick": counter.n,
        "us_per_visited_node": 1e6 * stats["median_s"] / max(1, counter.n),
    }


@benchmark("trees_roundtrip")
def trees_roundtrip(ctx: Ctx) -> dict[str, Any]:
    root = load_tree(LIBRARY_DIR / "large_pile.xml", instantiate=False).root
    return Ctx.time(
        lambda: parse_tree_text(export_xml(root), instantiate=False), ctx.repeats(50, 3)
    )
