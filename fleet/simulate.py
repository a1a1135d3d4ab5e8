"""Run a site's shift in either fidelity: build the loaders and the travel model, drive the
coordinator, check the invariants, compute the KPIs and write the report.

The parts (``run_shift``, ``schedule_loaders``, ``make_travel``, ``RunResult``) live in
``fleet.shift``, which the full fidelity (``fleet.full``) builds on too; this module chooses
the fidelity and is re-exported for callers of either.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from base.errors import DigsiteError
from fleet.full_report import simulate_full
from fleet.invariants import check_schedule
from fleet.kpis import compute_kpis
from fleet.report import write_report
from fleet.shift import (
    RunResult,
    make_travel,
    planned_figures,
    run_shift,
    schedule_loaders,
)
from fleet.site import Site

__all__ = [
    "MODES",
    "RunResult",
    "make_travel",
    "planned_figures",
    "run_shift",
    "schedule_loaders",
    "simulate",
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
