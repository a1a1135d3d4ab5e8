"""The report of a fleet study: summary CSV and Markdown (means with 95 % intervals), the
production-against-fleet-size plot with the knee, and a JSON of both."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

from fleet.study import FACTORS, Study, StudyRun, knees, plot_study, summarise


def write_study_report(
    study: Study, result: StudyRun, out: Path
) -> tuple[dict[str, Path], dict[str, Any]]:
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(result.rows)
    files = {
        "csv": out / "summary.csv",
        "md": out / "summary.md",
        "json": out / "summary.json",
        "plot": out / "production.png",
    }
    if summary:
        with files["csv"].open("w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(summary[0]), lineterminator="\n")
            w.writeheader()
            w.writerows(summary)
    else:
        files["csv"].write_text("", encoding="utf-8")
    kn = knees(summary)
    files["md"].write_text(markdown(study, result, summary, kn), encoding="utf-8")
    doc = {
        "study": study.name,
        "site": study.site_file,
        "parquet": study.out,
        "runs": len(result.rows),
        "ran_now": result.ran,
        "wall_s": result.wall_s,
        "knees": kn,
        "summary": [{k: _json(v) for k, v in s.items()} for s in summary],
    }
    files["json"].write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    plot_study(summary, files["plot"], title=study.name)
    return files, doc


def _json(v: Any) -> Any:
    return None if isinstance(v, float) and math.isnan(v) else v


def _ci(m: float, h: float, fmt: str = ".0f") -> str:
    if math.isnan(m):
        return "-"
    return f"{m:{fmt}}" if math.isnan(h) else f"{m:{fmt}} ± {h:{fmt}}"


def markdown(
    study: Study, result: StudyRun, summary: list[dict[str, Any]], kn: dict[str, int | None]
) -> str:
    varied = [k for k in FACTORS if k != "seed" and len({s[k] for s in summary}) > 1]
    cols = [*varied, "runs", "t/h", "t/h per truck", "queue [s]", "utilisation", "material out"]
    lines = [
        f"{study.name}: {len(result.rows)} runs of {study.hours:g} h "
        f"(means with 95 % intervals over the seeds)",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + " --- |" * len(cols),
    ]
    for s in summary:
        out = (
            f"{s['material_out_runs']} runs, from {s['material_out_s_min'] / 60.0:.0f} min"
            if s["material_out_runs"]
            else "-"
        )
        cells = [str(s[k]) for k in varied] + [
            str(s["runs"]),
            _ci(s["production_t_per_h"], s["production_t_per_h_ci95"]),
            _ci(s["production_t_per_truck_h"], s["production_t_per_truck_h_ci95"], ".1f"),
            _ci(s["truck_queue_s_mean"], s["truck_queue_s_mean_ci95"]),
            _ci(s["excavator_utilisation_mean"], s["excavator_utilisation_mean_ci95"], ".3f"),
            out,
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for policy, k in kn.items():
        lines.append(f"knee (Kneedle) for {policy}: {k if k is not None else 'none'} trucks")
    if any(s["material_out_runs"] for s in summary):
        lines.append(
            "the material ran out within the shift in some runs: production there is bounded "
            "by the material, not by the fleet"
        )
    return "\n".join(lines) + "\n"
