"""Plan -> behaviour tree, one per excavator, built from ``trees.idioms`` (functions named for
what they do, returning their root; no composite is subclassed).

The compiled tree, top down:

* ``EStopClear`` as a reactive guard: an emergency stop aborts the mission and cancels motion;
* ``NotPaused`` in an unbounded ``PauseUnless``: an operator pause holds the work, continue resumes;
* ``LocalisationHealthy`` and ``LidarAlive`` in a bounded ``PauseUnless`` (lost sensing pauses
  the work, and fails the mission if it stays lost too long or too often);
* a sequence with memory over the route points: each is a base move (BMSP, replanned on
  failure, timed) followed by its material-removal sub-tasks, each the paper's Algorithm 1 as a
  ``RepeatUntil`` over find-attack-point -> dig (stalls retry shallower) -> [wait for truck] ->
  dump, until the sub-task's end condition holds.

``compile_plan(plan, done=...)`` leaves out finished sub-tasks and route points, so a resumed
run continues at the first unfinished sub-task.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from base.plan import Plan, RoutePoint, Subtask
from base.tasks import DumpMode
from trees import idioms
from trees._base import Behaviour
from trees.context import first_pending_route_point
from trees.decorators import RetryUntilSuccessful
from trees.registry import REGISTRY, SkillRegistry
from trees.xml import write_tree_xml


@dataclass(frozen=True)
class CompileOptions:
    """Bounds of the compiled tree's loops, retries and timeouts."""

    backend: str = "hybrid_astar"
    replans: int = 2
    move_timeout_s: float = 600.0
    max_cycles: int = 80
    dig_retries: int = 3
    dig_timeout_s: float = 120.0
    dump_timeout_s: float = 120.0
    truck_timeout_s: float = 600.0
    truck_waits: int = 3
    max_sensing_pauses: int = 20
    max_sensing_pause_s: float = 120.0


def compile_plan(
    plan: Plan,
    *,
    namespace: str = "/exc1/",
    done: set[str] | frozenset[str] = frozenset(),
    options: CompileOptions | None = None,
    registry: SkillRegistry = REGISTRY,
    name: str | None = None,
) -> Behaviour:
    """The mission tree for ``plan``, leaving out the sub-tasks in ``done``."""
    opts = options or CompileOptions()

    def leaf(leaf_id: str, **kw: Any) -> Behaviour:
        return registry.build(leaf_id, namespace=namespace, **kw)

    start = first_pending_route_point(plan, set(done))
    todo = [] if start is None else list(plan.route_points[start:])
    work = idioms.in_order(
        name or plan.task.name, [_route_point(leaf, rp, done, opts) for rp in todo]
    )
    sensing = idioms.pause_unless(
        [leaf("LocalisationHealthy"), leaf("LidarAlive")],
        work,
        max_pauses=opts.max_sensing_pauses,
        max_pause_s=opts.max_sensing_pause_s,
        name="pause while localisation or LiDAR is lost",
    )
    operator = idioms.pause_unless([leaf("NotPaused")], sensing, name="pause on operator command")
    return idioms.guarded(operator, [leaf("EStopClear")], name="mission")


def _route_point(
    leaf: Any, rp: RoutePoint, done: set[str] | frozenset[str], opts: CompileOptions
) -> Behaviour:
    move = idioms.with_recovery(
        leaf("BaseMove", name=f"move to rp{rp.index}", route_point=rp.index, backend=opts.backend),
        leaf("Replan", name=f"replan rp{rp.index}", route_point=rp.index),
        retries=opts.replans,
        timeout_s=opts.move_timeout_s,
        name=f"drive to rp{rp.index}",
    )
    subtasks = [_material_removal(leaf, s, opts) for s in rp.subtasks if s.id not in done]
    return idioms.in_order(f"rp{rp.index} ({rp.kind.value})", [move, *subtasks])


def _material_removal(leaf: Any, sub: Subtask, opts: CompileOptions) -> Behaviour:
    """The paper's Algorithm 1 for one sub-task."""
    sid = sub.id
    scale = "{penetration_scale}"
    dig = idioms.with_recovery(
        leaf("Dig", name=f"dig {sid}", dig_params="{dig_params}", penetration_scale=scale),
        leaf("ReduceDepth", name="dig shallower", penetration_scale=scale),
        retries=opts.dig_retries,
        timeout_s=opts.dig_timeout_s,
        name=f"dig {sid}",
    )
    steps = [
        leaf("FindAttackPoint", name=f"attack point {sid}", subtask=sid, dig_params="{dig_params}"),
        leaf(
            "SetBlackboard", name="dig at full depth", value="1.0", output_key="penetration_scale"
        ),
        dig,
    ]
    if sub.dump.mode is DumpMode.TRUCK:
        wait = leaf(
            "WaitForTruck", name="wait for a truck", timeout_s=opts.truck_timeout_s, truck="{truck}"
        )
        steps.append(_retry(wait, opts.truck_waits))
        steps.append(
            idioms.within(
                leaf("Dump", name=f"dump {sid}", subtask=sid, truck="{truck}"), opts.dump_timeout_s
            )
        )
    else:
        steps.append(
            idioms.within(leaf("Dump", name=f"dump {sid}", subtask=sid), opts.dump_timeout_s)
        )
    cycle = idioms.in_order(f"cycle {sid}", steps)
    return idioms.repeat_until(
        leaf("SubtaskDone", name=f"{sid} done", subtask=sid),
        cycle,
        max_cycles=opts.max_cycles,
        name=f"remove {sid}",
    )


def _retry(node: Behaviour, attempts: int) -> Behaviour:
    return RetryUntilSuccessful(f"retry {node.name}", node, num_attempts=attempts)


def tree_id_for(plan: Plan) -> str:
    return "".join(w.capitalize() for w in plan.task.kind.split("_")) + "Mission"


def export_tree_xml(
    plan: Plan,
    path: str | Path,
    *,
    namespace: str = "/exc1/",
    options: CompileOptions | None = None,
) -> Path:
    """Write the compiled tree as BehaviorTree.CPP v4 XML (loads back to the same tree)."""
    root = compile_plan(plan, namespace=namespace, options=options)
    return Path(write_tree_xml(root, path, tree_id=tree_id_for(plan)))
