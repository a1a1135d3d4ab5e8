"""The full fidelity's shift: ``fleet_full``.

The default site (``examples/site_default.yaml``) for one hour of site time: exc1 runs its
trench tree and exc2 its truck-loading tree on one simulated world (100 Hz physics, LiDAR
scans when a skill reads them, the MPC during base moves), six trucks drive in SUMO at the
0.1 s tick, one coordinator. Goal ``wall_s`` <= 120. Reports ``rtf`` (simulated s per wall s)
and where the wall time went (``trees_s``, ``world_s``, ``sumo_s``, the rest of the fleet
layer ``coordinator_s``), from ``FullRun.phase_s``. Simulation only: building the world
(``build_s``) and, once more for a 6 min shift, building plus every report file
(``build_and_report_s``: terrain PNGs, Gantt, CSVs) are timed apart. ``--quick``: 0.1 h once.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import Ctx, benchmark
from fleet.full import FullRun
from fleet.full_report import simulate_full
from fleet.site_file import load_site

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _once(hours: float, tmp: Path) -> dict[str, Any]:
    site = load_site(EXAMPLES / "site_default.yaml").with_changes(shift_s=hours * 3600.0)
    t0 = time.perf_counter()
    run = FullRun(site, tmp)
    built = time.perf_counter()
    schedule = run.run()
    ph = run.phase_s
    return {
        "wall_s": run.wall_s,
        "build_s": built - t0,
        "trees_s": ph["trees"],
        "world_s": ph["world"],
        "sumo_s": ph["sumo"],
        "coordinator_s": ph["fleet"] - ph["sumo"],
        "passes": len(schedule.passes),
        "truck_cycles": sum(1 for c in schedule.cycles if c.status.value == "complete"),
        "status": {
            r.id: (r.agent.status.name if r.agent.done else "RUNNING") for r in run.excavators
        },
        "steps": run.travel.steps if hasattr(run.travel, "steps") else None,
    }


@benchmark("fleet_full")
def fleet_full(ctx: Ctx) -> dict[str, Any]:
    hours = 0.1 if ctx.quick else 1.0
    repeats = ctx.repeats(3, 1)
    runs = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="bench-full-") as tmp:
            runs.append(_once(hours, Path(tmp)))
    walls = [r["wall_s"] for r in runs]
    median = statistics.median(walls)
    mid = sorted(runs, key=lambda r: r["wall_s"])[len(runs) // 2]
    with tempfile.TemporaryDirectory(prefix="bench-full-") as tmp:  # the report files, once
        site = load_site(EXAMPLES / "site_default.yaml").with_changes(shift_s=360.0)
        t0 = time.perf_counter()
        r = simulate_full(site, out_dir=Path(tmp))
        overhead_s = time.perf_counter() - t0 - r.wall_s
    return {
        "median_s": median,
        "wall_s": median,
        "min_s": min(walls),
        "rtf": hours * 3600.0 / median,
        "repeats": repeats,
        "shift_h": hours,
        "excavators": 2,
        "trucks": 6,
        "sumo_steps": mid["steps"],
        "build_s": mid["build_s"],
        "build_and_report_s": overhead_s,
        "trees_s": mid["trees_s"],
        "world_s": mid["world_s"],
        "sumo_s": mid["sumo_s"],
        "coordinator_s": mid["coordinator_s"],
        "passes": mid["passes"],
        "truck_cycles": mid["truck_cycles"],
        "trees": mid["status"],
        "goal_wall_s": 120.0,
    }
