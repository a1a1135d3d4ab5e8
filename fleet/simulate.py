"""Run a site's shift in either fidelity: build the loaders and the travel model, drive the
coordinator, check the invariants, compute the KPIs and write the report.

The parts (``run_shift``, ``schedule_loaders``, ``make_travel``, ``RunResult``) live in
``fleet.shift``, which the full fidelity (``fleet.full``) builds on too; this module chooses
the fidelity and is re-exported for callers of either.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

from base.errors import DigsiteError
from fleet.full_report import simulate_full
from fleet.invariants import check_schedule
from fleet.kpis import compute_kpis
from fleet.longrun import RECORD_LIMIT_H, StreamSink, stream_kpis
from fleet.report import write_report
from fleet.shift import (
    RunResult,
    make_travel,
    planned_figures,
    run_shift,
    schedule_loaders,
)
from fleet.site_model import Site

__all__ = [
    "MODES",
    "RunResult",
    "make_travel",
    "planned_figures",
    "run_shift",
    "schedule_loaders",
    "simulate",
    "simulate_streamed",
]

MODES = ("full", "schedule")


def simulate(
    site: Site,
    *,
    mode: str = "schedule",
    out_dir: str | Path | None = None,
    policy: str | None = None,
    full_options: Any = None,
) -> RunResult:
    """Simulate the site's shift in ``mode``; writes the report to ``out_dir`` if given.

    ``full_options`` (a ``fleet.full.FullOptions``) tunes the full fidelity."""
    if mode not in MODES:
        raise DigsiteError(f"unknown fleet mode '{mode}' (valid: {', '.join(MODES)})")
    if mode == "full":  # every excavator's tree on the simulator, trucks in SUMO
        return simulate_full(
            site.with_changes(policy=policy), out_dir=out_dir, options=full_options
        )
    out = Path(out_dir) if out_dir is not None else None
    if site.shift_s > RECORD_LIMIT_H * 3600.0:
        return simulate_streamed(site, out=out, policy=policy, mode=mode)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="digsite-fleet-") as tmp:
        run_dir = out if out is not None else Path(tmp)
        run_dir.mkdir(parents=True, exist_ok=True)
        travel = make_travel(site, run_dir)
        schedule = run_shift(
            site, loaders=schedule_loaders(site), travel=travel, policy=policy, mode=mode
        )
    wall = time.perf_counter() - t0
    violations = tuple(check_schedule(schedule, site))
    kpis = compute_kpis(schedule, site, planned=planned_figures(site))
    kpis["invariants"] = "ok" if not violations else f"{len(violations)} violated"
    result = RunResult(schedule, kpis, violations, wall, out)
    if out is not None:
        result = write_report(result, site, out)
    return result


def simulate_streamed(
    site: Site, *, out: Path | None = None, policy: str | None = None, mode: str = "schedule"
) -> RunResult:
    """A long schedule-fidelity run with flat memory (``fleet.longrun``): the CSVs stream to
    ``out`` as records become final; ``kpis.json`` and ``run.json`` are written at the end."""
    t0 = time.perf_counter()
    sink = StreamSink(tuple(e.id for e in site.loaders), out)
    try:
        with tempfile.TemporaryDirectory(prefix="digsite-fleet-") as tmp:
            run_dir = out if out is not None else Path(tmp)
            run_dir.mkdir(parents=True, exist_ok=True)
            schedule = run_shift(
                site,
                loaders=schedule_loaders(site),
                travel=make_travel(site, run_dir),
                policy=policy,
                mode=mode,
                sink=sink,
            )
        kpis = stream_kpis(sink, schedule, site)
    finally:
        sink.close()
    wall = time.perf_counter() - t0
    kpis.update({k: round(v, 6) for k, v in planned_figures(site).items()})
    kpis["invariants"] = "not checked (records streamed)"
    result = RunResult(schedule, kpis, (), wall, out)
    if out is not None:
        files = {n: out / f"{n}.csv" for n in ("schedule", "passes", "events")}
        files["kpis"] = out / "kpis.json"
        files["kpis"].write_text(json.dumps(kpis, indent=2) + "\n", encoding="utf-8")
        files["run"] = out / "run.json"
        run = {"wall_s": wall, "rtf": site.shift_s / wall if wall > 0 else None, "streamed": True}
        files["run"].write_text(json.dumps(run, indent=2) + "\n", encoding="utf-8")
        result = RunResult(schedule, kpis, (), wall, out, files)
    return result
