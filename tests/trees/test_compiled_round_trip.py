"""A tree compiled from a real plan (paper trench task) with the idioms and the registry,
exported to a file and loaded back, is the same tree; and it runs with test leaves."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
from py_trees.common import Status

from tests.trees.helpers import DryWorld, dry_registry
from trees import idioms
from trees.conformance import dry_run
from trees.registry import SkillRegistry
from trees.xml import load_tree, tree_signature, write_tree_xml

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def trench_plan():
    from executive.kinds import load_task
    from executive.planner import plan_task
    from skills.catalogue import get_machine

    task = load_task(EXAMPLES / "paper_trench.yaml")
    return plan_task(task, get_machine(task.machine, []))


def compile_plan(plan, registry: SkillRegistry, namespace: str):
    """A sketch of the compiler's shape: one function per idea, literals from the plan."""
    leaf = functools.partial(registry.build, namespace=namespace)

    def material_removal(subtask_id: str):
        scale = f"{{scale_{subtask_id.replace('/', '_')}}}"
        cycle = idioms.in_order(
            f"cycle {subtask_id}",
            [
                leaf("FindAttackPoint", subtask=subtask_id, dig_params="{dig_params}"),
                idioms.with_recovery(
                    leaf("Dig", dig_params="{dig_params}", penetration_scale=scale),
                    leaf("ReduceDepth", penetration_scale=scale),
                    retries=3,
                    timeout_s=90,
                    name=f"dig {subtask_id}",
                ),
                leaf("Dump", subtask=subtask_id),
            ],
        )
        return idioms.repeat_until(
            leaf("SubtaskDone", subtask=subtask_id),
            cycle,
            max_cycles=40,
            name=f"remove {subtask_id}",
        )

    def route_point(rp):
        move = idioms.with_recovery(
            leaf("BaseMove", route_point=rp.index),
            leaf("Replan", route_point=rp.index),
            retries=2,
            timeout_s=300,
            name=f"move to rp{rp.index}",
        )
        return idioms.in_order(
            f"rp{rp.index}", [move, *(material_removal(s.id) for s in rp.subtasks)]
        )

    work = idioms.in_order("trench", [route_point(rp) for rp in plan.route_points])
    paused = idioms.pause_unless(
        [leaf("LocalisationHealthy"), leaf("LidarAlive")],
        work,
        max_pauses=20,
        max_pause_s=120,
        name="pause without sensing",
    )
    return idioms.guarded(paused, [leaf("EStopClear")], name="mission")


def test_compiled_plan_exports_and_loads_back_the_same(trench_plan, tmp_path):
    registry = dry_registry(DryWorld())
    tree = compile_plan(trench_plan, registry, "/exc1/")
    path = write_tree_xml(tree, tmp_path / "out" / "trench.xml", tree_id="Trench")
    loaded = load_tree(path, registry, namespace="/exc1/")
    assert loaded.tree_id == "Trench"
    assert tree_signature(loaded.root) == tree_signature(tree)
    assert loaded.node_count == sum(1 for _ in tree.iterate())


def test_compiled_plan_runs_with_test_leaves(trench_plan):
    world = DryWorld(
        route_points={rp.index: [s.id for s in rp.subtasks] for rp in trench_plan.route_points},
        stall_digs={"rp1/s0": 1},
    )
    tree = compile_plan(trench_plan, dry_registry(world), "/exc1/")
    result = dry_run(tree, max_ticks=5000)
    assert result.status == Status.SUCCESS, result.reason
    assert [e for e in world.log if e.startswith("move")] == [
        f"move rp{rp.index} hybrid_astar" for rp in trench_plan.route_points
    ]
    assert "dig rp1/s0 scale=0.70" in world.log
