"""Fleet benchmarks: whole shifts in the schedule fidelity, and SUMO stepping throughput.

``fleet_schedule``: the issue's what-if load, an 8 h shift of four loaders and twenty trucks
(``examples/site_four_loaders.yaml``, distribution travel, LP-guided dispatch, two faults);
goal ``wall_s`` <= 10. ``fleet_schedule_sumo``: the same shift with the trucks driven in SUMO
(1 s steps). ``fleet_sumo``: the default site's hour, six SUMO trucks; vehicles x steps per
second of the coordinator + libsumo loop. Each reports ``rtf`` (simulated s per wall s).
Simulation only: the report files (Gantt PNG) are not part of the timings.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from bench import Ctx, benchmark
from fleet.simulate import run_shift, schedule_loaders, simulate
from fleet.site_file import load_site
from fleet.site_model import HaulModel
from fleet.study import load_study, run_study
from fleet.sumo import SumoTravel

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _site(name: str, haul: str | None = None, hours: float | None = None):  # type: ignore[no-untyped-def]

    site = load_site(EXAMPLES / name)
    return site.with_changes(
        haul=HaulModel(haul) if haul else None, shift_s=None if hours is None else hours * 3600.0
    )


def _shift(site: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    r = simulate(site)
    return time.perf_counter() - t0, r


def _figures(site: Any, repeats: int) -> dict[str, Any]:
    _shift(site)  # warm-up: imports, netconvert cache, cvxpy
    walls, result = [], None
    for _ in range(repeats):
        wall, result = _shift(site)
        walls.append(wall)
    walls.sort()
    median = (
        walls[len(walls) // 2]
        if len(walls) % 2
        else sum(walls[len(walls) // 2 - 1 : len(walls) // 2 + 1]) / 2
    )
    assert result is not None
    k = result.kpis
    return {
        "median_s": median,
        "wall_s": median,
        "min_s": walls[0],
        "rtf": site.shift_s / median,
        "repeats": repeats,
        "shift_h": site.shift_s / 3600.0,
        "trucks": len(site.trucks),
        "loaders": len(site.loaders),
        "truck_cycles": k["truck_cycles"],
        "passes": len(result.schedule.passes),
        "production_t_per_h": k["production_t_per_h"],
        "invariants": k["invariants"],
    }


@benchmark("fleet_schedule")
def fleet_schedule(ctx: Ctx) -> dict[str, Any]:
    site = _site("site_four_loaders.yaml", "distribution", 1.0 if ctx.quick else None)
    out = _figures(site, ctx.repeats(5, 1))
    with tempfile.TemporaryDirectory() as tmp:  # once more, writing every report file
        t0 = time.perf_counter()
        simulate(site, out_dir=Path(tmp))
        out["with_report_s"] = time.perf_counter() - t0
    return {**out, "goal_wall_s": 10.0}


@benchmark("fleet_schedule_sumo")
def fleet_schedule_sumo(ctx: Ctx) -> dict[str, Any]:
    site = _site("site_four_loaders.yaml", "sumo", 1.0 if ctx.quick else None)
    out = _figures(site, ctx.repeats(3, 1))
    steps = site.shift_s / site.sumo.step_length_s
    out["vehicle_steps_per_s"] = steps * len(site.trucks) / out["median_s"]
    return {**out, "goal_wall_s": 10.0}


@benchmark("fleet_sumo")
def fleet_sumo(ctx: Ctx) -> dict[str, Any]:
    """SUMO stepping through the coordinator: the default site, six trucks, one hour."""

    site = _site("site_default.yaml", "sumo", 0.25 if ctx.quick else None)
    walls = []
    steps = 0
    for _ in range(ctx.repeats(5, 1) + 1):
        with tempfile.TemporaryDirectory() as tmp:
            travel = SumoTravel(site, Path(tmp), outputs=False)
            t0 = time.perf_counter()
            run_shift(site, loaders=schedule_loaders(site), travel=travel)
            walls.append(time.perf_counter() - t0)
            steps = travel.steps
    walls = sorted(walls[1:])  # the first run warms the caches
    median = walls[len(walls) // 2]
    return {
        "median_s": median,
        "wall_s": median,
        "rtf": site.shift_s / median,
        "steps": steps,
        "vehicles": len(site.trucks),
        "vehicle_steps_per_s": steps * len(site.trucks) / median,
        "steps_per_s": steps / median,
    }


LONG_RUN = """
import json, resource, sys, time
from dataclasses import replace
from fleet.simulate import simulate
from fleet.site_model import HaulModel
from fleet.site_file import load_site
site = load_site(sys.argv[1])
site = replace(site, excavators=tuple(
    replace(e, loading=replace(e.loading, material_bank_m3=None)) if e.loading else e
    for e in site.excavators))
site = site.with_changes(shift_s=float(sys.argv[2]) * 3600.0, haul=HaulModel.DISTRIBUTION)
t0 = time.perf_counter()
r = simulate(site)
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    / 1024.0, "truck_cycles": r.kpis["truck_cycles"],
    "production_t_per_h": r.kpis["production_t_per_h"]}))
"""


@benchmark("fleet_long")
def fleet_long(ctx: Ctx) -> dict[str, Any]:
    """A 1,000 h schedule run of the default site's loader and six trucks (the pile made
    endless, distribution travel), in a fresh process so its peak memory is its own; a 200 h
    run beside it shows the memory is flat (both stream their records past 168 h)."""
    out: dict[str, Any] = {}
    for hours in (200.0, 100.0 if ctx.quick else 1000.0):
        proc = subprocess.run(
            [sys.executable, "-c", LONG_RUN, str(EXAMPLES / "site_default.yaml"), str(hours)],
            capture_output=True,
            text=True,
            check=True,
        )
        out[f"{hours:g}h"] = json.loads(proc.stdout.strip().splitlines()[-1])
    last = out[f"{100.0 if ctx.quick else 1000.0:g}h"]
    return {"median_s": last["wall_s"], **out}


@benchmark("fleet_study")
def fleet_study(ctx: Ctx) -> dict[str, Any]:
    """The first ``runs`` runs of ``examples/study_four_loaders.yaml`` (8 h each), serially in
    this process and on a LocalCluster of 2 worker processes (cluster start included): wall
    times, their ratio, and the serial time per run to extrapolate to the whole study."""
    study = load_study(EXAMPLES / "study_four_loaders.yaml")
    runs = 10 if ctx.quick else 100
    out: dict[str, Any] = {"runs": runs, "study_runs": len(study.runs)}
    for label, workers in (("serial", 0), ("dask_2_workers", 2)):
        with tempfile.TemporaryDirectory() as tmp:
            part = replace(study, runs=study.runs[:runs], out=str(Path(tmp) / "rows.parquet"))
            r = run_study(part, workers=workers)
            out[f"{label}_s"] = r.wall_s
    out["speedup"] = out["serial_s"] / out["dask_2_workers_s"]
    out["serial_s_per_run"] = out["serial_s"] / runs
    out["extrapolated_serial_s"] = out["serial_s_per_run"] * len(study.runs)
    out["extrapolated_dask_2_workers_s"] = out["dask_2_workers_s"] / runs * len(study.runs)
    return {"median_s": out["dask_2_workers_s"], **out}
