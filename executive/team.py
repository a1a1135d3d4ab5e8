"""One task divided between a team of excavators (issue 15, part 1): shares of the plan.

The unit of division is the work route point with its sub-tasks (the paper's division: a
column of a large pile is a run of route points, a trench or a pile one run). A share is a
contiguous segment of the plan's traversal, so the route points of one excavator lie together
and no excavator's route crosses another's share; each share keeps the traversal direction the
kind's geometry requires (a trench steps backwards over undug ground, a pile advances onto
cleared ground), and a transit route point (before a U-turn) goes with the share that drives
through it. Shares are balanced by volume: the contiguous partition that minimises the largest
share's volume (the linear-partition dynamic programme), ties broken towards equal route-point
counts. A sub-task's volume is its region's area times the height of material it removes (from
the layer above, or the task's top, down to its target).

``divide_plan(plan, team)`` returns one ``Share`` per excavator, each with a ``Plan`` of its own
(route points renumbered, sub-task ids kept team-wide so a report can say who did what) that the
compiler turns into that excavator's tree.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from base.errors import InputError
from base.plan import Plan, RouteKind, RoutePoint


@dataclass(frozen=True)
class Share:
    """One excavator's part of a team's plan."""

    excavator: str
    plan: Plan
    route_points: tuple[int, ...]  # indices in the team's plan
    volume_m3: float

    @property
    def subtask_ids(self) -> tuple[str, ...]:
        return tuple(s.id for s in self.plan.subtasks)


def subtask_volumes(plan: Plan) -> dict[str, float]:
    """Material each sub-task removes: region area x (height above its target of the layer
    above it, or of the task's top)."""
    top = plan.task.top_height_m
    out: dict[str, float] = {}
    above: dict[tuple, float] = {}  # region outline -> height the next layer starts from
    for sub in plan.subtasks:
        key = sub.region.polygon_map
        start = above.get(key, top)
        out[sub.id] = sub.region.area_m2 * max(start - sub.target_height_m, 0.0)
        above[key] = min(start, sub.target_height_m)
    return out


def divide_plan(plan: Plan, team: Sequence[str]) -> tuple[Share, ...]:
    """Divide ``plan`` between the excavators of ``team`` (see the module docstring)."""
    if len(team) < 1 or len(set(team)) != len(team):
        raise InputError(f"team {list(team)} must name at least one excavator, each once")
    volumes = subtask_volumes(plan)
    units = _units(plan)
    if len(units) < len(team):
        raise InputError(
            f"the plan has {len(units)} work route points, fewer than the team's {len(team)} "
            "excavators",
            field="team",
            valid=f"at most {len(units)} excavators on this task",
        )
    weights = [sum(volumes[s.id] for i in u for s in plan.route_points[i].subtasks) for u in units]
    cuts = _balanced_cuts(weights, len(team))
    shares = []
    for k, exc in enumerate(team):
        indices = tuple(i for u in units[cuts[k] : cuts[k + 1]] for i in u)
        shares.append(
            Share(
                exc, _share_plan(plan, indices, exc), indices, sum(weights[cuts[k] : cuts[k + 1]])
            )
        )
    return tuple(shares)


def _units(plan: Plan) -> list[list[int]]:
    """Route-point indices grouped as division units: a work route point, with the transit
    route points that follow it (the share that digs up to a U-turn drives through it)."""
    units: list[list[int]] = []
    for rp in plan.route_points:
        if rp.kind is RouteKind.WORK or not units:
            units.append([rp.index])
        else:
            units[-1].append(rp.index)
    return units


def _balanced_cuts(weights: list[float], k: int) -> list[int]:
    """Boundaries 0 = c0 < c1 < ... < ck = n of the contiguous partition of ``weights`` into
    ``k`` non-empty parts minimising the largest part (then the spread of part sizes)."""
    n = len(weights)
    prefix = [0.0]
    for w in weights:
        prefix.append(prefix[-1] + w)
    inf = (float("inf"), float("inf"))
    # best[j][i]: (largest part, sum of squared part counts) splitting the first i into j parts
    best = [[inf] * (n + 1) for _ in range(k + 1)]
    back = [[0] * (n + 1) for _ in range(k + 1)]
    best[0][0] = (0.0, 0.0)
    for j in range(1, k + 1):
        for i in range(j, n - (k - j) + 1):
            for c in range(j - 1, i):
                prev = best[j - 1][c]
                if prev == inf:
                    continue
                cand = (max(prev[0], prefix[i] - prefix[c]), prev[1] + (i - c) ** 2)
                if cand < best[j][i]:
                    best[j][i], back[j][i] = cand, c
    cuts = [n]
    for j in range(k, 0, -1):
        cuts.append(back[j][cuts[-1]])
    return cuts[::-1]


def _share_plan(plan: Plan, indices: tuple[int, ...], excavator: str) -> Plan:
    """The share as a plan of its own: its route points renumbered from 0, the first one's move
    without a nominal path (the excavator comes from wherever it stands)."""
    rps: list[RoutePoint] = []
    for new, old in enumerate(indices):
        rp = plan.route_points[old]
        move = rp.move if new else replace(rp.move, path=(), reverse_allowed=True)
        rps.append(replace(rp, index=new, move=move))
    notes = (*plan.notes, f"share of {excavator}: route points {indices[0]}..{indices[-1]}")
    return replace(plan, route_points=tuple(rps), notes=notes)


def shares_by_subtask(shares: Sequence[Share]) -> dict[str, str]:
    """Sub-task id -> the excavator whose share holds it."""
    return {sid: s.excavator for s in shares for sid in s.subtask_ids}
