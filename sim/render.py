"""PNG pictures of the simulated site: hill-shaded heightmap, scale bar, trucks and machines."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from base.geometry import rectangle

if TYPE_CHECKING:
    from sim.terrain import Terrain
    from sim.world import World


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def render_terrain(
    terrain: Terrain,
    path: str | Path,
    *,
    title: str | None = None,
    polygons: Sequence[ArrayLike] = (),
    vmin: float | None = None,
    vmax: float | None = None,
    world: World | None = None,
    heights: np.ndarray | None = None,
) -> Path:
    """Draw ``terrain`` (or ``heights`` on its grid) to ``path``; overlay polygons and a world's
    trucks (with their bed loads) and excavator footprints. Returns the path."""
    plt = _pyplot()
    from matplotlib.colors import LightSource

    h = terrain.heights if heights is None else heights
    x0, y0, x1, y1 = terrain.bounds
    lo = float(h.min()) if vmin is None else vmin
    hi = float(h.max()) if vmax is None else vmax
    if hi - lo < 1e-6:
        hi = lo + 1e-6
    w, ln = x1 - x0, y1 - y0
    scale = 7.5 / max(w, ln)
    fig, ax = plt.subplots(figsize=(max(4.0, w * scale) + 2.2, max(3.0, ln * scale) + 1.0), dpi=120)
    from matplotlib.colors import LinearSegmentedColormap

    # gist_earth without its black and blue ends: low ground green, piles brown to white
    base = plt.get_cmap("gist_earth")
    cmap = LinearSegmentedColormap.from_list("site", base(np.linspace(0.3, 0.97, 256)))
    ls = LightSource(azdeg=315, altdeg=40)
    rgb = ls.shade(
        h,
        cmap=cmap,
        vert_exag=2.0,
        dx=terrain.resolution_m,
        dy=terrain.resolution_m,
        blend_mode="overlay",
        vmin=lo,
        vmax=hi,
    )
    ax.imshow(rgb, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(lo, hi))
    fig.colorbar(sm, ax=ax, fraction=0.04, pad=0.02, label="height (m)")
    for poly in polygons:
        p = np.asarray(poly, dtype=float)
        if len(p) >= 3:
            closed = np.vstack([p, p[:1]])
            ax.plot(closed[:, 0], closed[:, 1], color="red", lw=1.5)
    if world is not None:
        _draw_world(ax, world, plt)
    _scale_bar(ax, x0, y0, w, ln)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _scale_bar(ax: Any, x0: float, y0: float, w: float, ln: float) -> None:
    target = w / 5.0
    mag = 10 ** math.floor(math.log10(target))
    length = max(m * mag for m in (1, 2, 5) if m * mag <= target)
    bx, by = x0 + 0.05 * w, y0 + 0.05 * ln
    ax.plot([bx, bx + length], [by, by], color="black", lw=4, solid_capstyle="butt")
    ax.plot([bx, bx + length], [by, by], color="white", lw=2, solid_capstyle="butt")
    ax.text(
        bx + length / 2,
        by + 0.02 * ln,
        f"{length:g} m",
        ha="center",
        va="bottom",
        fontsize=8,
        color="black",
        bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1},
    )


def _draw_world(ax: Any, world: World, plt: Any) -> None:
    from matplotlib.patches import Polygon
    from matplotlib.transforms import Affine2D

    load_cmap = plt.get_cmap("YlOrBr")
    for truck in world.trucks.values():
        if not truck.on_site:
            continue
        body = rectangle(
            (truck.pose.x, truck.pose.y),
            truck.pose.heading_rad,
            truck.spec.length_m,
            truck.spec.width_m,
        )
        ax.add_patch(Polygon(body, closed=True, fc="0.6", ec="black", lw=1.0, zorder=3))
        bx0, by0, bx1, by1 = truck.bed_extent_local()
        pose = truck.bed_pose()
        # the load's thickness on the bed floor, drawn in the bed frame turned into the map
        top = max(truck.spec.bed_depth_m, float(truck.load.max()))
        im = ax.imshow(
            truck.load,
            origin="lower",
            extent=(bx0, bx1, by0, by1),
            cmap=load_cmap,
            vmin=0.0,
            vmax=top,
            interpolation="nearest",
            zorder=3,
        )
        im.set_transform(
            Affine2D().rotate(pose.heading_rad).translate(pose.x, pose.y) + ax.transData
        )
        label = f"{truck.id}: {truck.payload_t():.1f} t of {truck.spec.rated_payload_t:g} t" + (
            " (spotted)" if truck.spotted else ""
        )
        ax.annotate(
            label,
            (truck.pose.x, truck.pose.y),
            xytext=(0, -2.2 * truck.spec.width_m),
            textcoords="offset fontsize",
            ha="center",
            va="top",
            fontsize=7,
            zorder=4,
            bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1},
        )
    for m in world.machines.values():
        pose = m.true_pose2d()
        length, width = m.model.footprint_m
        tracks = rectangle((pose.x, pose.y), pose.heading_rad, length, width)
        ax.add_patch(Polygon(tracks, closed=True, fill=False, ec="black", lw=1.5, zorder=4))
        tx, ty, _ = m.teeth_map()
        ax.plot([pose.x, tx], [pose.y, ty], color="orange", lw=2.5, zorder=5)
        ax.plot([tx], [ty], "o", color="orange", ms=4, zorder=5)
        ax.annotate(
            f"{m.id}: {m.bucket_m3:.2f} m3 in bucket",
            (pose.x, pose.y),
            xytext=(0, 1.5),
            textcoords="offset fontsize",
            ha="center",
            fontsize=7,
            zorder=6,
            bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1},
        )


def render_world(
    world: World, path: str | Path, *, title: str | None = None, **kwargs: Any
) -> Path:
    """The terrain with trucks (bed loads) and excavators, to PNG.

    The colour scale spans the initial and the current heights, so pictures of one run taken at
    different times compare directly.
    """
    h, h0 = world.terrain.heights, world.initial_heights
    kwargs.setdefault("vmin", float(min(h.min(), h0.min())))
    kwargs.setdefault("vmax", float(max(h.max(), h0.max())))
    return render_terrain(world.terrain, path, title=title, world=world, **kwargs)
