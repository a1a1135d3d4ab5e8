"""Run a site in the full fidelity and write its report: the schedule mode's files (schedule,
passes, events, KPIs, Gantt, run.json, report.md) plus each excavator's run summary
(``excavators.json``: coverage, cycles, bucket fill, trucks loaded), its bucket-fill plot and
the site's terrain before and after (``terrain_before.png``, ``terrain_after.png``)."""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from executive.report import plot_fill, regions_meeting_end, zone_metrics
from fleet.full import ExcavatorRun, FullOptions, FullRun, task_terrain
from fleet.invariants import check_schedule
from fleet.kpis import compute_kpis
from fleet.report import write_report
from fleet.shift import RunResult, planned_figures
from fleet.site_model import Site
from sim.render import render_world


def simulate_full(
    site: Site,
    *,
    out_dir: str | Path | None = None,
    options: FullOptions | None = None,
    on_tick: Callable[[float], None] | None = None,
) -> Any:
    """The site's shift in the full fidelity; a ``fleet.simulate.RunResult`` whose ``kpis``
    carry ``excavators`` (each one's run summary) and ``soil`` (the world's budget)."""

    out = Path(out_dir) if out_dir is not None else None
    with tempfile.TemporaryDirectory(prefix="digsite-full-") as tmp:
        run_dir = out if out is not None else Path(tmp)
        run_dir.mkdir(parents=True, exist_ok=True)
        full = FullRun(site, run_dir, options, on_tick=on_tick)
        if out is not None:
            _render(full, out / "terrain_before.png", "before")
        schedule = full.run()
    violations = tuple(check_schedule(schedule, full.site))
    kpis = compute_kpis(schedule, full.site, planned=planned_figures(full.site))
    kpis["invariants"] = "ok" if not violations else f"{len(violations)} violated"
    kpis["excavators"] = {r.id: excavator_summary(full, r) for r in full.excavators}
    kpis["soil"] = soil_figures(full, schedule)
    kpis["resolution_m"] = full.options.resolution_m
    result = RunResult(schedule, kpis, violations, full.wall_s, out)
    if out is not None:
        result = write_full_report(result, full, out)
    return result


def excavator_summary(full: FullRun, run: ExcavatorRun) -> dict[str, Any]:
    """One excavator's run, as ``digsite run`` reports it, plus what it loaded."""

    m = run.member
    terrain = task_terrain(full.world.terrain, m)
    metrics = zone_metrics(terrain, m.plan)
    removed = run.target_m3 - metrics["volume_above_goal_m3"]
    ok, n, failing = regions_meeting_end(terrain, m.plan)
    ctx = run.agent.context
    cycles = ctx.records.cycles
    fills = [c.fill_ratio for c in cycles]
    status = run.agent.status.name if run.agent.done else "RUNNING"
    out: dict[str, Any] = {
        "machine": m.model.name,
        "task": m.task.name,
        "kind": m.plan.task.kind,
        "status": status,
        "reason": run.agent.reason,
        "finished_at_s": run.stopped_s,
        "volume_target_m3": round(run.target_m3, 3),
        "volume_removed_m3": round(removed, 3),
        "coverage": round(removed / run.target_m3, 4) if run.target_m3 > 0 else 1.0,
        "max_residual_m": round(metrics["max_residual_m"], 3),
        "cycles": len(cycles),
        "mean_fill_ratio": round(sum(fills) / len(fills), 4) if fills else 0.0,
        "subtasks": n,
        "subtasks_done": len(ctx.done),
        "regions_meeting_end_condition": ok,
        "regions_failing": failing[:5],
        "base_travel_m": round(ctx.records.base_travel_m, 2),
        "loads_trucks": run.loader is not None,
        "notes": ctx.records.notes[:10],
    }
    if run.loader is not None:
        out["trucks_loaded"] = len(run.loader.loads)
        out["buckets_held_back"] = run.loader.held_back
        out["stand"] = "follows the route points" if run.loader.stand.follows else "fixed"
    return out


def soil_figures(full: FullRun, schedule: Any) -> dict[str, float]:
    """The world's soil budget (bank m3) and the cross-check against the schedule: every tonne
    the coordinator counts as loaded was dumped into a simulated bed (hauled or still there)."""
    b = full.world.soil_budget()
    density = full.site.soil.bank_density_t_m3
    in_trucks_t = (b["hauled_m3"] + b["beds_m3"]) * density
    return {
        "initial_m3": round(b["initial_m3"], 4),
        "hauled_m3": round(b["hauled_m3"], 4),
        "beds_m3": round(b["beds_m3"], 4),
        "buckets_m3": round(b["buckets_m3"], 4),
        "spill_m3": round(b["spill_m3"], 4),
        "relative_error": b["relative_error"],
        "trucks_t": round(in_trucks_t, 4),
        "schedule_loaded_t": round(schedule.loaded_t, 4),
        "unaccounted_t": round(in_trucks_t - schedule.loaded_t, 6),
    }


def _render(full: FullRun, path: Path, when: str) -> Path:
    zones = [np.asarray(r.member.plan.task.zone_polygon_map) for r in full.excavators]
    title = f"{full.site.name}: {when}"
    return render_world(full.world, path, title=title, polygons=zones)


def write_full_report(result: Any, full: FullRun, out: Path) -> Any:
    result = write_report(result, full.site, out)
    files = dict(result.files)
    run = json.loads(files["run"].read_text(encoding="utf-8"))
    run["phases_s"] = {k: round(v, 3) for k, v in full.phase_s.items()}
    run["resolution_m"] = full.options.resolution_m
    files["run"].write_text(json.dumps(run, indent=2) + "\n", encoding="utf-8")
    files["terrain_before"] = out / "terrain_before.png"
    files["terrain_after"] = _render(full, out / "terrain_after.png", "after")
    for r in full.excavators:
        files[f"fill_{r.id}"] = plot_fill(
            r.agent.context.records, r.member.model.bucket_heaped_m3, out / f"fill_{r.id}.png"
        )
    files["excavators"] = out / "excavators.json"
    files["excavators"].write_text(
        json.dumps(result.kpis["excavators"], indent=2) + "\n", encoding="utf-8"
    )
    with files["report"].open("a", encoding="utf-8") as fh:
        fh.write(excavators_md(result.kpis, files))
    return replace(result, files=files)


def excavators_md(kpis: dict[str, Any], files: dict[str, Path]) -> str:
    lines = ["", "## Excavators (behaviour trees on the simulator)", ""]
    lines += [
        "| excavator | machine | task | status | coverage | cycles | mean fill | trucks |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for eid, e in kpis["excavators"].items():
        lines.append(
            f"| {eid} | {e['machine']} | {e['task']} | {e['status']} | {e['coverage']:.1%} | "
            f"{e['cycles']} | {e['mean_fill_ratio']:.2f} | {e.get('trucks_loaded', '-')} |"
        )
    for eid, e in kpis["excavators"].items():
        if e["reason"]:
            lines.append(f"\n{eid} stopped at {e['finished_at_s']:.0f} s: {e['reason']}")
    s = kpis["soil"]
    lines += [
        "",
        f"Soil (bank m3): {s['hauled_m3']:.2f} hauled, {s['beds_m3']:.2f} in beds, "
        f"{s['spill_m3']:.2f} spilt; budget error {s['relative_error']:.1e} of "
        f"{s['initial_m3']:.0f}; trucks hold {s['trucks_t']:.2f} t, the schedule counts "
        f"{s['schedule_loaded_t']:.2f} t loaded.",
        "",
        f"Terrain: `{files['terrain_before'].name}`, `{files['terrain_after'].name}`.",
    ]
    return "\n".join(lines) + "\n"
