"""Invariants every fleet schedule must hold; checked after every run and in the tests.

- each truck's events in order, within a cycle and from one cycle to the next;
- payload never above the truck's maximum (nor its heaped bed of loose soil);
- soil loaded = delivered + in transit (every pass lands in exactly one cycle);
- no truck in two places: a truck's cycles never overlap, one truck at a time on each stand,
  never more trucks dumping than a dump takes, passes only into the truck under that bucket;
- no truck lost: every truck of the fleet has an end state and at most one open cycle.
"""

from __future__ import annotations

import itertools
from collections import defaultdict

from base.errors import SimulationError
from fleet.loading import PayloadLimits
from fleet.schedule import CycleRecord, CycleStatus, Schedule
from fleet.site_model import Site

TOL_T = 1e-6
TOL_S = 1e-6
ORDER = (
    "dispatch_s",
    "queue_arrival_s",
    "spot_start_s",
    "load_start_s",
    "load_end_s",
    "haul_end_s",
    "dump_start_s",
    "dump_end_s",
    "return_end_s",
)


def check_schedule(schedule: Schedule, site: Site) -> list[str]:
    """Every violated invariant, as one sentence each (empty: the schedule is sound)."""
    problems: list[str] = []
    by_truck: dict[str, list[CycleRecord]] = defaultdict(list)
    for c in schedule.cycles:
        by_truck[c.truck].append(c)
        problems += _order(c)
        problems += _payload(c, site)
    for truck, rows in by_truck.items():
        problems += _sequence(truck, sorted(rows, key=lambda r: r.cycle))
    problems += _soil(schedule)
    problems += _stands(schedule)
    problems += _dumps(schedule, site)
    problems += _passes(schedule)
    problems += _lost(schedule, by_truck)
    return problems


def assert_schedule(schedule: Schedule, site: Site) -> None:
    problems = check_schedule(schedule, site)
    if problems:
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise SimulationError(
            "the fleet schedule breaks its invariants: " + "; ".join(problems[:5]) + more
        )


def _order(c: CycleRecord) -> list[str]:
    out = []
    times = [(k, getattr(c, k)) for k in ORDER]
    present = [(k, t) for k, t in times if t is not None]
    for (ka, ta), (kb, tb) in itertools.pairwise(present):
        if tb < ta - TOL_S:
            out.append(f"{c.truck} cycle {c.cycle}: {kb} {tb:.3f} is before {ka} {ta:.3f}")
    if c.status is CycleStatus.COMPLETE:
        missing = [k for k, t in times[:-1] if t is None]
        if missing:
            out.append(f"{c.truck} cycle {c.cycle} is complete but has no {missing[0]}")
    if c.haul_start_s != c.load_end_s:
        out.append(f"{c.truck} cycle {c.cycle}: the haul does not start at the release")
    if c.return_start_s != c.dump_end_s:
        out.append(f"{c.truck} cycle {c.cycle}: the return does not start at the dump's end")
    return out


def _payload(c: CycleRecord, site: Site) -> list[str]:
    truck = next((t for t in site.trucks if t.id == c.truck), None)
    if truck is None:
        return [f"{c.truck} is not a truck of the site"]
    limits = PayloadLimits.for_truck(truck.type, site.soil, site.dispatch.payload_band)
    out = []
    if c.payload_t > truck.type.max_payload_t + TOL_T:
        out.append(
            f"{c.truck} cycle {c.cycle}: payload {c.payload_t:.3f} t is above the "
            f"maximum {truck.type.max_payload_t:g} t"
        )
    if c.payload_t > limits.cap_t + TOL_T:
        out.append(
            f"{c.truck} cycle {c.cycle}: {c.payload_t:.3f} t of soil does not fit the "
            f"heaped bed (at most {limits.cap_t:.3f} t)"
        )
    partial = "partial" in c.notes
    if c.status is CycleStatus.COMPLETE and not partial and not limits.in_band(c.payload_t):
        out.append(
            f"{c.truck} cycle {c.cycle}: released at {c.payload_t:.3f} t, below the "
            f"band's {limits.lo_t:.3f} t"
        )
    return out


def _sequence(truck: str, rows: list[CycleRecord]) -> list[str]:
    out = []
    for k, (a, b) in enumerate(itertools.pairwise(rows), start=1):
        if b.cycle != a.cycle + 1:
            out.append(f"{truck}: cycle {b.cycle} follows cycle {a.cycle}")
        if a.status is not CycleStatus.COMPLETE:
            out.append(f"{truck}: cycle {a.cycle} is open but cycle {b.cycle} began")
        elif a.dump_end_s is not None and abs(b.dispatch_s - a.dump_end_s) > TOL_S:
            out.append(
                f"{truck}: cycle {b.cycle} starts at {b.dispatch_s:.3f}, not when cycle "
                f"{a.cycle} dumped ({a.dump_end_s:.3f})"
            )
        if (
            a.return_end_s is not None
            and b.queue_arrival_s is not None
            and abs(a.return_end_s - b.queue_arrival_s) > TOL_S
        ):
            out.append(
                f"{truck}: cycle {a.cycle}'s return ends at {a.return_end_s:.3f} but "
                f"cycle {b.cycle} queues at {b.queue_arrival_s:.3f}"
            )
        del k
    if rows and rows[0].cycle != 1:
        out.append(f"{truck}: its first cycle is number {rows[0].cycle}")
    return out


def _soil(schedule: Schedule) -> list[str]:
    passes = sum(p.tonnes for p in schedule.passes)
    delivered = sum(c.payload_t for c in schedule.cycles if c.status is CycleStatus.COMPLETE)
    transit = sum(c.payload_t for c in schedule.cycles if c.status is not CycleStatus.COMPLETE)
    out = []
    tol = TOL_T * max(1.0, passes)
    if abs(passes - (delivered + transit)) > tol:
        out.append(
            f"soil loaded {passes:.3f} t != delivered {delivered:.3f} t + in transit "
            f"{transit:.3f} t"
        )
    if abs(passes - schedule.loaded_t) > tol or abs(delivered - schedule.delivered_t) > tol:
        out.append("the schedule's soil totals disagree with its cycles")
    return out


def _stands(schedule: Schedule) -> list[str]:
    out = []
    spans: dict[str, list[tuple[float, float, str]]] = defaultdict(list)
    for c in schedule.cycles:
        if c.excavator is not None and c.spot_start_s is not None:
            end = c.load_end_s if c.load_end_s is not None else schedule.shift_s
            spans[c.excavator].append((c.spot_start_s, end, c.truck))
    for exc, items in spans.items():
        items.sort()
        for (_a0, a1, ta), (b0, _b1, tb) in itertools.pairwise(items):
            if b0 < a1 - TOL_S:
                out.append(f"{ta} and {tb} on {exc}'s stand at once ({b0:.3f} < {a1:.3f})")
    return out


def _dumps(schedule: Schedule, site: Site) -> list[str]:
    out = []
    points: dict[str, list[tuple[float, int]]] = defaultdict(list)
    for c in schedule.cycles:
        if c.dump is not None and c.dump_start_s is not None:
            end = c.dump_end_s if c.dump_end_s is not None else schedule.shift_s
            points[c.dump] += [(c.dump_start_s, 1), (end, -1)]
    for dump, pts in points.items():
        cap = site.dump(dump).capacity
        level = 0
        for t, d in sorted(pts, key=lambda p: (p[0], p[1])):  # ends before starts at one time
            level += d
            if level > cap:
                out.append(f"{level} trucks dumping at {dump} at {t:.3f} s (it takes {cap})")
                break
    return out


def _passes(schedule: Schedule) -> list[str]:
    rows = {(c.truck, c.cycle): c for c in schedule.cycles}
    out = []
    totals: dict[tuple[str, int], float] = defaultdict(float)
    for p in schedule.passes:
        c = rows.get((p.truck, p.cycle))
        if c is None:
            out.append(f"a pass into {p.truck} cycle {p.cycle}, which is not in the schedule")
            continue
        totals[(p.truck, p.cycle)] += p.tonnes
        end = c.load_end_s if c.load_end_s is not None else schedule.shift_s
        if (
            c.excavator != p.excavator
            or c.load_start_s is None
            or not c.load_start_s - TOL_S <= p.t_s <= end + TOL_S
        ):
            out.append(
                f"{p.excavator}'s pass at {p.t_s:.3f} s into {p.truck}, which was not "
                "under its bucket"
            )
    for key, c in rows.items():
        if abs(totals.get(key, 0.0) - c.payload_t) > TOL_T * max(1.0, c.payload_t):
            out.append(
                f"{c.truck} cycle {c.cycle}: passes sum to {totals.get(key, 0.0):.3f} t, "
                f"payload says {c.payload_t:.3f} t"
            )
    return out


def _lost(schedule: Schedule, by_truck: dict[str, list[CycleRecord]]) -> list[str]:
    out = []
    finals = {f.truck for f in schedule.finals}
    for truck in schedule.trucks:
        if truck not in finals:
            out.append(f"truck {truck} has no end state: lost")
        open_rows = [c for c in by_truck.get(truck, []) if c.status is not CycleStatus.COMPLETE]
        if len(open_rows) > 1:
            out.append(f"truck {truck} has {len(open_rows)} open cycles")
    extra = finals - set(schedule.trucks)
    if extra:
        out.append(f"end states for trucks not in the fleet: {sorted(extra)}")
    return out
