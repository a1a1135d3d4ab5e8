"""The clock that time-based nodes read: simulated time in the executive, wall time otherwise.

Timeout, Delay, Sleep and PauseUnless never read the wall clock themselves: they take a
``Clock`` from ``setup(clock=...)`` (py_trees hands ``BehaviourTree.setup(**kwargs)`` to every
node), so a tree ticked at 10 Hz in simulated time times out in simulated seconds. A timed node
ticked without a clock raises, rather than silently falling back to wall time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    def now_s(self) -> float: ...


class ManualClock:
    """A clock that moves only when told to (tests, and the simulator's tick loop)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self.t_s = float(start_s)

    def now_s(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> float:
        if dt_s < 0:
            raise ValueError("a clock does not run backwards")
        self.t_s += dt_s
        return self.t_s

    def set(self, t_s: float) -> None:
        self.t_s = float(t_s)


class _CallableClock:
    def __init__(self, fn: Callable[[], float]) -> None:
        self._fn = fn

    def now_s(self) -> float:
        return float(self._fn())


def as_clock(obj: Any) -> Clock:
    """A ``Clock`` from a clock or a zero-argument callable returning seconds."""
    if isinstance(obj, Clock):
        return obj
    if callable(obj):
        return _CallableClock(obj)
    raise TypeError(f"clock must have now_s() or be callable, got {type(obj).__name__}")


class Timed:
    """Mixin for nodes that read the clock handed to ``setup(clock=...)``."""

    _clock: Clock | None = None

    def setup(self, **kwargs: Any) -> None:
        if kwargs.get("clock") is not None:
            self._clock = as_clock(kwargs["clock"])

    def now_s(self) -> float:
        if self._clock is None:
            name = getattr(self, "name", "?")
            raise RuntimeError(
                f"{type(self).__name__} '{name}' needs a clock: set the tree up "
                "with setup(clock=...) (e.g. BehaviourTree.setup(clock=clock))"
            )
        return self._clock.now_s()


# Clocks that add dt each tick accumulate rounding (0.1 * 10 != 1.0); limits compare with this
# slack so a 1 s limit at 10 Hz trips on the 10th tick, not the 11th.
EPSILON_S = 1e-9


def reached(elapsed_s: float, limit_s: float) -> bool:
    """Whether ``elapsed_s`` has reached ``limit_s`` (within clock rounding)."""
    return elapsed_s >= limit_s - EPSILON_S


def setup_tree(root: Any, **kwargs: Any) -> None:
    """Call ``setup(**kwargs)`` on every node under ``root`` (children first, like py_trees)."""
    for node in root.iterate():
        node.setup(**kwargs)
