"""Pictures of plans: the top view of the paper's figures 3 to 6."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from base.plan import Plan, RouteKind


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_plan(
    plan: Plan,
    path: str | Path,
    *,
    title: str | None = None,
    shares: Mapping[str, str] | None = None,
) -> Path:
    """Draw zone, sub-task regions, route points (work vs transit) and the base path to a PNG;
    with ``shares`` (sub-task id -> excavator, ``executive.team``) regions take their
    excavator's colour instead of their route point's."""
    plt = _pyplot()
    from matplotlib.patches import Polygon

    zone = np.asarray(plan.task.zone_polygon_map)
    pts = np.concatenate([zone, [[rp.pose.x, rp.pose.y] for rp in plan.route_points]])
    w, h = np.ptp(pts[:, 0]) + 6.0, np.ptp(pts[:, 1]) + 6.0
    w, h = max(w, 0.4 * h), max(h, 0.4 * w)
    scale = 8.0 / max(w, h)
    fig, ax = plt.subplots(figsize=(w * scale + 3.5, h * scale + 1.2), dpi=110)
    ax.add_patch(Polygon(zone, closed=True, fill=False, ec="red", lw=2.0, label="task zone"))
    cmap = plt.get_cmap("viridis")
    work = [rp for rp in plan.route_points if rp.kind is RouteKind.WORK]
    team = sorted(set(shares.values())) if shares else []
    for exc, colour in zip(team, plt.get_cmap("tab10").colors, strict=False):
        ax.add_patch(Polygon(np.zeros((3, 2)), fc=(*colour[:3], 0.35), ec=colour, label=exc))
    for k, rp in enumerate(work):
        colour = cmap(k / max(1, len(work) - 1))
        for sub in rp.subtasks:
            if sub.layer != 1:
                continue
            if shares:
                colour = plt.get_cmap("tab10").colors[team.index(shares[sub.id]) % 10]
            poly = np.asarray(sub.region.polygon_map)
            if len(poly) >= 3:
                ax.add_patch(Polygon(poly, closed=True, fc=(*colour[:3], 0.18), ec=colour, lw=0.8))
    for rp in plan.route_points:
        for seg in rp.move.path:
            pts = np.array([[p.x, p.y] for p in seg.sample(0.2)])
            ax.plot(pts[:, 0], pts[:, 1], color="0.25", lw=1.2, ls="--" if seg.reverse else "-")
    xs = np.array([[rp.pose.x, rp.pose.y, rp.pose.heading_rad] for rp in plan.route_points])
    is_work = np.array([rp.kind is RouteKind.WORK for rp in plan.route_points])
    span = max(np.ptp(zone[:, 0]), np.ptp(zone[:, 1]), 1.0)
    arrow = 0.04 * span
    ax.quiver(
        xs[:, 0],
        xs[:, 1],
        np.cos(xs[:, 2]) * arrow,
        np.sin(xs[:, 2]) * arrow,
        angles="xy",
        scale_units="xy",
        scale=1,
        color="0.3",
        width=0.003,
    )
    ax.scatter(
        xs[is_work, 0],
        xs[is_work, 1],
        s=40,
        c="tab:blue",
        zorder=5,
        label="route point with sub-tasks",
    )
    if (~is_work).any():
        ax.scatter(
            xs[~is_work, 0],
            xs[~is_work, 1],
            s=50,
            c="white",
            ec="tab:red",
            lw=1.5,
            zorder=5,
            label="route point without sub-tasks",
        )
    for rp in plan.route_points:
        ax.annotate(
            str(rp.index),
            (rp.pose.x, rp.pose.y),
            textcoords="offset points",
            xytext=(4, 4),
            fontsize=7,
        )
    ax.plot([], [], color="0.25", label="base path")
    ax.set_aspect("equal")
    ax.autoscale_view()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    span = max(x1 - x0, y1 - y0)
    for put, lo, hi in ((ax.set_xlim, x0, x1), (ax.set_ylim, y0, y1)):
        if hi - lo < 0.4 * span:  # keep long thin plans (trenches) readable
            mid = 0.5 * (lo + hi)
            put(mid - 0.2 * span, mid + 0.2 * span)
    ax.set_xlabel("map x [m]")
    ax.set_ylabel("map y [m]")
    n_sub = len(plan.subtasks)
    ax.set_title(
        title
        or f"{plan.task.name}: {plan.task.kind}, {plan.machine}\n"
        f"{len(plan.route_points)} route points, {n_sub} sub-tasks, "
        f"d = {plan.parameters.get('d_m', math.nan):.2f} m"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
