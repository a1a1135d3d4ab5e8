"""A pause above a Timeout does not count as the timed child's running time."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from trees import idioms
from trees.clock import ManualClock


class Switch(py_trees.behaviour.Behaviour):
    def __init__(self) -> None:
        super().__init__("switch")
        self.on = True

    def update(self) -> Status:
        return Status.SUCCESS if self.on else Status.FAILURE


def test_time_paused_is_not_time_running():
    clock = ManualClock()
    switch = Switch()
    work = idioms.within(py_trees.behaviours.Running("work"), 5.0)
    root = idioms.pause_unless([switch], work)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(clock=clock)

    def run(seconds: float) -> float | None:
        """Tick for ``seconds``; the clock time the tree failed at, if it did."""
        for _ in range(round(seconds * 10)):
            tree.tick()
            if root.status == Status.FAILURE:
                return clock.now_s()
            clock.advance(0.1)
        return None

    assert run(3.0) is None  # 3 s of work
    switch.on = False
    assert run(20.0) is None  # paused far longer than the 5 s limit
    switch.on = True
    assert run(1.5) is None  # 4.5 s of work in all: still within the limit
    failed_at = run(1.0)  # the limit is reached after 2 s more of work
    assert failed_at is not None and abs(failed_at - 25.0) < 1e-6
