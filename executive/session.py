"""``digsite run``: one task, end to end, on the simulator, with its journal and report.

A run directory holds ``plan.json``, ``tree.xml``, ``journal.sqlite`` (every sub-task and
primitive outcome, a world checkpoint at each finished sub-task), the report
(``terrain_before.png``, ``terrain_after.png``, ``plan.png``, ``fill.png``, ``kpis.json``) and
``summary.json``. ``resume(run_dir)`` continues a killed run from its last finished sub-task.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import py_trees

from base.errors import TaskFileError, TreeFileError
from base.plan import Plan
from base.tasks import Task
from base.validation import read_text
from executive.compiler import CompileOptions, compile_plan, export_tree_xml, tree_id_for
from executive.journal import Journal, JournalError
from executive.kinds import parse_task_text
from executive.outputs import OutputError, atomic_output, check_output_dir
from executive.planner import plan_task
from executive.plotting import plot_plan
from executive.report import (
    isolated_columns,
    plot_fill,
    regions_meeting_end,
    task_design,
    tolerance_metrics,
    write_json,
    zone_metrics,
)
from executive.runner import Agent, ProgressBar, Runner, RunOutcome, want_progress
from executive.scenario import SiteOptions, build_world, check_grid, is_truck_task, truck_stand
from executive.trucks import TruckShuttle
from sim.checkpoint import restore_into as restore_checkpoint
from sim.checkpoint import save as save_checkpoint
from sim.render import render_world
from skills.catalogue import MachineModel, get_machine
from skills.cycle_limit import cycle_limit
from trees.context import CycleRecord, ExcavatorContext, RunControl, RunRecords
from trees.palette import refuse_foreign, with_palettes
from trees.xml import load_tree

EXCAVATOR_ID = "exc1"
JOURNAL_VERSION = 1
ENDED = ("SUCCESS", "FAILURE")
END_CHECKPOINT = "<end>"


@dataclass(frozen=True)
class RunConfig:
    task_path: str
    out_dir: str
    machine: str | None = None
    machine_dirs: tuple[str, ...] = ()
    tree_path: str | None = None
    nodes_models: tuple[str, ...] = ()  # palettes declaring foreign nodes (refused, named)
    seed: int = 0
    resolution_m: float = 0.1
    realtime: bool = False
    progress: bool | None = None
    max_sim_s: float = 4 * 3600.0
    backend: str = "hybrid_astar"
    hard_layer_depth_m: float | None = None


class RunObserver(Protocol):
    """Something that watches a run (MCAP recorder, MAVLink telemetry, ROS publisher).

    ``on_start`` after the tree is built (``session.context``, ``session.world`` exist),
    ``on_tick`` after every 10 Hz tick, ``on_finish`` with the summary; an observer may also
    change ``session.control`` (pause / continue / emergency stop).
    """

    def on_start(self, session: Session) -> None: ...

    def on_tick(self, session: Session, t_s: float) -> None: ...

    def on_finish(self, session: Session, summary: dict[str, Any]) -> None: ...


class Session:
    """Everything one run holds: task, plan, world, tree, journal."""

    def __init__(
        self,
        cfg: RunConfig,
        task: Task,
        model: MachineModel,
        plan: Plan,
        journal: Journal,
        observers: Sequence[RunObserver] = (),
    ) -> None:
        self.observers = list(observers)
        self.cfg = cfg
        self.task = task
        self.model = model
        self.plan = plan
        self.journal = journal
        self.out = Path(cfg.out_dir)
        self.world = build_world(
            task,
            plan,
            model,
            _site_options(cfg),
            excavator_id=EXCAVATOR_ID,
        )
        self.machine = self.world.machines[EXCAVATOR_ID]
        self.design, self.tolerance_m = task_design(self.world.terrain, task)
        self.control = RunControl()
        self.records = RunRecords()
        self.done: set[str] = set()
        self.shuttle: TruckShuttle | None = None
        if is_truck_task(task):
            self.shuttle = TruckShuttle(
                self.world,
                lambda: truck_stand(task, self.machine.observe().base.pose2d(), model),
                bucket_m3=model.bucket_heaped_m3,
            )

    # -- state for checkpoints ------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        return {
            "done": sorted(self.context.done),
            "records": self.context.records.to_state(),
            "shuttle": self.shuttle.to_state() if self.shuttle else None,
        }

    def restore(self, state: dict[str, Any]) -> None:
        self.done = set(state.get("done", []))
        self.records = RunRecords.from_state(state.get("records", {}))
        if self.shuttle and state.get("shuttle"):
            self.shuttle.restore(state["shuttle"])

    def write_checkpoint(self, path: Path) -> None:
        """One file: the world's checkpoint and what the excavator knows (its terrain memory
        and dump views), so a resumed run plans exactly as the killed one would have."""

        with tempfile.TemporaryDirectory() as tmp:
            world = Path(tmp) / "world.ckpt"
            save_checkpoint(self.world, Path(world))
            blob = np.frombuffer(world.read_bytes(), dtype=np.uint8)
        ctx = self.context
        keys = list(ctx.dump_views)
        arrays: dict[str, Any] = {
            "world": blob,
            "memory_heights": ctx.memory.heights,
            "memory_carved": ctx.memory.carved,
            "view_keys": np.array(json.dumps(keys)),
        }
        arrays |= {f"view_{i}": np.asarray(ctx.dump_views[k]) for i, k in enumerate(keys)}
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)

    def read_checkpoint(self, path: Path) -> None:
        with np.load(path) as data, tempfile.TemporaryDirectory() as tmp:
            world = Path(tmp) / "world.ckpt"
            world.write_bytes(data["world"].tobytes())
            restore_checkpoint(self.world, Path(world))
            keys = [tuple(k) for k in json.loads(str(data["view_keys"]))]
            self._known = (
                data["memory_heights"].copy(),
                data["memory_carved"].copy(),
                {k: data[f"view_{i}"].copy() for i, k in enumerate(keys)},
            )

    # -- wiring ---------------------------------------------------------------------------
    def build_tree(self) -> py_trees.trees.BehaviourTree:
        now = lambda: self.world.time_s  # noqa: E731 - the clock is the simulated time
        self.context = ExcavatorContext(
            EXCAVATOR_ID,
            self.machine,
            self.plan,
            now=now,
            control=self.control,
            done=self.done,
            records=self.records,
            truck_source=self.shuttle.bed if self.shuttle else None,
            on_subtask_started=self._subtask_started,
            on_subtask_done=self._subtask_done,
            on_primitive=self._primitive,
            backend=self.cfg.backend,
        )
        ns = f"/{EXCAVATOR_ID}/"
        if self.cfg.tree_path:
            root = load_tree(self.cfg.tree_path, namespace=ns).root
        else:
            root = compile_plan(
                self.plan,
                namespace=ns,
                done=self.done,
                options=CompileOptions(backend=self.cfg.backend),
            )
        known = getattr(self, "_known", None)
        if known is not None:  # resumed: what the excavator knew when it was checkpointed
            self.context.memory.heights[:], self.context.memory.carved[:] = known[0], known[1]
            self.context.dump_views.update(known[2])
        tree = py_trees.trees.BehaviourTree(root)
        tree.setup(clock=now, context=self.context)
        return tree

    def _subtask_started(self, sid: str) -> None:
        rp = int(sid.split("/")[0][2:])
        self.journal.subtask_started(sid, rp, self.world.time_s)

    def _subtask_done(self, sid: str) -> None:
        t = self.world.time_s
        cycles = sum(1 for c in self.context.records.cycles if c.subtask == sid)
        self.journal.subtask_finished(sid, t, "done", cycles=cycles)
        self.journal.checkpoint(
            sid, t, self.write_checkpoint, self.state(), meta={"wall_time_s": self._wall_s()}
        )

    def _wall_s(self) -> float:
        """Wall time of every segment of this run so far (each resume adds one)."""
        return self._wall_before_s + (time.perf_counter() - self._segment_start)

    def _primitive(self, name: str, subtask: str, status: str, reason: str | None) -> None:
        self.journal.event(
            self.world.time_s, "primitive", subtask=subtask, name=name, status=status, reason=reason
        )

    # -- running --------------------------------------------------------------------------
    def execute(self, *, resumed: bool) -> dict[str, Any]:
        tree = self.build_tree()
        agent = Agent(EXCAVATOR_ID, tree, self.context)
        meta = self.journal.meta()
        target = float(meta["volume_target_m3"])
        progress = None
        if want_progress(self.cfg.progress):
            progress = ProgressBar(
                target,
                lambda: target - self._volume_above_goal_m3(),
            )
        hooks: list[Callable[[float], None]] = []
        if self.shuttle is not None:
            shuttle = self.shuttle
            hooks.append(lambda t: shuttle.tick(t, self.machine.busy))
        for obs in self.observers:
            obs.on_start(self)
            hooks.append(functools.partial(obs.on_tick, self))
        runner = Runner(
            [agent],
            advance=self.world.advance,
            now=lambda: self.world.time_s,
            realtime=self.cfg.realtime,
            hooks=hooks,
            progress=progress,
        )
        if self.shuttle is not None:
            self.shuttle.tick(self.world.time_s, self.machine.busy)
        self.journal.event(self.world.time_s, "run", status="resumed" if resumed else "started")
        self._wall_before_s = float(meta.get("wall_time_s", 0.0))
        self._segment_start = time.perf_counter()
        outcome = runner.run(max_sim_s=self.cfg.max_sim_s)
        wall = self._wall_s()
        end: dict[str, Any] = {
            "status": outcome.status,
            "reason": outcome.reasons.get(EXCAVATOR_ID),
            "data": {"sim_time_s": outcome.sim_time_s, "ticks": outcome.ticks},
        }
        if outcome.status in ENDED:  # the end state, so a lost report can be written again
            self.journal.checkpoint(
                END_CHECKPOINT,
                self.world.time_s,
                self.write_checkpoint,
                self.state(),
                meta={"wall_time_s": wall},
                run_event=end,
            )
        else:
            self.journal.set_meta(wall_time_s=wall)
            self.journal.event(self.world.time_s, "run", **end)
        summary = self.finish(outcome, resumed, wall_time_s=wall)
        for obs in self.observers:
            obs.on_finish(self, summary)
        return summary

    def _volume_above_goal_m3(self) -> float:
        return zone_metrics(self.world.terrain, self.plan, self.design)["volume_above_goal_m3"]

    def complete_report(self, ended: dict[str, Any]) -> dict[str, Any]:
        """Write the report of a run that ended (journal and end checkpoint) before it was."""
        self.build_tree()  # the context the report reads, restored from the end checkpoint
        data = ended.get("data") or {}
        outcome = RunOutcome(
            ended["status"],
            float(data.get("sim_time_s", self.world.time_s)),
            0.0,
            int(data.get("ticks", 0)),
            {EXCAVATOR_ID: ended.get("reason")},
        )
        wall = float(self.journal.meta().get("wall_time_s", 0.0))
        note = "report written by --resume from the journal and the end checkpoint"
        return self.finish(outcome, resumed=True, wall_time_s=wall, extra_notes=(note,))

    def finish(
        self,
        outcome: RunOutcome,
        resumed: bool,
        *,
        wall_time_s: float,
        extra_notes: tuple[str, ...] = (),
    ) -> dict[str, Any]:
        meta = self.journal.meta()
        metrics = zone_metrics(self.world.terrain, self.plan, self.design)
        fit = tolerance_metrics(self.world.terrain, self.plan, self.design, self.tolerance_m)
        target = float(meta["volume_target_m3"])
        removed = target - metrics["volume_above_goal_m3"]
        ok, n, failing = regions_meeting_end(self.world.terrain, self.plan)
        cycles = self.context.records.cycles
        fills = [c.fill_ratio for c in cycles]
        budget = self.world.soil_budget()
        wall = wall_time_s
        summary = {
            "status": outcome.status,
            "reason": outcome.reasons.get(EXCAVATOR_ID),
            "task": self.task.name,
            "kind": self.plan.task.kind,
            "machine": self.model.name,
            "seed": self.cfg.seed,
            "sim_time_s": outcome.sim_time_s,
            "wall_time_s": wall,
            "rtf": outcome.sim_time_s / wall if wall > 0 else None,
            "volume_target_m3": target,
            "volume_removed_m3": removed,
            "coverage": removed / target if target > 0 else 1.0,
            "max_residual_m": metrics["max_residual_m"],
            "mean_residual_m": metrics["mean_residual_m"],
            "cycles": len(cycles),
            "mean_fill_ratio": sum(fills) / len(fills) if fills else 0.0,
            **cycle_figures(cycles, self.model, self.task),
            "route_points": len(self.plan.route_points),
            "subtasks": n,
            "subtasks_done": len(self.context.done),
            "regions_meeting_end_condition": ok,
            "isolated_columns": isolated_columns(self.world.terrain, self.plan),
            "regions_failing": failing,
            "base_travel_m": self.context.records.base_travel_m,
            "soil_budget_relative_error": budget["relative_error"],
            **fit,
            "terrain_digest": self.world.terrain.digest(),
            "trucks_loaded": len(self.shuttle.loads) if self.shuttle else 0,
            "resumed": resumed,
            "notes": [*self.context.records.notes, *extra_notes],
            "out_dir": str(self.out),
        }
        self._write_report(summary)
        return summary

    def _write_report(self, summary: dict[str, Any]) -> None:
        """Each file whole (temporary name, then rename); ``summary.json`` last, so its presence
        means the report is complete."""
        with atomic_output(self.out / "terrain_after.png") as tmp:
            render_world(
                self.world,
                tmp,
                title=f"{self.task.name}: after",
                polygons=[self.plan.task.zone_polygon_map],
            )
        with atomic_output(self.out / "fill.png") as tmp:
            plot_fill(self.context.records, self.model.bucket_heaped_m3, tmp)
        with atomic_output(self.out / "kpis.json") as tmp:
            write_json(tmp, summary)
        with atomic_output(self.out / "summary.json") as tmp:
            write_json(tmp, summary)


def cycle_figures(cycles: Sequence[CycleRecord], model: MachineModel, task: Task) -> dict[str, Any]:
    """Median cycle time and its phases (dig: find the attack point, approach, penetrate, drag,
    curl; transfer: lift, swing, any wait for a truck, dump, return) over the finished cycles,
    and ``cycle_efficiency``: the machine's limit (``skills.cycle_limit``, 90 deg swing to the
    task's kind of dump) over the median cycle."""
    done = [c for c in cycles if c.dump_end_s > c.start_s and c.dig_end_s > c.start_s]
    if not done:
        return {"median_cycle_s": None, "cycle_efficiency": None, "cycle_phases_median_s": {}}
    total = float(np.median([c.dump_end_s - c.start_s for c in done]))
    limit = cycle_limit(model, target="truck" if is_truck_task(task) else "spoil").total_s
    return {
        "median_cycle_s": total,
        "cycle_efficiency": limit / total,
        "cycle_limit_s": limit,
        "cycle_phases_median_s": {
            "dig": float(np.median([c.dig_end_s - c.start_s for c in done])),
            "transfer": float(np.median([c.dump_end_s - c.dig_end_s for c in done])),
        },
    }


# -- entry points ---------------------------------------------------------------------------------


def start(cfg: RunConfig, observers: Sequence[RunObserver] = ()) -> dict[str, Any]:
    """A new run in ``cfg.out_dir``: everything is checked first, then the run directory appears
    complete (journal meta, plan, tree, pictures) by one rename, or not at all."""
    out = _check_new_run_dir(Path(cfg.out_dir))
    text = read_text(cfg.task_path, TaskFileError)
    task = parse_task_text(text, cfg.task_path, machine=cfg.machine)
    model = get_machine(
        task.machine,
        cfg.machine_dirs,
        file=None if cfg.machine else cfg.task_path,
        field="--machine" if cfg.machine else "machine",
        line=None if cfg.machine else task.field_lines.get("machine"),
    )
    if cfg.tree_path:
        registry = with_palettes(cfg.nodes_models)
        # validate, and refuse a tree of foreign nodes naming every one of them
        refuse_foreign(
            load_tree(cfg.tree_path, registry, namespace=f"/{EXCAVATOR_ID}/", instantiate=False)
        )
    plan = plan_task(task, model)
    if cfg.tree_path:
        check_tree_against_plan(cfg.tree_path, plan)
    check_grid(task, plan, model, _site_options(cfg), field="--resolution")
    tmp = _partial_dir(out)
    try:
        session = _create_run(cfg, task, model, plan, text, tmp, observers)
        os.replace(tmp, out)  # onto nothing, or onto an empty directory
        _fsync_dir(out.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    session.journal = Journal(out, create=False)
    return session.execute(resumed=False)


def _site_options(cfg: RunConfig) -> SiteOptions:
    return SiteOptions(cfg.resolution_m, cfg.seed, hard_layer_depth_m=cfg.hard_layer_depth_m)


def _check_new_run_dir(out: Path) -> Path:
    check_output_dir(out, "--out")
    if (out / "journal.sqlite").exists():
        raise OutputError(
            f"already holds a run; resume it with `digsite run --resume {out}`",
            file=out,
            field="--out",
            valid="a new or empty directory",
        )
    if out.is_dir() and any(out.iterdir()):
        raise OutputError(
            "exists and is not empty", file=out, field="--out", valid="a new or empty directory"
        )
    return out


def _partial_dir(out: Path) -> Path:
    """A fresh hidden directory beside ``out``; leftovers of killed starts are removed."""
    out.parent.mkdir(parents=True, exist_ok=True)
    for old in out.parent.glob(f".{out.name}.partial-*"):
        pid = old.name.rpartition("-")[2]
        if not pid.isdigit() or not _alive(int(pid)):
            shutil.rmtree(old, ignore_errors=True)
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    return tmp


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _create_run(
    cfg: RunConfig,
    task: Task,
    model: MachineModel,
    plan: Plan,
    text: str,
    tmp: Path,
    observers: Sequence[RunObserver],
) -> Session:
    journal = Journal(tmp, create=True)
    session = Session(cfg, task, model, plan, journal, observers)
    target = zone_metrics(session.world.terrain, plan, session.design)["volume_above_goal_m3"]
    journal.set_meta(  # meta first: a journal without it is never seen under the real name
        version=JOURNAL_VERSION,
        config=asdict(cfg),
        task_text=text,
        task_sha256=hashlib.sha256(text.encode()).hexdigest(),
        plan_sha256=hashlib.sha256(plan.to_json().encode()).hexdigest(),
        fingerprint=session.world.fingerprint(),
        volume_target_m3=target,
        tree_id=tree_id_for(plan),
        wall_time_s=0.0,
    )
    (tmp / "plan.json").write_text(plan.to_json() + "\n", encoding="utf-8")
    if cfg.tree_path:
        shutil.copyfile(cfg.tree_path, tmp / "tree.xml")
    else:
        export_tree_xml(
            plan,
            tmp / "tree.xml",
            namespace=f"/{EXCAVATOR_ID}/",
            options=CompileOptions(backend=cfg.backend),
        )
    plot_plan(plan, tmp / "plan.png")
    render_world(
        session.world,
        tmp / "terrain_before.png",
        title=f"{task.name}: before",
        polygons=[plan.task.zone_polygon_map],
    )
    journal.close()
    return session


def check_tree_against_plan(tree_path: str, plan: Plan) -> None:
    """Literal route points and sub-tasks in an authored tree must exist in the plan."""

    loaded = load_tree(tree_path, namespace=f"/{EXCAVATOR_ID}/")
    n = len(plan.route_points)
    ids = {s.id for s in plan.subtasks}
    for node in loaded.root.iterate():
        ports = getattr(node, "ports", None)
        values = getattr(ports, "values", None)
        if not isinstance(values, dict):
            continue
        rp = values.get("route_point")
        if rp is not None and not (isinstance(rp, int) and 0 <= rp < n):
            raise TreeFileError(
                f"route point {rp!r} is not in the plan of this task",
                file=tree_path,
                field=f"{node.name}.route_point",
                valid=f"0 to {n - 1}, or a blackboard pointer such as {{route_point}}",
            )
        sid = values.get("subtask")
        if sid is not None and sid not in ids:
            raise TreeFileError(
                f"sub-task {sid!r} is not in the plan of this task",
                file=tree_path,
                field=f"{node.name}.subtask",
                valid=", ".join(sorted(ids)[:8]) + (", ..." if len(ids) > 8 else ""),
            )


_CONFIG_TYPES: dict[str, tuple[type, ...]] = {
    "task_path": (str,),
    "out_dir": (str,),
    "machine": (str, type(None)),
    "machine_dirs": (list,),
    "tree_path": (str, type(None)),
    "seed": (int,),
    "resolution_m": (float, int),
    "realtime": (bool,),
    "max_sim_s": (float, int),
    "backend": (str,),
    "hard_layer_depth_m": (float, int, type(None)),
}


def _config_from_meta(journal: Journal, meta: dict[str, Any], run_dir: str) -> RunConfig:
    """The run's configuration from its journal, or a ``JournalError`` naming the bad entry."""
    if meta.get("version") != JOURNAL_VERSION:
        raise JournalError(
            f"{journal.path}: journal version {meta.get('version')!r} is not {JOURNAL_VERSION}"
            " (not a digsite run journal, or a damaged one)"
        )
    for key in ("config", "task_text", "plan_sha256", "fingerprint", "volume_target_m3"):
        if key not in meta:
            raise JournalError(f"{journal.path}: meta entry '{key}' is missing; start a new run")
    config = meta["config"]
    if not isinstance(config, dict):
        raise JournalError(f"{journal.path}: meta entry 'config' is not a mapping")
    for key, types in _CONFIG_TYPES.items():
        value = config.get(key, _ABSENT)
        if (
            value is _ABSENT
            or isinstance(value, bool) != (bool in types)
            or not isinstance(value, types)
        ):
            raise JournalError(
                f"{journal.path}: meta entry config.{key} is {value!r}"
                if value is not _ABSENT
                else f"{journal.path}: meta entry config.{key} is missing; start a new run"
            )
    for key, (lo, hi) in _CONFIG_RANGES.items():
        value = config[key]
        if value is not None and not (math.isfinite(value) and lo <= value <= hi):
            raise JournalError(
                f"{journal.path}: meta entry config.{key} = {value!r} is not {lo:g} to {hi:g}"
            )
    if config["backend"] not in ("hybrid_astar", "ompl"):
        raise JournalError(f"{journal.path}: meta entry config.backend is {config['backend']!r}")
    if not isinstance(meta["task_text"], str):
        raise JournalError(f"{journal.path}: meta entry 'task_text' is not text")
    if not isinstance(meta.get("wall_time_s", 0.0), int | float):
        raise JournalError(f"{journal.path}: meta entry 'wall_time_s' is not a number")
    palettes = config.get("nodes_models", [])
    if not (isinstance(palettes, list) and all(isinstance(p, str) for p in palettes)):
        raise JournalError(f"{journal.path}: meta entry config.nodes_models is {palettes!r}")
    values = {k: config[k] for k in _CONFIG_TYPES}
    values |= {
        "machine_dirs": tuple(config["machine_dirs"]),
        "nodes_models": tuple(palettes),
        "out_dir": str(run_dir),
    }
    return RunConfig(**values)


_ABSENT: Any = object()
_CONFIG_RANGES = {  # as the CLI bounds them (executive/commands/run.py)
    "seed": (0, 2**32 - 1),
    "resolution_m": (0.02, 2.0),
    "max_sim_s": (1e-9, 30 * 86400.0),
    "hard_layer_depth_m": (1e-9, 50.0),
}


def resume(
    run_dir: str, *, progress: bool | None = None, observers: Sequence[RunObserver] = ()
) -> dict[str, Any]:
    """Continue the run in ``run_dir`` from its last finished sub-task; complete the report of
    a run that ended before its report was written."""
    journal = Journal(run_dir, create=False)
    meta = journal.meta()
    cfg = replace(_config_from_meta(journal, meta, run_dir), progress=progress)
    task = parse_task_text(meta["task_text"], cfg.task_path, machine=cfg.machine)
    model = get_machine(task.machine, cfg.machine_dirs)
    plan = plan_task(task, model)
    if hashlib.sha256(plan.to_json().encode()).hexdigest() != meta["plan_sha256"]:
        raise JournalError(
            f"{journal.path}: the task now plans differently (machine model or "
            "digsite changed); start a new run"
        )
    finished = [e for e in journal.events("run") if e["status"] in ENDED]
    if finished and (Path(run_dir) / "summary.json").is_file():
        raise JournalError(
            f"{journal.path}: this run already ended with {finished[-1]['status']}"
            f" and its report is complete in {run_dir}; nothing to resume"
        )
    session = Session(cfg, task, model, plan, journal, observers)
    if session.world.fingerprint() != meta["fingerprint"]:
        raise JournalError(f"{journal.path}: the simulated site differs from the journal's")
    ck = journal.last_checkpoint()
    if ck is not None:
        session.read_checkpoint(ck.path)
        session.restore(ck.state)
    if finished:
        return session.complete_report(finished[-1])
    return session.execute(resumed=True)
