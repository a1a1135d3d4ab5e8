"""Target haul rates for the rate-guided dispatch policies: a flow LP and a queue-aware one.

``solve_haul_rates`` is the flow LP (cvxpy with HiGHS) over loader capacity, dump capacity and
the fleet's truck-hours; it plans the loaders at their full mean capacity and ignores queueing,
so it over-assigns the best loaders. ``queue_rates`` allocates the trucks to the loaders with
the exact finite-source queue (M/M/1//N, one queue per loader): each loader's throughput with
``n`` trucks is ``(1 - P0(n)) / T`` and rises ever more slowly with ``n`` (concave), so the
greedy marginal allocation is optimal for that model (Fox 1966, separable concave resource
allocation); a utilisation cap (openmines' ``LPDispatcher``: 0.7) keeps headroom for the queue
until every loader is at the cap. Both return a ``Rates``: trucks per hour per loader and per
(loader, dump) pair, which the coordinator hands to the policy in its ``DispatchState``.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from base.errors import PlanningError

# -- the flow LP ---------------------------------------------------------------------------------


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


# -- the solvers a policy names -----------------------------------------------------------------


@dataclass(frozen=True)
class RateProblem:
    """What the coordinator knows when it (re-)solves: loaders, dumps, legs, working trucks."""

    loaders: tuple[LoaderCapacity, ...]
    dumps: tuple[DumpCapacity, ...]
    haul_s: Mapping[tuple[str, str], float]  # (loader, dump): loaded drive stand -> dump
    return_s: Mapping[tuple[str, str], float]  # (dump, loader): empty drive dump -> staging
    trucks: int


@dataclass(frozen=True)
class Rates:
    """Target trucks per hour per loader and per (loader, dump), and a line for the events."""

    loader_per_h: Mapping[str, float]
    dump_per_h: Mapping[str, Mapping[str, float]]
    detail: str


RateSolver = Callable[[RateProblem], Rates]


def flow_rates(problem: RateProblem) -> Rates:
    """The flow LP's rates (``solve_haul_rates``): loaders planned at full mean capacity."""
    r = solve_haul_rates(
        problem.loaders, problem.dumps, problem.haul_s, problem.return_s, problem.trucks
    )
    per = {c.id: r.loader_per_h(c.id) for c in problem.loaders}
    detail = ", ".join(f"{k} {v:.1f}/h" for k, v in per.items())
    return Rates(
        per,
        {c.id: r.dump_per_h(c.id) for c in problem.loaders},
        f"{detail}; {r.trucks_used:.1f} trucks busy",
    )


def finite_source_p0(n: int, r: float) -> float:
    """P0 of the M/M/1//N queue: 1 / sum_{k=0..n} n!/(n-k)! r^k, ``r`` = service / think time."""
    total, term = 1.0, 1.0
    for k in range(1, n + 1):
        term *= (n - k + 1) * r
        total += term
        if not math.isfinite(total):
            return 0.0
    return 1.0 / total


def finite_source_throughput_per_h(n: int, service_s: float, think_s: float) -> float:
    """Trucks per hour one loader serves with ``n`` trucks cycling (M/M/1//N)."""
    if n <= 0 or not math.isfinite(service_s) or service_s <= 0.0:
        return 0.0
    r = service_s / max(think_s, 1e-9)
    return 3600.0 * (1.0 - finite_source_p0(n, r)) / service_s


def queue_rates(problem: RateProblem, *, utilisation_cap: float = 0.85) -> Rates:
    """Allocate the working trucks to the loaders one at a time, each to where it adds the most
    throughput under the finite-source queue; a loader whose utilisation would pass
    ``utilisation_cap`` takes more only once every loader is there. Think time of a loader:
    haul to its nearest dump (by cycle), dump, and the drive back."""
    dump = {d.id: d for d in problem.dumps}
    think: dict[str, float] = {}
    for c in problem.loaders:
        legs = [
            (problem.haul_s[(c.id, j)] + dump[j].dump_time_s + problem.return_s[(j, c.id)], j)
            for j in c.dumps
            if (c.id, j) in problem.haul_s and (j, c.id) in problem.return_s and j in dump
        ]
        if c.available and legs:
            think[c.id] = min(legs)[0]
    service = {c.id: c.load_time_s for c in problem.loaders}
    n = dict.fromkeys(think, 0)

    def gain(i: str) -> float:
        cur = finite_source_throughput_per_h(n[i], service[i], think[i])
        return finite_source_throughput_per_h(n[i] + 1, service[i], think[i]) - cur

    def util(i: str, k: int) -> float:
        return 1.0 - finite_source_p0(k, service[i] / think[i]) if k else 0.0

    for _ in range(max(problem.trucks, 0)):
        if not n:
            break
        room = [i for i in sorted(n) if util(i, n[i] + 1) <= utilisation_cap]
        pick = max(room or sorted(n), key=lambda i: (round(gain(i), 12), -service[i]))
        n[pick] += 1
    per = {
        c.id: finite_source_throughput_per_h(n.get(c.id, 0), service[c.id], think.get(c.id, 1.0))
        for c in problem.loaders
    }
    # no dump targets: a loaded truck goes to the dump where it finishes first
    dumps: dict[str, dict[str, float]] = {c.id: {} for c in problem.loaders}
    detail = ", ".join(
        f"{i} {per[i]:.1f}/h ({n.get(i, 0)} trucks, u {util(i, n[i]) if i in n else 0.0:.2f})"
        for i in per
    )
    return Rates(per, dumps, detail)
