"""Taps on a run: what the tree commands and where its root is, for observers.

``CommandTap`` wraps the ``Machine`` port an ``ExcavatorContext`` hands its leaves and reports
every trajectory and base path they start (the recording writes them on the ROS topics a real
machine would receive); ``TrackerTap`` wraps the simulator's path tracker and reports every
velocity command (``cmd_vel``). Both delegate everything else, so the leaves see the same
machine.
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from typing import Any

import py_trees

from base.geometry import Pose2D
from skills.machine_port import BasePath, Handle, JointTrajectory, TrackCommand

TrajectoryListener = Callable[[float, JointTrajectory], None]
PathListener = Callable[[float, BasePath, Handle], None]
CmdVelListener = Callable[[float, float, float], None]


class CommandTap:
    """A ``Machine`` that forwards to ``inner`` and tells listeners what was started, when."""

    def __init__(self, inner: Any, now: Callable[[], float]) -> None:
        self._inner = inner
        self._now = now
        self.on_trajectory: list[TrajectoryListener] = []
        self.on_path: list[PathListener] = []

    def __getattr__(self, name: str) -> Any:  # id, model, observe, busy, ...
        return getattr(self._inner, name)

    def start_joint_trajectory(self, trajectory: JointTrajectory) -> Handle:
        handle: Handle = self._inner.start_joint_trajectory(trajectory)
        for fn in self.on_trajectory:
            fn(self._now(), trajectory)
        return handle

    def start_base_path(self, path: BasePath) -> Handle:
        handle: Handle = self._inner.start_base_path(path)
        for fn in self.on_path:
            fn(self._now(), path, handle)
        return handle


class TrackerTap:
    """A ``BaseTracker`` that forwards to ``inner`` and reports each command it gives."""

    def __init__(self, inner: Any, listener: CmdVelListener) -> None:
        self._inner = inner
        self._listener = listener

    def reset(self, path: BasePath) -> None:
        self._inner.reset(path)

    def command(self, pose: Pose2D, v_m_s: float, omega_rad_s: float, t_s: float) -> TrackCommand:
        cmd: TrackCommand = self._inner.command(pose, v_m_s, omega_rad_s, t_s)
        stop = cmd.done or cmd.failure is not None
        self._listener(t_s, 0.0 if stop else cmd.v_m_s, 0.0 if stop else cmd.omega_rad_s)
        return cmd


def tap_commands(context: Any) -> CommandTap:
    """Put a ``CommandTap`` between ``context``'s leaves and its machine (once)."""
    if not isinstance(context.machine, CommandTap):
        context.machine = CommandTap(context.machine, context.now)
    tap: CommandTap = context.machine
    return tap


def tap_tracker(machine: Any, listener: CmdVelListener) -> bool:
    """Wrap a simulated machine's ``tracker_factory`` so its commands reach ``listener``;
    False if the machine has none (a real machine's tracker runs elsewhere)."""
    factory = getattr(machine, "tracker_factory", None)
    if factory is None:
        return False

    def tapped(*args: Any) -> TrackerTap:
        return TrackerTap(factory(*args), listener)

    machine.tracker_factory = tapped
    return True


def tree_root(session: Any) -> py_trees.behaviour.Behaviour | None:
    """The root of the tree a session ticks.

    ``session.tree`` (a ``BehaviourTree``) when the session keeps it; otherwise the root is found
    from a leaf holding the session's context (every ``ContextLeaf`` keeps it as ``ctx``) by
    walking up its parents. Called once, from ``on_start``.
    """
    for attr in ("tree", "behaviour_tree"):
        tree = getattr(session, attr, None)
        if isinstance(tree, py_trees.trees.BehaviourTree):
            return tree.root
    context = getattr(session, "context", None)
    if context is None:
        return None
    for ref in gc.get_referrers(context):
        node = ref if isinstance(ref, py_trees.behaviour.Behaviour) else None
        if node is None and isinstance(ref, dict):
            node = next(
                (r for r in gc.get_referrers(ref) if isinstance(r, py_trees.behaviour.Behaviour)),
                None,
            )
        if node is not None and getattr(node, "ctx", None) is context:
            while node.parent is not None:
                node = node.parent
            return node
    return None
