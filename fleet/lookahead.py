"""The look-ahead dispatch policy: a rollout of earliest-finish dispatching over a short horizon.

A rollout algorithm (Bertsekas, Tsitsiklis & Wu 1997) scores each candidate decision by
simulating what follows it under a simple base policy, and takes the best. Here the decision is
the asking truck's excavator; the simulation is deterministic (mean stand and dump times, the
travel model's leg estimates) and covers every working truck within ``horizon_s`` (from the
coordinator's ``Forecast``): a truck that finishes dumping goes to the excavator where it would
finish loading first, a loaded truck to the allowed dump where it would finish dumping first
(the coordinator's own dump rule), each excavator and dump serving in arrival order. The score
is the tonnes loaded within the horizon (a load cut by the horizon counts in proportion); ties
go to the candidate where the asking truck finishes loading first. Unlike the one-truck
heuristics it sees that a truck sent to a near, busy excavator delays the trucks behind it,
that a saturated dump holds up the trucks that use it, that a big truck under a small bucket
holds the stand for long, and that a truck barred from a road has a longer trip.
"""

from __future__ import annotations

import heapq

from fleet.dispatch import DispatchState, Forecast, PolicySpec, register_policy


def lookahead(
    state: DispatchState, *, horizon_s: float = 300.0, objective: str = "loaded"
) -> str | None:
    """The excavator whose choice loads the most tonnes within ``horizon_s`` in a rollout."""
    views = state.available()
    if not views:
        return None
    fc = state.forecast
    if fc is None or len(views) == 1:
        return min(views, key=lambda v: (v.eta_s + state.wait_s(v) + v.load_time_s, v.id)).id
    end_s = state.t_s + horizon_s
    best: tuple[float, float, str] | None = None
    for v in views:
        free = {u.id: u.free_at_s for u in views}
        start = max(state.t_s + v.eta_s, free[v.id])
        finish = start + v.load_time_s
        free[v.id] = finish
        own = fc.payload_t[(state.truck_type, v.id)]
        tonnes = _credit(start, finish, own, end_s) if objective == "loaded" else 0.0
        steps = [(t.t_s, t.truck_id, t.truck_type, t.where, t.loaded) for t in fc.trucks]
        steps.append((finish, state.truck_id, state.truck_type, v.id, True))
        tonnes += _roll(
            steps, free, {d: list(s) for d, s in fc.dump_slots.items()}, fc, end_s, objective
        )
        score = (-round(tonnes, 6), finish, v.id)
        if best is None or score < best:
            best = score
    assert best is not None
    return best[2]


def _roll(
    steps: list[tuple[float, str, str, str, bool]],
    free: dict[str, float],
    slots: dict[str, list[float]],
    fc: Forecast,
    end_s: float,
    objective: str = "loaded",
) -> float:
    """Play every truck forward to ``end_s``; the tonnes loaded in that time."""
    heapq.heapify(steps)
    tonnes = 0.0
    while steps:
        t, tid, ttype, where, loaded = heapq.heappop(steps)
        if t >= end_s:
            break
        if loaded:  # to the dump where it finishes first
            dump, finish = "", float("inf")
            for d in fc.dumps_of[where]:
                f = max(t + fc.haul_s[(ttype, where, d)], min(slots[d])) + fc.dump_s[d]
                if f < finish:
                    dump, finish = d, f
            slot = slots[dump]
            slot[slot.index(min(slot))] = finish
            if objective != "loaded" and finish <= end_s:
                tonnes += fc.payload_t[(ttype, where)]
            heapq.heappush(steps, (finish, tid, ttype, dump, False))
            continue
        pick, start, finish = "", 0.0, float("inf")
        for lid in sorted(free):  # to the excavator where it finishes loading first
            s = max(t + fc.return_s[(ttype, where, lid)], free[lid])
            f = s + fc.load_s[(ttype, lid)]
            if f < finish:
                pick, start, finish = lid, s, f
        if not pick:
            continue
        free[pick] = finish
        if objective == "loaded":
            tonnes += _credit(start, finish, fc.payload_t[(ttype, pick)], end_s)
        heapq.heappush(steps, (finish, tid, ttype, pick, True))
    return tonnes


def _credit(start_s: float, finish_s: float, payload_t: float, end_s: float) -> float:
    """The share of a load done by ``end_s`` (stand time counted evenly)."""
    if finish_s <= end_s:
        return payload_t
    if start_s >= end_s:
        return 0.0
    return payload_t * (end_s - start_s) / (finish_s - start_s)


register_policy(
    PolicySpec(
        "lookahead",
        lookahead,
        "rollout: each candidate excavator is tried in a 5 min deterministic simulation of "
        "every truck's next loads and dumps, the others dispatched by earliest finish; the "
        "most tonnes loaded in the horizon wins",
        "rollout algorithms, Bertsekas, Tsitsiklis & Wu (1997), J. Heuristics 3",
        forecast=True,
    )
)
