"""A run's figures and pictures: KPIs from the true terrain, terrain before/after, plan overlay,
per-cycle bucket fill."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from base.geometry import FloatArray
from base.plan import Plan
from base.tasks import Task
from executive.kinds import task_kind
from trees.context import RunRecords


def zone_metrics(terrain: Any, plan: Plan, design: FloatArray | None = None) -> dict[str, float]:
    """Soil above the goal height over the task zone, from the (simulated) true terrain;
    ``design`` (heights on the terrain's grid, ``task_design``) replaces the constant goal."""
    zone = np.asarray(plan.task.zone_polygon_map)
    mask = terrain.mask_polygon(zone)
    goal = plan.task.target_height_m if design is None else design[mask]
    excess = np.clip(terrain.heights[mask] - goal, 0.0, None)
    cell = terrain.cell_area_m2
    return {
        "volume_above_goal_m3": float(excess.sum() * cell),
        "max_residual_m": float(excess.max()) if excess.size else 0.0,
        "mean_residual_m": float(excess.mean()) if excess.size else 0.0,
        "zone_cells": int(mask.sum()),
    }


def task_design(terrain: Any, task: Task) -> tuple[FloatArray | None, float]:
    """The task's design surface on the terrain's grid (None: its kind has none, the design is
    the constant target height) and its tolerance (the kind's, else the end condition's
    margin)."""
    spec = task_kind(task.kind)
    tol = spec.tolerance_m(task) if spec.tolerance_m is not None else task.end.margin_m
    if spec.design_height_m is None:
        return None, float(tol)
    xy = terrain.cell_centres()
    design = np.asarray(spec.design_height_m(task, xy[:, 0], xy[:, 1]), dtype=float)
    return design.reshape(terrain.heights.shape), float(tol)


def tolerance_metrics(
    terrain: Any, plan: Plan, design: FloatArray | None, tolerance_m: float
) -> dict[str, float]:
    """How close the true terrain over the task zone is to the design surface: the share of the
    zone's cells within ``tolerance_m`` of it (``within_tolerance``), above and below it, and
    the RMS and largest deviations."""
    mask = terrain.mask_polygon(np.asarray(plan.task.zone_polygon_map))
    goal = plan.task.target_height_m if design is None else design[mask]
    dev = terrain.heights[mask] - goal
    if dev.size == 0:
        return {"within_tolerance": 0.0, "tolerance_m": tolerance_m}
    return {
        "within_tolerance": float((np.abs(dev) <= tolerance_m).mean()),
        "tolerance_m": tolerance_m,
        "above_tolerance": float((dev > tolerance_m).mean()),
        "below_tolerance": float((dev < -tolerance_m).mean()),
        "design_rms_m": float(np.sqrt(np.mean(dev * dev))),
        "design_max_above_m": float(dev.max()),
        "design_max_below_m": float(-dev.min()),
    }


def regions_meeting_end(terrain: Any, plan: Plan) -> tuple[int, int, list[str]]:
    """How many sub-task regions meet their end condition on the true terrain.

    The highest point h is defined as the MRSP senses it (``skills.mrsp.region_state``): no
    cell counts higher than its highest neighbour, so a lone 0.1 m column is not "the highest
    point" of a region. Such columns are reported apart (``isolated_columns``), not hidden.
    """
    from scipy import ndimage

    heights = terrain.heights
    ring = np.ones((3, 3), dtype=bool)
    ring[1, 1] = False
    neighbour_max = ndimage.maximum_filter(heights, footprint=ring, mode="nearest")
    capped = np.minimum(heights, neighbour_max).reshape(-1)
    pts = terrain.cell_centres().reshape(-1, 2)
    ok, failing = 0, []
    for sub in plan.subtasks:
        inside = sub.region.contains(pts)
        if not inside.any():
            ok += 1
            continue
        h, mean = float(capped[inside].max()), float(heights.reshape(-1)[inside].mean())
        if sub.end.holds(h, mean, sub.target_height_m):
            ok += 1
        else:
            failing.append(
                f"{sub.id}: highest {h:.2f} m, average {mean:.2f} m, "
                f"goal {sub.target_height_m:.2f} m"
            )
    return ok, len(plan.subtasks), failing


def isolated_columns(terrain: Any, plan: Plan) -> dict[str, float]:
    """Single cells above goal + margin that stand higher than all their neighbours."""
    from scipy import ndimage

    heights = terrain.heights
    ring = np.ones((3, 3), dtype=bool)
    ring[1, 1] = False
    neighbour_max = ndimage.maximum_filter(heights, footprint=ring, mode="nearest")
    zone = terrain.mask_polygon(np.asarray(plan.task.zone_polygon_map))
    margin = max((s.end.margin_m for s in plan.subtasks), default=0.1)
    lone = zone & (heights > plan.task.target_height_m + margin) & (heights > neighbour_max)
    excess = (heights - np.maximum(neighbour_max, plan.task.target_height_m))[lone]
    return {"count": int(lone.sum()), "volume_m3": float(excess.sum() * terrain.cell_area_m2)}


def plot_fill(records: RunRecords, heaped_m3: float, path: str | Path) -> Path:
    """Bucket fill per dig-dump cycle, with the heaped volume and a +-15% band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fills = np.array([c.fill_ratio for c in records.cycles])
    fig, ax = plt.subplots(figsize=(9, 3.6), dpi=110)
    if len(fills):
        ax.bar(np.arange(1, len(fills) + 1), fills, color="tab:brown", width=0.8)
        ax.axhline(
            fills.mean(),
            color="tab:blue",
            lw=1.2,
            label=f"mean {fills.mean():.2f} over {len(fills)} cycles",
        )
    ax.axhspan(0.85, 1.15, color="tab:green", alpha=0.12, label="within 15% of heaped")
    ax.axhline(1.0, color="tab:green", lw=1.0)
    ax.set_xlabel("dig-dump cycle")
    ax.set_ylabel(f"bucket fill (x {heaped_m3:g} m3 heaped)")
    ax.set_ylim(0, max(1.4, float(fills.max()) * 1.1 if len(fills) else 1.4))
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out


def write_json(path: str | Path, obj: Any) -> Path:
    out = Path(path)
    out.write_text(json.dumps(obj, indent=2, default=_jsonable) + "\n", encoding="utf-8")
    return out


def _jsonable(v: Any) -> Any:
    if isinstance(v, float | np.floating) and not math.isfinite(float(v)):
        return None
    if isinstance(v, np.generic):
        return v.item()
    return str(v)
