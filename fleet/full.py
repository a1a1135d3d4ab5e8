"""The full fidelity: every excavator runs its behaviour tree on the simulator, the trucks they
load drive in SUMO, one coordinator dispatches them (``digsite fleet simulate --mode full``).

``FullRun(site, run_dir)`` builds one ``sim.world.World`` for the whole site
(``fleet.full_world``), compiles each excavator's plan into its own tree and blackboard
namespace (``/exc1/``, ``/exc2/``), gives each an ``ExcavatorContext`` whose ``truck_source`` is
its ``TreeLoader``'s spotted bed (``fleet.full_loader``), and drives the ``Coordinator`` with
SUMO stepping at the executive's tick. One tick (0.1 s) is, in this order:

1. every tree ticks on the observations of time t (``executive.runner.Runner.tick_once``);
   a loader whose tree ended stops loading (its trucks are reassigned);
2. the world advances 0.1 s (100 Hz physics);
3. each loader looks at its spotted bed: soil that fell in is a pass at t + 0.1, and the truck
   follows the excavator to its new route point;
4. the coordinator processes everything up to t + 0.1 in time order: SUMO steps 0.1 s
   (arrivals, jams, teleports), the passes (a truck in its payload band is released and its
   SimTruck leaves with its bed emptied off site), timers (spotting, dumping) and faults.

SUMO's clock and the world's are checked equal after every tick. Faults take effect on the
tick grid (a fault's time is rounded up to the next 0.1 s): the trees act only on ticks, and a
pass seen at t is then always processed before a breakdown at t. In the full fidelity an
excavator is done when its tree ends (the terrain holds what there is to load, so the site
file's ``material_bank_m3`` is not used).
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import py_trees

from base.errors import SimulationError
from base.geometry import Pose2D
from executive.compiler import CompileOptions, compile_plan
from executive.report import zone_metrics
from executive.runner import TICK_S, Agent, tick_root
from fleet.coordinator import Coordinator
from fleet.full_loader import TreeLoader
from fleet.full_world import Member, build_site_world, members, stand_rules
from fleet.schedule import Schedule
from fleet.shift import make_travel
from fleet.site_model import HaulModel, Site
from sim.terrain import Terrain
from trees.context import Cursor, ExcavatorContext, RunControl
from trees.reasons import failure_reason

DEFAULT_RESOLUTION_M = 0.1


@dataclass(frozen=True)
class FullOptions:
    """Knobs of a full-fidelity run (the site file holds everything else)."""

    resolution_m: float = DEFAULT_RESOLUTION_M  # terrain grid of the simulated site
    backend: str = "hybrid_astar"  # BMSP base path planner
    policy: str | None = None  # dispatch policy (default: the site file's)


@dataclass
class ExcavatorRun:
    """One excavator of a full run: its plan, machine, tree, context and (if it loads) loader."""

    member: Member
    agent: Agent
    control: RunControl
    loader: TreeLoader | None
    target_m3: float
    stopped_s: float | None = None

    @property
    def id(self) -> str:
        return self.member.exc.id


def full_site(site: Site) -> Site:
    """The site as the full fidelity runs it: faults on the tick grid, no material limit."""
    faults = tuple(replace(f, at_s=_on_tick(f.at_s)) for f in site.faults)
    faults = tuple(f for f in faults if f.at_s < site.shift_s)
    excavators = tuple(
        replace(e, loading=replace(e.loading, material_bank_m3=None)) if e.loading else e
        for e in site.excavators
    )
    return replace(site, faults=faults, excavators=excavators)


def _on_tick(t_s: float) -> float:
    return round(math.ceil(t_s / TICK_S - 1e-9) * TICK_S, 9)


def _density_kw(density_t_m3: float) -> dict[str, Any]:
    """The site's soil density for the context's payload guard, where the context takes one."""

    params = inspect.signature(ExcavatorContext).parameters
    return {"density_t_m3": density_t_m3} if "density_t_m3" in params else {}


def _clear_namespace(namespace: str) -> None:
    """Forget what an earlier run in this process left under ``namespace`` (py_trees keeps one
    process-wide blackboard), so a run depends only on its site and seed."""
    storage = py_trees.blackboard.Blackboard.storage
    for key in [k for k in storage if k.startswith(namespace)]:
        py_trees.blackboard.Blackboard.unset(key)


def tick_agent(agent: Agent, t_s: float) -> None:
    """One tick of an excavator's tree, as ``executive.runner.Runner.tick_once`` does it (the
    loop here interleaves the world, the loaders and the coordinator between the trees)."""
    if agent.done:
        return
    tick_root(agent.tree)
    agent.status = agent.tree.root.status
    if agent.done:
        agent.finished_s = t_s
        agent.reason = failure_reason(agent.tree.root)


def task_terrain(terrain: Any, member: Member, margin_m: float = 1.0) -> Any:
    """The part of the site's terrain around one task's zone (its figures need no more)."""

    zone = np.asarray(member.plan.task.zone_polygon_map)
    (x0, y0), (x1, y1) = zone.min(axis=0) - margin_m, zone.max(axis=0) + margin_m
    rows, cols = terrain.window(x0, y0, x1, y1)
    r = terrain.resolution_m
    ox, oy = terrain.origin_xy
    return Terrain(
        terrain.heights[rows, cols],
        origin_xy=(ox + cols.start * r, oy + rows.start * r),
        resolution_m=r,
        ground=terrain.ground[rows, cols],
    )


PHASES = ("trees", "world", "fleet", "sumo")


class _TimedTravel:
    """The travel model, with the wall time of its stepping (``advance``) added up."""

    def __init__(self, inner: Any, phase_s: dict[str, float]) -> None:
        self._inner = inner
        self._phase_s = phase_s

    def advance(self, t_s: float) -> list[Any]:
        t0 = time.perf_counter()
        try:
            return self._inner.advance(t_s)
        finally:
            self._phase_s["sumo"] += time.perf_counter() - t0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


class FullRun:
    """A whole site's shift in the full fidelity (see the module docstring)."""

    def __init__(
        self,
        site: Site,
        run_dir: str | Path,
        options: FullOptions | None = None,
        *,
        on_tick: Callable[[float], None] | None = None,
    ) -> None:
        self.options = options or FullOptions()
        self.site = full_site(site)
        self.run_dir = Path(run_dir)
        self.on_tick = on_tick
        self.group = members(self.site)
        self.stands = stand_rules(self.site, self.group)
        self.world = build_site_world(
            self.site, self.group, self.stands, resolution_m=self.options.resolution_m
        )
        self.excavators = [self._excavator(m) for m in self.group]
        for run in self.excavators:
            run.target_m3 = zone_metrics(
                task_terrain(self.world.terrain, run.member), run.member.plan
            )["volume_above_goal_m3"]
        self.phase_s = dict.fromkeys(PHASES, 0.0)  # wall time per part of the tick loop
        self.travel = _TimedTravel(self._travel(), self.phase_s)
        loaders = {r.id: r.loader for r in self.excavators if r.loader is not None}
        self.coordinator = Coordinator(
            self.site,
            loaders=loaders,
            travel=self.travel,
            policy=self.options.policy,
            mode="full",
            dispatch_cycle_s=float(getattr(self.travel, "step_length_s", 0.0)),
        )
        for loader in loaders.values():
            loader.release = self.coordinator.release_truck
        self.wall_s = 0.0

    # -- building ------------------------------------------------------------------------------
    def _excavator(self, m: Member) -> ExcavatorRun:
        control = RunControl()
        loader = None
        if m.exc.loading is not None:
            loader = TreeLoader(
                m.exc.id,
                world=self.world,
                stand=self.stands[m.exc.id],
                centre_for_bed=self._centre_for_bed,
                control=control,
            )
        run = ExcavatorRun(m, self._agent(m, control, loader), control, loader, 0.0)
        if loader is not None:
            loader.restart = lambda t_s: self._restart(run, t_s)
        return run

    def _agent(self, m: Member, control: RunControl, loader: TreeLoader | None) -> Agent:
        """The excavator's context and compiled tree."""
        now = lambda: self.world.time_s  # noqa: E731 - the clock is the simulated time
        ctx = ExcavatorContext(
            m.exc.id,
            self.world.machines[m.exc.id],
            m.plan,
            now=now,
            control=control,
            truck_source=loader.truck_bed if loader is not None else None,
            backend=self.options.backend,
            **_density_kw(self.site.soil.bank_density_t_m3),
        )
        return Agent(m.exc.id, self._tree(m, ctx), ctx)

    def _tree(self, m: Member, ctx: ExcavatorContext) -> py_trees.trees.BehaviourTree:
        """The plan's tree over the sub-tasks not yet done, in the excavator's namespace."""

        ns = f"/{m.exc.id}/"
        _clear_namespace(ns)
        options = CompileOptions(backend=self.options.backend)
        root = compile_plan(m.plan, namespace=ns, done=ctx.done, options=options)
        tree = py_trees.trees.BehaviourTree(root)
        tree.setup(clock=ctx.now, context=ctx)
        return tree

    def _restart(self, run: ExcavatorRun, t_s: float) -> None:
        """After a repair the operator restarts the mission from where the machine stands: a
        fresh tree over the unfinished sub-tasks, as a resumed ``digsite run`` (the paused
        tree's timeouts counted the breakdown as running time). The context (what the machine
        knows of the zone, the run's records) carries on."""
        if run.agent.done:
            return
        ctx = run.agent.context
        run.agent.tree.interrupt()  # cancels whatever the paused tree still held
        ctx.cursor = Cursor(ctx.plan, ctx.done)
        ctx.cycle = None
        ctx.records.notes.append(
            f"{t_s:.1f} s: repaired; the mission restarts with {len(ctx.done)} sub-task(s) done"
        )
        run.agent = Agent(run.id, self._tree(run.member, ctx), ctx)

    def _centre_for_bed(self, truck_id: str, bed: Pose2D) -> Pose2D:
        return self.site.truck(truck_id).type.centre_for_bed(bed)

    def _travel(self) -> Any:
        sumo = self.site.haul.model is HaulModel.SUMO
        return make_travel(self.site, self.run_dir, full_fidelity=sumo)

    # -- running -------------------------------------------------------------------------------
    def run(self) -> Schedule:
        """Tick the whole shift; always closes SUMO. Returns the coordinator's schedule."""
        t0 = time.perf_counter()
        n = round(self.site.shift_s / TICK_S)
        try:
            self.coordinator.start(0.0)
            for k in range(1, n + 1):
                self._tick(round(k * TICK_S, 9))
        finally:
            self.travel.close()
            for run in self.excavators:
                run.agent.tree.interrupt()  # cancel what still moves
            self.wall_s = time.perf_counter() - t0
        return self.coordinator.finish(self.site.shift_s)

    def _tick(self, t_next: float) -> None:
        clock, ph = time.perf_counter, self.phase_s
        t0 = clock()
        for run in self.excavators:
            tick_agent(run.agent, self.world.time_s)
        self._stop_finished(self.world.time_s)
        t1 = clock()
        self.world.advance(TICK_S)
        t2 = clock()
        for run in self.excavators:
            if run.loader is not None:
                run.loader.scan(t_next)
                run.loader.follow()
        self.coordinator.run(t_next)
        self._check_aligned(t_next)
        t3 = clock()
        ph["trees"] += t1 - t0
        ph["world"] += t2 - t1
        ph["fleet"] += t3 - t2  # the coordinator with SUMO; SUMO alone is also in "sumo"
        if self.on_tick is not None:
            self.on_tick(t_next)

    def _stop_finished(self, t_s: float) -> None:
        for run in self.excavators:
            if run.stopped_s is not None or not run.agent.done:
                continue
            run.stopped_s = t_s
            if run.loader is None:
                continue
            ok = run.agent.status is py_trees.common.Status.SUCCESS
            detail = "its task is done" if ok else f"its tree failed: {run.agent.reason}"
            self.coordinator.stop_loader(run.id, t_s, detail)

    def _check_aligned(self, t_s: float) -> None:
        sumo_s = getattr(self.travel, "time_s", None)
        world_s = self.world.time_s
        if abs(world_s - t_s) > 1e-6 or (sumo_s is not None and abs(sumo_s - t_s) > 1e-6):
            raise SimulationError(
                f"the clocks drifted apart at {t_s:.1f} s: world {world_s:.3f} s, "
                f"SUMO {sumo_s} s (SUMO must step with the executive's {TICK_S:g} s tick)"
            )
