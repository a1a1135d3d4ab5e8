"""Dispatch policies: which excavator an empty truck leaving a dump goes to.

Each policy is a free function ``policy(state, *, knobs...) -> excavator id | None`` over a frozen
``DispatchState`` snapshot the coordinator builds (networkx style: strategies are callables,
knobs keyword-only). ``None`` means no excavator can take the truck now; the coordinator parks
it and asks again when one can. ``POLICIES`` maps the ``--policy`` names to the functions.

``lp_guided`` follows target haul rates from ``solve_haul_rates``, a linear programme (cvxpy,
HiGHS) over loader capacity, dump capacity and the fleet's truck-hours; the online choice sends
each truck to the excavator furthest behind its target rate (openmines' LP-guided dispatcher
and White & Olson's DISPATCH work this way).
"""

from __future__ import annotations

import contextlib
import difflib
import os
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from base.errors import InputError, PlanningError


@dataclass(frozen=True)
class LoaderView:
    """One excavator as a dispatcher sees it when a truck asks."""

    id: str
    available: bool
    queued: int  # trucks waiting at its staging point
    at_stand: bool  # a truck moving onto, spotting at or loading at its stand
    en_route: int  # trucks already sent, still driving to its staging point
    free_at_s: float  # when it would finish every truck already sent (FIFO estimate)
    load_time_s: float  # expected stand time per truck: exchange + loading
    eta_s: float  # the asking truck's driving time to its staging point

    @property
    def trucks(self) -> int:
        return self.queued + int(self.at_stand) + self.en_route


@dataclass(frozen=True)
class DispatchState:
    t_s: float
    truck_id: str
    home: str | None  # the truck's fixed-assignment excavator
    origin: str  # where it asks from ("dump:D1", "park")
    loaders: tuple[LoaderView, ...]  # sorted by id, so ties break the same way
    rates_per_h: Mapping[str, float] = field(default_factory=dict)  # LP targets
    sent_since_solve: Mapping[str, int] = field(default_factory=dict)
    solved_at_s: float = 0.0

    def available(self) -> tuple[LoaderView, ...]:
        return tuple(v for v in self.loaders if v.available)

    def arrival_s(self, v: LoaderView) -> float:
        return self.t_s + v.eta_s

    def wait_s(self, v: LoaderView) -> float:
        """Expected wait at the staging point: the loader is still busy with earlier trucks."""
        return max(v.free_at_s - self.arrival_s(v), 0.0)

    def hang_s(self, v: LoaderView) -> float:
        """Expected loader idle (hang) time until this truck arrives."""
        return max(self.arrival_s(v) - v.free_at_s, 0.0)


Policy = Callable[..., "str | None"]


def _pick(
    views: Sequence[LoaderView], key: Callable[[LoaderView], tuple[float, ...]]
) -> str | None:
    return min(views, key=lambda v: (*key(v), v.id)).id if views else None


def shortest_queue(state: DispatchState, *, count_en_route: bool = True) -> str | None:
    """The excavator with the fewest trucks sent to it (then the nearest)."""
    return _pick(
        state.available(),
        lambda v: (v.trucks if count_en_route else v.queued + int(v.at_stand), v.eta_s),
    )


def least_truck_wait(state: DispatchState, *, include_travel: bool = False) -> str | None:
    """The excavator where the truck is expected to wait least (then the earliest load start).

    ``include_travel``: minimise driving + waiting instead (earliest start of loading)."""
    if include_travel:
        return _pick(state.available(), lambda v: (v.eta_s + state.wait_s(v),))
    return _pick(state.available(), lambda v: (state.wait_s(v), v.eta_s + state.wait_s(v)))


def least_hang(state: DispatchState) -> str | None:
    """The excavator expected to stand idle longest before the truck arrives (minimises
    excavator hang time); with none idle, the one where the truck waits least."""
    return _pick(state.available(), lambda v: (-state.hang_s(v), state.wait_s(v), v.eta_s))


def fixed(state: DispatchState, *, fallback: Policy = shortest_queue) -> str | None:
    """Always the truck's home excavator; while it is down, ``fallback`` chooses."""
    home = next((v for v in state.loaders if v.id == state.home), None)
    if home is not None and home.available:
        return home.id
    return fallback(state)


def lp_guided(state: DispatchState, *, fallback: Policy = least_truck_wait) -> str | None:
    """The excavator furthest behind its LP target rate by the time the truck would arrive.

    Deficit = target rate x (arrival - time of the last solve) - trucks sent since then; ties go
    to the nearer excavator. Without positive rates (not solved, or nothing can be hauled),
    ``fallback`` chooses."""
    views = [v for v in state.available() if state.rates_per_h.get(v.id, 0.0) > 1e-9]
    if not views:
        return fallback(state)

    def deficit(v: LoaderView) -> float:
        due = state.rates_per_h[v.id] / 3600.0 * (state.arrival_s(v) - state.solved_at_s)
        return due - state.sent_since_solve.get(v.id, 0)

    return _pick(views, lambda v: (-round(deficit(v), 9), v.eta_s))


POLICIES: dict[str, Policy] = {
    "fixed": fixed,
    "shortest_queue": shortest_queue,
    "least_truck_wait": least_truck_wait,
    "least_hang": least_hang,
    "lp_guided": lp_guided,
}
RATE_POLICIES = frozenset({"lp_guided"})


def get_policy(name: str) -> Policy:
    if name not in POLICIES:
        close = difflib.get_close_matches(name, list(POLICIES), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise InputError(
            f"unknown dispatch policy '{name}'{hint}",
            field="--policy",
            valid=", ".join(sorted(POLICIES)),
        )
    return POLICIES[name]


# -- dumps ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DumpView:
    id: str
    free_at_s: float  # when a slot frees for a truck arriving now (FIFO estimate)
    eta_s: float
    dump_time_s: float


def earliest_dump(
    t_s: float,
    dumps: Sequence[DumpView],
    *,
    rates_per_h: Mapping[str, float] | None = None,
    sent_since_solve: Mapping[str, int] | None = None,
    solved_at_s: float = 0.0,
) -> str:
    """The dump where a loaded truck finishes dumping first; with LP rates for this loader's
    dumps, the one furthest behind its target instead."""
    if rates_per_h and any(rates_per_h.get(d.id, 0.0) > 1e-9 for d in dumps):
        sent = sent_since_solve or {}

        def deficit(d: DumpView) -> float:
            return rates_per_h.get(d.id, 0.0) / 3600.0 * (t_s + d.eta_s - solved_at_s) - sent.get(
                d.id, 0
            )

        return min(dumps, key=lambda d: (-round(deficit(d), 9), d.eta_s, d.id)).id
    return min(dumps, key=lambda d: (max(t_s + d.eta_s, d.free_at_s) + d.dump_time_s, d.id)).id


# -- the LP --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoaderCapacity:
    id: str
    load_time_s: float  # stand time per truck (exchange + loading); capacity 3600 / it
    dumps: tuple[str, ...]
    available: bool = True


@dataclass(frozen=True)
class DumpCapacity:
    id: str
    dump_time_s: float
    capacity: int  # trucks at once: 3600 x capacity / dump_time_s trucks per hour


@dataclass(frozen=True)
class HaulRates:
    """Target flows in trucks per hour: loaded loader->dump and empty dump->loader."""

    loads_per_h: Mapping[tuple[str, str], float]
    empties_per_h: Mapping[tuple[str, str], float]
    trucks_used: float
    status: str

    def loader_per_h(self, loader: str) -> float:
        return sum(r for (i, _), r in self.loads_per_h.items() if i == loader)

    def dump_per_h(self, loader: str) -> dict[str, float]:
        return {j: r for (i, j), r in self.loads_per_h.items() if i == loader}


def solve_haul_rates(
    loaders: Sequence[LoaderCapacity],
    dumps: Sequence[DumpCapacity],
    haul_s: Mapping[tuple[str, str], float],
    return_s: Mapping[tuple[str, str], float],
    trucks: int,
    *,
    truck_hour_cost: float = 1e-3,
) -> HaulRates:
    """Maximise truckloads per hour subject to loader capacity, dump capacity, flow balance
    (every loaded trip to a dump returns empty to some loader) and the fleet's truck-seconds;
    a small cost per truck-hour prefers the shorter cycles among equal productions."""
    import cvxpy as cp

    pairs = [(e.id, j) for e in loaders for j in e.dumps if (e.id, j) in haul_s]
    rpairs = [(d.id, e.id) for d in dumps for e in loaders if (d.id, e.id) in return_s]
    if not pairs or not rpairs:
        return HaulRates({}, {}, 0.0, "no legs")
    x = cp.Variable(len(pairs), nonneg=True)
    y = cp.Variable(len(rpairs), nonneg=True)
    load = {e.id: e for e in loaders}
    dump = {d.id: d for d in dumps}
    cons = []
    for e in loaders:
        ix = [k for k, (i, _) in enumerate(pairs) if i == e.id]
        iy = [k for k, (_, i) in enumerate(rpairs) if i == e.id]
        cap = 3600.0 / e.load_time_s if e.available else 0.0
        if ix:
            cons.append(cp.sum(x[ix]) <= cap)
        cons.append(_balance(x, ix, y, iy))
    for d in dumps:
        ix = [k for k, (_, j) in enumerate(pairs) if j == d.id]
        iy = [k for k, (j, _) in enumerate(rpairs) if j == d.id]
        if ix:
            cons.append(cp.sum(x[ix]) <= 3600.0 * d.capacity / d.dump_time_s)
        cons.append(_balance(x, ix, y, iy))
    busy = np.array([load[i].load_time_s + haul_s[(i, j)] + dump[j].dump_time_s for i, j in pairs])
    empty = np.array([return_s[p] for p in rpairs])
    truck_s = busy @ x + empty @ y
    cons.append(truck_s <= 3600.0 * max(trucks, 0))
    prob = cp.Problem(cp.Maximize(cp.sum(x) - truck_hour_cost * truck_s / 3600.0), cons)
    try:
        with _quiet_stdout():
            prob.solve(solver=cp.HIGHS)
    except cp.error.SolverError as exc:
        raise PlanningError(f"the dispatch LP failed in HiGHS: {exc}") from None
    if prob.status not in ("optimal", "optimal_inaccurate") or x.value is None:
        raise PlanningError(f"the dispatch LP ended {prob.status}")
    xs = np.maximum(np.asarray(x.value, dtype=float), 0.0)
    ys = np.maximum(np.asarray(y.value, dtype=float), 0.0)
    used = float(busy @ xs + empty @ ys) / 3600.0
    return HaulRates(
        {p: float(v) for p, v in zip(pairs, xs, strict=True)},
        {p: float(v) for p, v in zip(rpairs, ys, strict=True)},
        used,
        prob.status,
    )


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """HiGHS prints its banner from C to file descriptor 1; keep stdout for ``--json``."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # a captured stream without a descriptor
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)


def _balance(x: object, ix: list[int], y: object, iy: list[int]) -> object:
    import cvxpy as cp

    lhs = cp.sum(x[ix]) if ix else 0.0  # type: ignore[index]
    rhs = cp.sum(y[iy]) if iy else 0.0  # type: ignore[index]
    return lhs == rhs if ix or iy else cp.Constant(0) == 0
