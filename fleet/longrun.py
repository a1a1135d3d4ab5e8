"""Long schedule-fidelity runs with flat memory: records stream out instead of piling up.

Past ``RECORD_LIMIT_H`` the coordinator gets a ``StreamSink``: each complete cycle (once its
truck is loaded again, so its return is final), pass and event is folded into running sums and,
with an output directory, appended to ``schedule.csv``, ``passes.csv`` and ``events.csv`` as it
comes. Memory then depends on the fleet, not on the run's length. The KPIs are the same
definitions as ``fleet.kpis`` (docs/fleet.md) computed from the sums; the truck-queue p95 comes
from a histogram of 1 s bins by nearest rank (numpy's interpolated percentile of the in-memory
schedule differs by a few seconds on a sparse tail). No Gantt chart: a 1,000 h one says nothing.
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path
from typing import IO, Any

import numpy as np

from fleet.kpis import FAULT_KINDS, loader_time_s, truck_cycle_s
from fleet.report import _cell
from fleet.schedule import CycleRecord, CycleStatus, FleetEvent, PassRecord, Schedule
from fleet.site_model import Site

RECORD_LIMIT_H = 168.0  # longer runs stream their records
CYCLE_COLUMNS = CycleRecord.columns()
PASS_COLUMNS = PassRecord.columns()
EVENT_COLUMNS = FleetEvent.columns()
QUEUE_BINS_S = 7200  # 1 s bins; longer waits fall in the last


class StreamSink:
    """Running sums of a run's records, and the CSV files if ``out`` is given."""

    def __init__(self, loaders: tuple[str, ...], out: Path | None = None) -> None:
        self.loaders = loaders
        self.cycles = 0
        self.passes_sum = 0
        self.payload_t = 0.0
        self.bank_m3 = 0.0
        self.cycle_s = 0.0
        self.loader_s = 0.0
        self.queue = np.zeros(QUEUE_BINS_S + 1, dtype=np.int64)
        self.queue_sum_s = 0.0
        self.queue_n = 0
        self.dump_wait_s = 0.0
        self.dump_n = 0
        self.loading_s = dict.fromkeys(loaders, 0.0)
        self.exchange_s = dict.fromkeys(loaders, 0.0)
        self.loaded_t = dict.fromkeys(loaders, 0.0)
        self.down_s = dict.fromkeys(loaders, 0.0)
        self._down_from: dict[str, float] = {}
        self.done_at: dict[str, float] = {}
        self.kinds: Counter[str] = Counter()
        self.faults: list[FleetEvent] = []
        self._files: list[IO[str]] = []
        self._w: dict[str, Any] = {}
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            for name, cols in (
                ("schedule", CycleRecord.columns()),
                ("passes", PassRecord.columns()),
                ("events", FleetEvent.columns()),
            ):
                fh = (out / f"{name}.csv").open("w", newline="", encoding="utf-8")
                self._files.append(fh)
                self._w[name] = csv.writer(fh, lineterminator="\n")
                self._w[name].writerow(cols)

    def cycle(self, c: CycleRecord) -> None:
        self._row("schedule", c, CYCLE_COLUMNS)
        self._stand(c)
        self.cycles += 1
        self.passes_sum += c.passes
        self.payload_t += c.payload_t
        self.bank_m3 += c.payload_bank_m3
        self.cycle_s += truck_cycle_s(c)
        self.loader_s += loader_time_s(c)
        self._dump_wait(c)

    def _dump_wait(self, c: CycleRecord) -> None:
        if c.dump_start_s is not None and c.haul_end_s is not None:
            self.dump_wait_s += c.dump_start_s - c.haul_end_s
            self.dump_n += 1

    def _stand(self, c: CycleRecord, end_s: float | None = None) -> None:
        if c.excavator is None or c.spot_start_s is None:
            return
        if c.queue_arrival_s is not None:
            wait = c.spot_start_s - c.queue_arrival_s
            self.queue[min(int(wait), QUEUE_BINS_S)] += 1
            self.queue_sum_s += wait
            self.queue_n += 1
        stand_end = c.load_end_s if c.load_end_s is not None else end_s
        if stand_end is None:
            return
        load_from = c.load_start_s if c.load_start_s is not None else stand_end
        self.exchange_s[c.excavator] += load_from - c.spot_start_s
        self.loading_s[c.excavator] += stand_end - load_from

    def pass_(self, p: PassRecord) -> None:
        self._row("passes", p, PASS_COLUMNS)
        self.loaded_t[p.excavator] = self.loaded_t.get(p.excavator, 0.0) + p.tonnes

    def event(self, e: FleetEvent) -> None:
        self._row("events", e, EVENT_COLUMNS)
        self.kinds[e.kind] += 1
        if e.kind in FAULT_KINDS:
            self.faults.append(e)
        if e.subject in self.down_s:
            if e.kind == "excavator_breakdown":
                self._down_from[e.subject] = e.t_s
            elif e.kind == "excavator_repair" and e.subject in self._down_from:
                self.down_s[e.subject] += e.t_s - self._down_from.pop(e.subject)
            elif e.kind == "excavator_done":
                self.done_at[e.subject] = e.t_s

    def _row(self, name: str, rec: Any, cols: tuple[str, ...]) -> None:
        if not self._w:
            return
        w = self._w.get(name)
        if w is not None:
            w.writerow([_cell(getattr(rec, c)) for c in cols])

    def close(self) -> None:
        for fh in self._files:
            fh.close()
        self._files = []

    def queue_p95_s(self) -> float | None:
        if not self.queue_n:
            return None
        k = int(np.searchsorted(np.cumsum(self.queue), 0.95 * self.queue_n))
        return float(k)


def stream_kpis(sink: StreamSink, schedule: Schedule, site: Site) -> dict[str, Any]:
    """The run's figures from the sums plus the few records ``finish`` still holds."""
    end = schedule.shift_s
    for c in schedule.cycles:  # complete ones not streamed yet, and the open ones
        if c.status is CycleStatus.COMPLETE:
            sink.cycle(c)
        else:
            sink._stand(c, end)
            sink._dump_wait(c)
    for exc, t0 in list(sink._down_from.items()):
        sink.down_s[exc] += end - t0
        sink._down_from.pop(exc)
    hours = end / 3600.0
    util, hang = {}, {}
    for exc in sink.loaders:
        avail = max(sink.done_at.get(exc, end) - sink.down_s[exc], 0.0)
        util[exc] = round(sink.loading_s[exc] / avail, 6) if avail > 0 else 0.0
        hang[exc] = round(max(avail - sink.loading_s[exc] - sink.exchange_s[exc], 0.0), 6)
    n = sink.cycles
    mf = None
    if n and sink.loaders and sink.cycle_s > 0:
        mf = round(len(schedule.trucks) * sink.loader_s / (len(sink.loaders) * sink.cycle_s), 6)
    return {
        "site": schedule.site,
        "mode": schedule.mode,
        "policy": schedule.policy,
        "seed": schedule.seed,
        "shift_h": round(hours, 6),
        "trucks": len(schedule.trucks),
        "excavators_loading": list(schedule.loaders),
        "records": "streamed (long run): no Gantt chart",
        "production_t_per_h": round(schedule.delivered_t / hours, 6),
        "production_m3_per_h": round(sink.bank_m3 / hours, 6),
        "production_t_per_truck_h": round(schedule.delivered_t / hours / len(schedule.trucks), 6),
        "delivered_t": round(schedule.delivered_t, 6),
        "loaded_t": round(schedule.loaded_t, 6),
        "truck_cycles": n,
        "mean_passes": round(sink.passes_sum / n, 6) if n else None,
        "mean_payload_t": round(sink.payload_t / n, 6) if n else None,
        "truck_queue_s_mean": round(sink.queue_sum_s / sink.queue_n, 6) if sink.queue_n else None,
        "truck_queue_s_p95": sink.queue_p95_s(),
        "dump_queue_s_mean": round(sink.dump_wait_s / sink.dump_n, 6) if sink.dump_n else None,
        "mean_truck_cycle_s": round(sink.cycle_s / n, 6) if n else None,
        "mean_loader_time_s": round(sink.loader_s / n, 6) if n else None,
        "excavator_utilisation": util,
        "excavator_hang_s": hang,
        "excavator_exchange_s": {k: round(v, 6) for k, v in sink.exchange_s.items()},
        "excavator_down_s": {k: round(v, 6) for k, v in sink.down_s.items()},
        "excavator_finished_at_s": {k: v for k, v in sink.done_at.items() if v < end},
        "excavator_loaded_t": {k: round(v, 6) for k, v in sink.loaded_t.items()},
        "match_factor": mf,
        "events": dict(sorted(sink.kinds.items())),
        "faults": [
            {"t_s": e.t_s, "kind": e.kind, "subject": e.subject, "detail": e.detail}
            for e in sink.faults[:1000]
        ],
        "task_excavators": {},
    }
