"""The three digsite nodes, built from files: ``run_executive`` (an excavator's tree against a
``RosMachine``), ``serve_task_sim`` / ``serve_sim`` (the simulator on an excavator's topics) and
``run_fleet`` (the coordinator). ``app.commands.ros`` turns command lines into calls here;
each returns the summary the command prints. See docs/ros.md.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import py_trees

from app.ros.executive_node import ExecutiveLoop, ExecutivePublisher
from app.ros.fleet_node import FleetNode
from app.ros.machine import RosMachine
from app.ros.runtime import RosRuntime
from app.ros.sim_node import SimNode
from app.ros.sim_trucks import SimTrucks
from executive.compiler import CompileOptions, compile_plan, tree_id_for
from executive.report import zone_metrics
from executive.scenario import SiteOptions, build_world, is_truck_task
from skills.mpc import MPCTracker
from trees.context import ExcavatorContext, RunControl
from trees.xml import export_xml, load_tree

log = logging.getLogger("digsite.ros")


@dataclass(frozen=True)
class RosOptions:
    domain_id: int | None = None
    localhost_only: bool = False
    use_sim_time: bool = False


@contextlib.contextmanager
def stop_on_signals(stop: threading.Event | None = None) -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (main thread only)."""
    stop = stop or threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    handler = lambda *_: stop.set()  # noqa: E731
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def wait_for_stop(
    stop: threading.Event, poll: Callable[[], None] | None = None, period_s: float = 0.05
) -> None:
    while not stop.is_set():
        if poll is not None:
            poll()
        time.sleep(period_s)


# --- the executive -----------------------------------------------------------------------------


def run_executive(
    task: Any,
    model: Any,
    plan: Any,
    machine_id: str,
    *,
    ros: RosOptions,
    tree_path: str | None = None,
    truck_mode: bool = False,
    backend: str = "hybrid_astar",
    ready_timeout_s: float = 30.0,
    max_s: float = float("inf"),
    stop: threading.Event | None = None,
) -> dict[str, Any]:
    """Tick the excavator's tree (compiled from ``plan``, or ``tree_path``) at 10 Hz against
    the machine on ``/<machine_id>/...`` until it succeeds or fails (or ``stop``)."""

    with RosRuntime(
        "executive",
        namespace=f"/{machine_id}",
        domain_id=ros.domain_id,
        localhost_only=ros.localhost_only,
        use_sim_time=ros.use_sim_time,
    ) as rt:
        machine = RosMachine(
            rt.node,
            machine_id,
            model,
            truck_mode=truck_mode,
            tracker_factory=lambda: MPCTracker(model),
        )
        if ros.use_sim_time:
            rt.wait_for_clock(ready_timeout_s)
        machine.wait_ready(ready_timeout_s)
        out = ExecutivePublisher(rt.node, machine_id)
        loop = ExecutiveLoop(rt.now_s, out)
        ctx = ExcavatorContext(
            machine_id,
            machine,
            plan,
            now=loop.tick_clock.now_s,
            control=RunControl(),
            truck_source=machine.truck_bed if truck_mode else None,
            on_primitive=_log_primitive(machine_id),
            backend=backend,
        )
        root, xml = _tree(plan, machine_id, tree_path, backend)
        tree = py_trees.trees.BehaviourTree(root)
        tree.setup(clock=loop.tick_clock, context=ctx)
        out.plan(plan, rt.now_s())
        out.tree_xml(xml)
        with stop_on_signals(stop) as stopping:
            outcome = loop.run(tree, stopping, max_s=max_s)
        time.sleep(0.2)  # let the last status and the machine's stop commands go out
    cycles = ctx.records.cycles
    return {
        "node": "executive",
        "id": machine_id,
        "status": outcome.status,
        "reason": outcome.reason,
        "task": task.name,
        "machine": model.name,
        "sim_time_s": outcome.ended_s - outcome.started_s,
        "ticks": outcome.ticks,
        "cycles": len(cycles),
        "subtasks_done": len(ctx.done),
        "mean_fill_ratio": sum(c.fill_ratio for c in cycles) / len(cycles) if cycles else 0.0,
        "base_travel_m": ctx.records.base_travel_m,
    }


def _tree(plan: Any, machine_id: str, tree_path: str | None, backend: str) -> tuple[Any, str]:
    ns = f"/{machine_id}/"
    if tree_path:
        return load_tree(tree_path, namespace=ns).root, Path(tree_path).read_text("utf-8")
    root = compile_plan(plan, namespace=ns, options=CompileOptions(backend=backend))
    return root, export_xml(root, tree_id=tree_id_for(plan))


def _log_primitive(machine_id: str) -> Callable[[str, str, str, str | None], None]:
    def on_primitive(name: str, subtask: str, status: str, reason: str | None) -> None:
        log.info(
            "%s: %s %s %s%s", machine_id, subtask, name, status, f" ({reason})" if reason else ""
        )

    return on_primitive


# --- the simulator -----------------------------------------------------------------------------


def serve_sim(
    world: Any,
    machine_id: str,
    *,
    domain_id: int | None = None,
    localhost_only: bool = False,
    real_time_factor: float = 1.0,
    step_s: float | None = None,
    stop: threading.Event | None = None,
    trucks: bool = False,
) -> Any:
    """Serve ``world.machines[machine_id]`` on ``/<machine_id>/...`` until ``stop`` is set (or
    SIGINT / SIGTERM), stepping ``world.advance``; ``trucks``: also simulate the trucks the
    fleet spots there (``SimTrucks``). Returns the ``SimNode`` (its counters)."""

    machine = world.machines[machine_id]
    step = step_s or float(getattr(world, "physics_dt_s", 0.01))
    with RosRuntime(f"sim_{machine_id}", domain_id=domain_id, localhost_only=localhost_only) as ros:
        node = SimNode(
            ros.node,
            machine_id,
            machine,
            world.advance,
            step_s=step,
            real_time_factor=real_time_factor,
        )
        if trucks:
            node.after_step.append(
                SimTrucks(ros.node, machine_id, world, node.inbox_group).after_step
            )
        with stop_on_signals(stop) as stopping:
            wait_for_stop(stopping)
    return node


def serve_task_sim(
    task: Any,
    model: Any,
    plan: Any,
    machine_id: str,
    *,
    ros: RosOptions,
    resolution_m: float = 0.1,
    seed: int = 0,
    real_time_factor: float = 1.0,
    stop: threading.Event | None = None,
) -> dict[str, Any]:
    """The world ``digsite run`` would simulate for ``task``, served until stopped; returns
    what the excavator did to it."""

    if real_time_factor > 1.5 and "FASTDDS_BUILTIN_TRANSPORTS" not in os.environ:
        log.warning(
            "a simulator at %gx real time sends about %.0f scans a second; Fast DDS's "
            "default transports drop many of them (the tree's LiDAR guard then pauses "
            "the work): export FASTDDS_BUILTIN_TRANSPORTS=LARGE_DATA for every node "
            "(docs/ros.md)",
            real_time_factor,
            10 * real_time_factor,
        )
    world = build_world(task, plan, model, SiteOptions(resolution_m, seed), excavator_id=machine_id)
    target = zone_metrics(world.terrain, plan)["volume_above_goal_m3"]
    wall0 = time.monotonic()
    node = serve_sim(
        world,
        machine_id,
        domain_id=ros.domain_id,
        localhost_only=ros.localhost_only,
        real_time_factor=real_time_factor,
        stop=stop,
        trucks=is_truck_task(task),
    )
    metrics = zone_metrics(world.terrain, plan)
    wall = time.monotonic() - wall0
    removed = target - metrics["volume_above_goal_m3"]
    return {
        "node": "sim",
        "id": machine_id,
        "task": task.name,
        "sim_time_s": world.time_s,
        "wall_time_s": wall,
        "rtf": world.time_s / wall if wall > 0 else None,
        "steps": node.steps,
        "volume_target_m3": target,
        "volume_removed_m3": removed,
        "coverage": removed / target if target > 0 else 1.0,
        "max_residual_m": metrics["max_residual_m"],
        "soil_budget_relative_error": world.soil_budget()["relative_error"],
        "trucks": {
            tid: round(t.payload_t() + t.hauled_m3 * world.soil.density_t_m3, 3)
            for tid, t in sorted(world.trucks.items())
        },
        "errors": node.errors,
    }


# --- the fleet ---------------------------------------------------------------------------------


def run_fleet(
    site: Any,
    *,
    ros: RosOptions,
    out_dir: str | Path | None = None,
    stop: threading.Event | None = None,
    ready_timeout_s: float = 30.0,
    period_s: float = 0.02,
) -> dict[str, Any]:
    """The coordinator of ``site`` as a node, for its shift (or until stopped); returns the
    KPIs (and writes the report to ``out_dir``)."""

    wall0 = time.monotonic()
    with (
        tempfile.TemporaryDirectory(prefix="digsite-ros-fleet-") as tmp,
        RosRuntime(
            "fleet",
            namespace="/site",
            domain_id=ros.domain_id,
            localhost_only=ros.localhost_only,
            use_sim_time=ros.use_sim_time,
        ) as rt,
    ):
        if ros.use_sim_time:
            rt.wait_for_clock(ready_timeout_s)
        run_dir = Path(out_dir) if out_dir is not None else Path(tmp)
        run_dir.mkdir(parents=True, exist_ok=True)
        node = FleetNode(rt, site, run_dir)
        node.start()
        with stop_on_signals(stop) as stopping:
            while not stopping.is_set() and node.tick() < site.shift_s:
                time.sleep(period_s)
        result = node.finish(
            Path(out_dir) if out_dir is not None else None, wall_s=time.monotonic() - wall0
        )
        time.sleep(0.2)  # the KPIs go out before the node does
    return {"node": "fleet", "site": site.name, **result.kpis}
