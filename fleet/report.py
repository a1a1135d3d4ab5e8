"""Files of a fleet run: schedule, passes and events CSVs, KPIs JSON, Gantt PNG, a short report.

CSV numbers are written with fixed decimals so the same seed gives the same bytes.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fleet.gantt import plot_gantt
from fleet.schedule import CycleRecord, FleetEvent, PassRecord, Schedule
from fleet.sumo import sumo_statistics

if TYPE_CHECKING:
    from fleet.shift import RunResult
    from fleet.site_model import Site


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, Enum):
        return str(value.value)
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def _csv(columns: tuple[str, ...], rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r[c]) for c in columns])
    return buf.getvalue()


def schedule_csv(schedule: Schedule) -> str:
    """One row per truck cycle (columns in ``CycleRecord`` order; times in s)."""
    return _csv(CycleRecord.columns(), [c.row() for c in schedule.cycles])


def passes_csv(schedule: Schedule) -> str:
    cols = PassRecord.columns()
    return _csv(cols, [{k: getattr(p, k) for k in cols} for p in schedule.passes])


def events_csv(schedule: Schedule) -> str:
    cols = FleetEvent.columns()
    return _csv(cols, [{k: getattr(e, k) for k in cols} for e in schedule.events])


def kpis_json(kpis: dict[str, Any]) -> str:
    return json.dumps(kpis, indent=2, sort_keys=False) + "\n"


def write_report(result: RunResult, site: Site, out: Path) -> RunResult:
    """Write every output of a run into ``out``; returns the result with ``files`` filled."""

    out.mkdir(parents=True, exist_ok=True)
    s = result.schedule
    files = {
        "schedule": out / "schedule.csv",
        "passes": out / "passes.csv",
        "events": out / "events.csv",
        "kpis": out / "kpis.json",
        "run": out / "run.json",
        "gantt": out / "gantt.png",
        "report": out / "report.md",
    }
    files["schedule"].write_text(schedule_csv(s), encoding="utf-8")
    files["passes"].write_text(passes_csv(s), encoding="utf-8")
    files["events"].write_text(events_csv(s), encoding="utf-8")
    files["kpis"].write_text(kpis_json(result.kpis), encoding="utf-8")
    plot_gantt(s, files["gantt"])
    if (out / "site.sumocfg").is_file():
        files["sumocfg"] = out / "site.sumocfg"
    run = {
        "wall_s": round(result.wall_s, 4),
        "rtf": round(result.rtf, 2),
        "site_file": site.source_file,
        "violations": list(result.violations),
        "files": {k: v.name for k, v in files.items()},
    }
    if (out / "sumo" / "statistics.xml").is_file():
        run["sumo"] = sumo_statistics(out)
    files["run"].write_text(json.dumps(run, indent=2) + "\n", encoding="utf-8")
    files["report"].write_text(report_md(result, site, files), encoding="utf-8")
    return replace(result, out_dir=out, files=files)


def report_md(result: RunResult, site: Site, files: dict[str, Path]) -> str:
    k = result.kpis
    lines = [
        f"# Fleet run: {site.name}",
        "",
        f"{k['mode']} fidelity, policy `{k['policy']}`, seed {k['seed']}, "
        f"{k['shift_h']:g} h, {k['trucks']} trucks, haul travel `{site.haul.model.value}`; "
        f"{result.wall_s:.2f} s wall ({result.rtf:.0f}x real time); invariants "
        f"{k['invariants']}.",
        "",
        "| figure | value |",
        "| --- | --- |",
    ]
    for key in (
        "production_t_per_h",
        "production_m3_per_h",
        "truck_cycles",
        "mean_passes",
        "mean_payload_t",
        "truck_queue_s_mean",
        "truck_queue_s_p95",
        "dump_queue_s_mean",
        "mean_truck_cycle_s",
        "mean_loader_time_s",
        "match_factor",
        "match_factor_planned",
        "loaded_t",
        "delivered_t",
        "in_transit_t",
    ):
        lines.append(f"| {key} | {_fmt(k.get(key))} |")
    for key in (
        "excavator_utilisation",
        "excavator_hang_s",
        "excavator_exchange_s",
        "excavator_down_s",
    ):
        for exc, v in k[key].items():
            lines.append(f"| {key} [{exc}] | {_fmt(v)} |")
    if k["faults"]:
        lines += ["", "## Faults and road incidents", ""]
        lines += [
            f"- {f['t_s']:.0f} s: {f['kind']} {f['subject']} {f['detail']}".rstrip()
            for f in k["faults"]
        ]
    if k["task_excavators"]:
        lines += ["", "## Excavators on their own tasks", ""]
        lines += [
            f"- {e}: {v['machine']}, {Path(v['task'] or '').name}: {v['note']}"
            for e, v in k["task_excavators"].items()
        ]
    lines += ["", "## Files", ""] + [f"- `{p.name}`" for p in files.values()]
    if "sumocfg" in files:
        lines += ["", f"Open the roads in SUMO's GUI: `sumo-gui -c {files['sumocfg']}`."]
    return "\n".join(lines) + "\n"


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 10 else f"{v:.1f}"
    return str(v)
