"""Every bundled library tree loads with digsite's real leaves and ticks against the simulator.

(``test_conformance.py`` dry-runs the same files with scripted leaves to completion; a whole
task on the real leaves is ``tests/executive/test_run.py::test_authored_tree_runs_the_task``.)
"""

from __future__ import annotations

from pathlib import Path

import py_trees
import pytest
from py_trees.common import Status

from executive.kinds import load_task
from executive.planner import plan_task
from executive.runner import tick_root
from executive.scenario import SiteOptions, build_world
from skills.catalogue import get_machine
from trees.context import ExcavatorContext
from trees.xml import load_tree

LIBRARY = Path(__file__).resolve().parents[2] / "trees" / "library"
TINY = Path(__file__).resolve().parents[1] / "executive" / "data" / "tiny_pile.yaml"


TREES = sorted(p.stem for p in LIBRARY.glob("*.xml") if p.stem != "common")


@pytest.mark.parametrize("name", TREES)
def test_library_tree_ticks_on_the_simulator(name, tmp_path):
    task = load_task(TINY)
    model = get_machine(task.machine)
    plan = plan_task(task, model)
    world = build_world(task, plan, model, SiteOptions(resolution_m=0.2))
    machine = world.machines["exc1"]
    ctx = ExcavatorContext("exc1", machine, plan, now=lambda: world.time_s)
    root = load_tree(LIBRARY / f"{name}.xml", namespace="/exc1/").root
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(clock=lambda: world.time_s, context=ctx)
    for _ in range(60):  # six simulated seconds: it starts moving or digging
        tick_root(tree)
        assert root.status != Status.FAILURE, py_trees.display.unicode_tree(root, show_status=True)
        world.advance(0.1)
    assert machine.busy or root.status == Status.SUCCESS
    tree.interrupt()
