"""The conformance check every registered task kind passes (Gymnasium's ``check_env``, for kinds).

``check_task_kind(spec)`` takes the kind's example task file through the engine the way a run
does, and returns the problems it met (empty when the kind conforms):

1. the example parses, and as this kind;
2. the plan is well formed: route points numbered in order, work route points with sub-tasks,
   unique sub-task ids, every region non-empty and within the arm's reach (at the region's
   target height) from its route point;
   the plan survives its JSON form unchanged;
3. the compiled tree exports to BehaviorTree.CPP XML and loads back with the same shape, and a
   dry run of it (``trees.dry``: stand-in leaves, two dig-dump cycles per sub-task) visits
   every route point in order and ends in SUCCESS;
4. the kind's default tree (``trees/library/``) loads against the node registry;
5. the simulated site builds: terrain with the task's material, the excavator at its start;
6. optionally (``simulate_s``), a run in the simulator for that many simulated seconds: no
   error, and at least one dig cycle done.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from py_trees.common import Status

from base.errors import DigsiteError
from base.plan import Plan, RouteKind
from executive.compiler import compile_plan, export_tree_xml
from executive.kinds.parse import load_task
from executive.kinds.spec import TaskKindSpec
from executive.planner import plan_task
from executive.scenario import build_world
from executive.session import RunConfig, start
from skills.catalogue import get_machine
from skills.kinematics import reach_interval
from skills.machine_model import MachineModel
from trees.conformance import dry_run
from trees.dry import DryWorld, dry_registry
from trees.library import LIBRARY_DIR
from trees.xml import load_tree


def check_task_kind(spec: TaskKindSpec, *, simulate_s: float = 0.0) -> list[str]:
    """Problems with a registered task kind (see the module docstring); empty: it conforms."""
    name = spec.name
    if spec.example is None:
        return [f"{name}: no example task file (TaskKindSpec.example)"]
    try:
        task = load_task(spec.example)
        if task.kind != name:
            return [f"{name}: the example {spec.example} is a '{task.kind}' task"]
        model = get_machine(task.machine)
        plan = plan_task(task, model)
    except DigsiteError as exc:
        return [f"{name}: the example does not plan: {exc}"]
    ground = spec.ground_height_m(task)
    problems = [f"{name}: {p}" for p in plan_problems(plan, model, ground_m=ground)]
    if Plan.from_json(plan.to_json()) != plan:
        problems.append(f"{name}: the plan changes through its JSON form")
    problems += _tree_problems(spec, plan)
    try:
        world = build_world(task, plan, model)
        if not world.machines:
            problems.append(f"{name}: the simulated site has no excavator")
    except DigsiteError as exc:
        problems.append(f"{name}: the simulated site does not build: {exc}")
    if simulate_s > 0 and not problems:
        problems += _run_problems(spec, simulate_s)
    return problems


def plan_problems(plan: Plan, model: MachineModel, *, ground_m: float) -> list[str]:
    """What is wrong with a plan's structure (empty: nothing); the base stands at ``ground_m``."""
    problems = []
    if not plan.route_points:
        return ["the plan has no route points"]
    if [rp.index for rp in plan.route_points] != list(range(len(plan.route_points))):
        problems.append("route points are not numbered 0..n-1 in order")
    ids = [s.id for s in plan.subtasks]
    if len(set(ids)) != len(ids):
        problems.append("sub-task ids repeat")
    for rp in plan.route_points:
        if rp.kind is RouteKind.WORK and not rp.subtasks:
            problems.append(f"work route point {rp.index} has no sub-task")
        for sub in rp.subtasks:
            outline = np.asarray(sub.region.polygon_map)
            if len(outline) < 3 or sub.region.area_m2 <= 0.0:
                problems.append(f"{sub.id}: empty region")
                continue
            far = float(np.hypot(outline[:, 0] - rp.pose.x, outline[:, 1] - rp.pose.y).max())
            _, reach = reach_interval(model, sub.target_height_m - ground_m)
            if far > reach + 1e-6:
                problems.append(
                    f"{sub.id}: the region reaches {far:.2f} m from its route point, beyond the "
                    f"arm's {reach:.2f} m at its target height"
                )
    return problems


def _tree_problems(spec: TaskKindSpec, plan: Plan) -> list[str]:
    problems = []
    with tempfile.TemporaryDirectory(prefix="digsite-kind-") as tmp:
        path = export_tree_xml(plan, Path(tmp) / "tree.xml")
        try:
            loaded = load_tree(path, instantiate=False)
        except DigsiteError as exc:
            return [f"{spec.name}: the exported tree does not load: {exc}"]
        if _count(loaded.root) != _count(compile_plan(plan)):
            problems.append(f"{spec.name}: the exported tree loads back with another shape")
    problems += _dry_run_problems(spec, plan)
    if spec.default_tree is not None:
        library = LIBRARY_DIR / spec.default_tree
        if not library.is_file():
            problems.append(f"{spec.name}: default tree {library} does not exist")
        else:
            try:
                load_tree(library, instantiate=False)
            except DigsiteError as exc:
                problems.append(f"{spec.name}: default tree {library.name}: {exc}")
    return problems


def _dry_run_problems(spec: TaskKindSpec, plan: Plan) -> list[str]:
    world = DryWorld(
        route_points={rp.index: [s.id for s in rp.subtasks] for rp in plan.route_points}
    )
    steps = 20 * (len(plan.route_points) + 6 * len(plan.subtasks)) + 100
    result = dry_run(compile_plan(plan, registry=dry_registry(world)), max_ticks=steps)
    if result.status != Status.SUCCESS:
        return [f"{spec.name}: the compiled tree's dry run ended {result.status}: {result.reason}"]
    moved = [e.split()[1] for e in world.log if e.startswith("move ")]
    if moved != [f"rp{rp.index}" for rp in plan.route_points]:
        return [f"{spec.name}: the dry run visited {moved}, not the plan's route points in order"]
    return []


def _count(node: object) -> int:
    return 1 + sum(_count(c) for c in getattr(node, "children", ()))


def _run_problems(spec: TaskKindSpec, simulate_s: float) -> list[str]:
    assert spec.example is not None
    with tempfile.TemporaryDirectory(prefix="digsite-kind-run-") as tmp:
        run_dir = str(Path(tmp) / "run")
        cfg = RunConfig(str(spec.example), run_dir, progress=False, max_sim_s=simulate_s)
        try:
            summary = start(cfg)
        except DigsiteError as exc:
            return [f"{spec.name}: the example does not run: {exc}"]
    if summary.get("status") == "FAILURE":
        return [f"{spec.name}: the run failed: {summary.get('reason')}"]
    if not summary.get("cycles"):
        return [f"{spec.name}: no dig cycle in {simulate_s:g} simulated seconds"]
    return []
