"""Dry-run leaves: a stand-in for every registered leaf, acting on a tiny fake plan.

``DryWorld`` is a fake plan/site (route points, sub-tasks that each need ``cycles`` dig-dumps,
optional stalls, blocked moves and LiDAR outages); ``dry_registry(world)`` is the registry's
specs (digsite's and plugins') with every factory replaced by a dry-run leaf on that world, so
any tree file -- the bundled library, an export, a plugin's tree -- ticks end to end without a
machine (``trees.conformance.dry_run``). Leaves digsite has no stand-in for (a plugin's) get
``DryLeaf``, which succeeds at once. Used by the conformance tests and ``bench/``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

from py_trees.common import Status

from trees.leaf import Leaf
from trees.ports import PortBinding
from trees.registry import REGISTRY, SkillRegistry

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING


@dataclass
class DryWorld:
    """A fake plan: route points with sub-tasks; each sub-task needs ``cycles`` dig-dumps."""

    route_points: dict[int, list[str]] = field(
        default_factory=lambda: {0: ["rp0/s0", "rp0/s1"], 1: [], 2: ["rp2/s0"]}
    )
    cycles: int = 2
    stall_digs: dict[str, int] = field(default_factory=dict)  # sub-task -> digs that stall
    blocked_moves: set[int] = field(default_factory=set)  # route points whose first move fails
    lidar_down_ticks: tuple[int, int] | None = None  # (from, to) tick numbers
    log: list[str] = field(default_factory=list)
    done_cycles: dict[str, int] = field(default_factory=dict)
    ticks: int = 0
    _rp_queue: list[int] | None = None
    _st_queue: dict[int, list[str]] = field(default_factory=dict)
    _stalled: dict[str, int] = field(default_factory=dict)
    _blocked: set[int] = field(default_factory=set)


class DryLeaf(Leaf):
    """A test leaf acting on a ``DryWorld``; subclasses take ``run_ticks`` ticks per action."""

    run_ticks = 0

    def __init__(self, name: str, ports: PortBinding, world: DryWorld) -> None:
        super().__init__(name, ports)
        self.world = world
        self._left = 0

    def setup(self, **kwargs: Any) -> None:
        pass

    def initialise(self) -> None:
        self._left = self.run_ticks

    def update(self) -> Status:
        if self._left > 0:
            self._left -= 1
            return R
        return self.finish()

    def finish(self) -> Status:
        return S


class EStopClear(DryLeaf):
    pass


class LocalisationHealthy(DryLeaf):
    pass


class LidarAlive(DryLeaf):
    def finish(self) -> Status:
        w = self.world
        if w.lidar_down_ticks and w.lidar_down_ticks[0] <= w.ticks < w.lidar_down_ticks[1]:
            return self.fail("LiDAR silent")
        return S


class NextRoutePoint(DryLeaf):
    def finish(self) -> Status:
        w = self.world
        if w._rp_queue is None:
            w._rp_queue = sorted(w.route_points)
        if not w._rp_queue:
            return self.fail("no route point left")
        rp = w._rp_queue.pop(0)
        w._st_queue[rp] = list(w.route_points[rp])
        self.ports.set("route_point", rp)
        return S


class NextSubtask(DryLeaf):
    def finish(self) -> Status:
        rp = self.ports.get("route_point")
        queue = self.world._st_queue.get(rp, [])
        if not queue:
            return self.fail(f"no sub-task left at rp{rp}")
        self.ports.set("subtask", queue.pop(0))
        return S


class BaseMove(DryLeaf):
    run_ticks = 3

    def finish(self) -> Status:
        rp = self.ports.get("route_point")
        w = self.world
        if rp in w.blocked_moves and rp not in w._blocked:
            w._blocked.add(rp)
            return self.fail(f"path to rp{rp} blocked")
        w.log.append(f"move rp{rp} {self.ports.get('backend')}")
        self.ports.set("path_length_m", 4.0)
        return S


class Replan(DryLeaf):
    def finish(self) -> Status:
        self.world.log.append(f"replan rp{self.ports.get('route_point')}")
        return S


class SubtaskDone(DryLeaf):
    def finish(self) -> Status:
        st = self.ports.get("subtask")
        if self.world.done_cycles.get(st, 0) >= self.world.cycles:
            return S
        return self.fail(f"{st} not done")


class FindAttackPoint(DryLeaf):
    def finish(self) -> Status:
        self.ports.set("dig_params", {"subtask": self.ports.get("subtask")})
        return S


class Dig(DryLeaf):
    run_ticks = 2

    def finish(self) -> Status:
        params = self.ports.get("dig_params")
        scale = self.ports.get("penetration_scale")
        st = params["subtask"]
        w = self.world
        if w._stalled.get(st, 0) < w.stall_digs.get(st, 0):
            w._stalled[st] = w._stalled.get(st, 0) + 1
            w.log.append(f"stall {st} scale={scale:.2f}")
            return self.fail(f"stall: bucket force over limit at {st}")
        w.log.append(f"dig {st} scale={scale:.2f}")
        return S


class ReduceDepth(DryLeaf):
    def finish(self) -> Status:
        scale = self.ports.get("penetration_scale")
        self.ports.set("penetration_scale", round(scale * 0.7, 6))
        return S


class WaitForTruck(DryLeaf):
    run_ticks = 1

    def finish(self) -> Status:
        self.ports.set("truck", {"truck_id": "t1"})
        return S


class Dump(DryLeaf):
    run_ticks = 1

    def finish(self) -> Status:
        st = self.ports.get("subtask")
        truck = self.ports.get("truck", None)
        w = self.world
        w.done_cycles[st] = w.done_cycles.get(st, 0) + 1
        w.log.append(f"dump {st}" + (f" into {truck['truck_id']}" if truck else ""))
        return S


class WaitForLidar(DryLeaf):
    pass


class NotPaused(DryLeaf):
    """The operator never pauses a dry run."""


DRY_LEAVES = {
    cls.__name__: cls
    for cls in (
        EStopClear,
        NotPaused,
        LocalisationHealthy,
        LidarAlive,
        NextRoutePoint,
        NextSubtask,
        BaseMove,
        Replan,
        SubtaskDone,
        FindAttackPoint,
        Dig,
        ReduceDepth,
        WaitForTruck,
        Dump,
        WaitForLidar,
    )
}


def dry_registry(world: DryWorld, registry: SkillRegistry | None = None) -> SkillRegistry:
    """``registry``'s specs (default: the real one) with every factory replaced by a dry-run
    leaf on ``world`` (``DryLeaf`` for a leaf without a stand-in of its own)."""
    source = REGISTRY if registry is None else registry
    return source.with_factories(
        lambda spec: functools.partial(DRY_LEAVES.get(spec.id, DryLeaf), world=world)
    )
