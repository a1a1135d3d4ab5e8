"""Key figures of a fleet run, computed from its schedule alone (definitions in docs/fleet.md).

Production counts what was dumped within the shift. Per truck-loading excavator, the shift
(minus breakdowns) splits into *loading* (a truck spotted under the bucket), *exchange* (the
stand empty while the next truck drives on and spots) and *hang* (idle, no truck coming onto
the stand). The match factor is Burt & Caccetta's for homogeneous fleets:
MF = (trucks x loader time per truck) / (loaders x truck cycle time), with loader time per truck
= exchange + loading, and the truck cycle without waiting at either queue.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import Any

import numpy as np

from fleet.schedule import CycleRecord, CycleStatus, Schedule
from fleet.site_model import Site


def compute_kpis(
    schedule: Schedule, site: Site, *, planned: dict[str, float] | None = None
) -> dict[str, Any]:
    hours = schedule.shift_s / 3600.0
    done = [c for c in schedule.cycles if c.status is CycleStatus.COMPLETE]
    delivered_bank = sum(c.payload_bank_m3 for c in done)
    waits = [
        c.spot_start_s - c.queue_arrival_s
        for c in schedule.cycles
        if c.spot_start_s is not None and c.queue_arrival_s is not None
    ]
    dump_waits = [
        c.dump_start_s - c.haul_end_s
        for c in schedule.cycles
        if c.dump_start_s is not None and c.haul_end_s is not None
    ]
    loaders = loader_times(schedule)
    out: dict[str, Any] = {
        "site": schedule.site,
        "mode": schedule.mode,
        "policy": schedule.policy,
        "seed": schedule.seed,
        "shift_h": _r(hours),
        "trucks": len(schedule.trucks),
        "excavators_loading": list(schedule.loaders),
        "production_t_per_h": _r(schedule.delivered_t / hours),
        "production_m3_per_h": _r(delivered_bank / hours),
        "production_loose_m3_per_h": _r(site.soil.loose_m3(delivered_bank) / hours),
        "production_t_per_truck_h": _r(schedule.delivered_t / hours / len(schedule.trucks)),
        "delivered_t": _r(schedule.delivered_t),
        "delivered_bank_m3": _r(delivered_bank),
        "loaded_t": _r(schedule.loaded_t),
        "in_transit_t": _r(
            sum(c.payload_t for c in schedule.cycles if c.status is CycleStatus.IN_TRANSIT)
        ),
        "truck_cycles": len(done),
        "mean_passes": _mean(c.passes for c in done),
        "mean_payload_t": _mean(c.payload_t for c in done),
        "truck_queue_s_mean": _mean(waits),
        "truck_queue_s_p95": _pct(waits, 95),
        "dump_queue_s_mean": _mean(dump_waits),
        "mean_truck_cycle_s": _mean(truck_cycle_s(c) for c in done),
        "mean_loader_time_s": _mean(loader_time_s(c) for c in done),
        "excavator_utilisation": {k: _r(v["utilisation"]) for k, v in loaders.items()},
        "excavator_hang_s": {k: _r(v["hang_s"]) for k, v in loaders.items()},
        "excavator_exchange_s": {k: _r(v["exchange_s"]) for k, v in loaders.items()},
        "excavator_down_s": {k: _r(v["down_s"]) for k, v in loaders.items()},
        "excavator_finished_at_s": {
            k: _r(v["finished_at_s"])
            for k, v in loaders.items()
            if v["finished_at_s"] < schedule.shift_s
        },
        "excavator_loaded_t": {
            k: _r(sum(p.tonnes for p in schedule.passes if p.excavator == k))
            for k in schedule.loaders
        },
        "match_factor": match_factor(schedule),
    }
    if planned:
        out.update({k: _r(v) for k, v in planned.items()})
    out["events"] = dict(sorted(Counter(e.kind for e in schedule.events).items()))
    out["faults"] = [
        {"t_s": _r(e.t_s), "kind": e.kind, "subject": e.subject, "detail": e.detail}
        for e in schedule.events
        if e.kind in FAULT_KINDS
    ]
    out["task_excavators"] = {
        e.id: {
            "machine": e.machine,
            "task": e.task_file or e.tree_file,
            "note": "works its own task (full fidelity); not simulated in schedule mode",
        }
        for e in site.excavators
        if e.loading is None
    }
    return out


FAULT_KINDS = frozenset(
    {
        "excavator_breakdown",
        "excavator_repair",
        "excavator_done",
        "truck_breakdown",
        "truck_repair",
        "road_block",
        "road_open",
        "jam_start",
        "jam_end",
        "teleport_start",
        "teleport_end",
        "collision",
        "lost",
        "readded",
        "blocked",
    }
)


def truck_cycle_s(c: CycleRecord) -> float:
    """A complete cycle's duration without waiting at the staging point or the dump."""
    assert c.dump_end_s is not None
    total = c.dump_end_s - c.dispatch_s
    if c.spot_start_s is not None and c.queue_arrival_s is not None:
        total -= c.spot_start_s - c.queue_arrival_s
    if c.dump_start_s is not None and c.haul_end_s is not None:
        total -= c.dump_start_s - c.haul_end_s
    return total


def loader_time_s(c: CycleRecord) -> float:
    """Stand time of one truck: exchange (drive on + spot) plus loading."""
    assert c.load_end_s is not None and c.spot_start_s is not None
    return c.load_end_s - c.spot_start_s


def match_factor(schedule: Schedule) -> float | None:
    done = [c for c in schedule.cycles if c.status is CycleStatus.COMPLETE]
    if not done or not schedule.loaders:
        return None
    loader = float(np.mean([loader_time_s(c) for c in done]))
    cycle = float(np.mean([truck_cycle_s(c) for c in done]))
    return _r(len(schedule.trucks) * loader / (len(schedule.loaders) * cycle))


def loader_times(schedule: Schedule) -> dict[str, dict[str, float]]:
    """Loading, exchange, hang and down seconds per truck-loading excavator."""
    end = schedule.shift_s
    out = {}
    for exc in schedule.loaders:
        down = _down(schedule, exc, end)
        loading, exchange = [], []
        for c in schedule.cycles:
            if c.excavator != exc or c.spot_start_s is None:
                continue
            load_from = c.load_start_s if c.load_start_s is not None else None
            stand_end = c.load_end_s if c.load_end_s is not None else end
            exchange.append((c.spot_start_s, load_from if load_from is not None else stand_end))
            if load_from is not None:
                loading.append((load_from, stand_end))
        done_at = next(
            (e.t_s for e in schedule.events if e.kind == "excavator_done" and e.subject == exc), end
        )
        load_s = _union(loading)
        exch_s = _union(exchange)
        down_s = _union([(a, min(b, done_at)) for a, b in down if a < done_at])
        avail = max(done_at - down_s, 0.0)
        out[exc] = {
            "loading_s": load_s,
            "exchange_s": exch_s,
            "down_s": down_s,
            "finished_at_s": done_at,
            "hang_s": max(avail - load_s - exch_s, 0.0),
            "utilisation": load_s / avail if avail > 0 else 0.0,
        }
    return out


def _down(schedule: Schedule, exc: str, end: float) -> list[tuple[float, float]]:
    spans, start = [], None
    for e in schedule.events:
        if e.subject != exc:
            continue
        if e.kind == "excavator_breakdown":
            start = e.t_s
        elif e.kind == "excavator_repair" and start is not None:
            spans.append((start, e.t_s))
            start = None
    if start is not None:
        spans.append((start, end))
    return spans


def _union(spans: list[tuple[float, float]]) -> float:
    total, cur_a, cur_b = 0.0, None, None
    for a, b in sorted(spans):
        if cur_b is None or a > cur_b:
            if cur_b is not None and cur_a is not None:
                total += cur_b - cur_a
            cur_a, cur_b = a, b
        else:
            cur_b = max(cur_b, b)
    if cur_a is not None and cur_b is not None:
        total += cur_b - cur_a
    return total


def _mean(values: Iterable[float]) -> float | None:
    v = list(values)
    return _r(float(np.mean(v))) if v else None


def _pct(values: list[float], q: float) -> float | None:
    return _r(float(np.percentile(values, q))) if values else None


def _r(x: float) -> float:
    """Round for the report (6 significant decimals keep JSON diffs readable and stable)."""
    return round(float(x), 6)
