"""The tick loop: every excavator's tree ticks at 10 Hz; in simulation the world steps between
ticks, as fast as it can (``realtime=False``) or paced to the wall clock.

A rich progress bar shows simulated time, volume removed, the current sub-task and the active
leaf. Ctrl-C (or SIGTERM) stops cleanly: the trees are halted (cancelling every motion) and the
run can be resumed from its journal.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Status
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from trees.context import ExcavatorContext
from trees.reasons import failure_reason

TICK_S = 0.1


@dataclass
class Agent:
    """One excavator: its tree and its context."""

    id: str
    tree: py_trees.trees.BehaviourTree
    context: ExcavatorContext
    status: Status = Status.INVALID
    reason: str | None = None
    finished_s: float | None = None

    @property
    def done(self) -> bool:
        return self.status in (Status.SUCCESS, Status.FAILURE)

    def active_leaf(self) -> str:
        tip = self.tree.root.tip()
        return tip.name if tip is not None else ""


@dataclass
class RunOutcome:
    status: str  # SUCCESS, FAILURE, TIMEOUT, INTERRUPTED
    sim_time_s: float
    wall_time_s: float
    ticks: int
    reasons: dict[str, str | None] = field(default_factory=dict)


class Stop(Exception):
    """Raised inside the loop when the user interrupts the run."""


class Runner:
    """Ticks agents against a world (or, without one, against wall time)."""

    def __init__(
        self,
        agents: Sequence[Agent],
        *,
        advance: Callable[[float], None] | None,
        now: Callable[[], float],
        realtime: bool = False,
        hooks: Sequence[Callable[[float], None]] = (),
        progress: Any = None,
    ) -> None:
        self.agents = list(agents)
        self.advance = advance
        self.now = now
        self.realtime = realtime or advance is None
        self.hooks = list(hooks)
        self.progress = progress
        self.ticks = 0
        self._stop = False

    def request_stop(self, *_: Any) -> None:
        self._stop = True

    def run(self, *, max_sim_s: float) -> RunOutcome:
        wall0 = time.monotonic()
        t_end = self.now() + max_sim_s
        old = signal.signal(signal.SIGTERM, self.request_stop)
        status = "TIMEOUT"
        try:
            while True:
                if self._stop:
                    raise KeyboardInterrupt
                self.tick_once()
                if all(a.done for a in self.agents):
                    ok = all(a.status == Status.SUCCESS for a in self.agents)
                    status = "SUCCESS" if ok else "FAILURE"
                    break
                if self.now() >= t_end - 1e-9:
                    break
                self._step(wall0)
        except KeyboardInterrupt:
            status = "INTERRUPTED"
            self.halt()
        finally:
            signal.signal(signal.SIGTERM, old)
            if self.progress is not None:
                self.progress.close()
        if status == "TIMEOUT":
            self.halt()
        return RunOutcome(
            status,
            self.now(),
            time.monotonic() - wall0,
            self.ticks,
            {a.id: a.reason for a in self.agents},
        )

    def tick_once(self) -> None:
        for agent in self.agents:
            if agent.done:
                continue
            tick_root(agent.tree)
            agent.status = agent.tree.root.status
            if agent.done:
                agent.finished_s = self.now()
                agent.reason = failure_reason(agent.tree.root)
        for hook in self.hooks:
            hook(self.now())
        self.ticks += 1
        if self.progress is not None:
            self.progress.update(self)

    def _step(self, wall0: float) -> None:
        if self.advance is not None:
            self.advance(TICK_S)
        if self.realtime:
            target = wall0 + self.ticks * TICK_S
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def halt(self) -> None:
        """Stop every tree (terminate() cancels running motions)."""
        for agent in self.agents:
            agent.tree.interrupt()


def tick_root(tree: py_trees.trees.BehaviourTree) -> None:
    """Tick a tree once. ``BehaviourTree.tick`` also walks every node of the tree after each
    tick for its 'full' visitors, which costs more than the tick itself on a compiled
    large-pile tree (a thousand nodes); we have none, so tick the root directly."""
    if tree.visitors or tree.pre_tick_handlers or tree.post_tick_handlers:
        tree.tick()
        return
    for _ in tree.root.tick():
        pass
    tree.count += 1


class ProgressBar:
    """A rich progress bar over simulated time and volume removed (updated once a second)."""

    def __init__(self, total_m3: float, removed: Callable[[], float], *, every: int = 10) -> None:
        self.removed = removed
        self.every = every
        self.progress = Progress(
            TextColumn("[bold]{task.fields[clock]}"),
            BarColumn(),
            TextColumn("{task.percentage:>5.1f}% of {task.total:.1f} m3"),
            TextColumn("{task.fields[where]}"),
            TimeElapsedColumn(),
            transient=False,
            refresh_per_second=4,
        )
        self.task = self.progress.add_task("run", total=max(total_m3, 1e-9), clock="", where="")
        self.progress.start()

    def update(self, runner: Runner) -> None:
        if runner.ticks % self.every:
            return
        t = runner.now()
        where = "; ".join(
            f"{a.id}: {a.context.current_subtask or '-'} / {a.active_leaf()}" for a in runner.agents
        )
        self.progress.update(
            self.task,
            completed=max(0.0, self.removed()),
            clock=f"sim {int(t // 60):02d}:{t % 60:04.1f}",
            where=where[:70],
        )

    def close(self) -> None:
        self.progress.stop()


def want_progress(flag: bool | None) -> bool:
    return sys.stderr.isatty() if flag is None else flag
