"""Array kernels of the soil model: strip cut, repose-cone deposit and repose relaxation.

They work on a heightmap window (a numpy view, changed in place) and return exactly the volume
they moved, so the callers can keep the soil budget to rounding. ``docs/soil-model.md`` states the
contract; ``sim.terrain.Terrain`` and ``sim.truck.SimTruck`` call these on their grids.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def strip_cut(
    window: FloatArray,
    floor_hard: FloatArray | None,
    cx: FloatArray,
    cy: FloatArray,
    p0: tuple[float, float, float],
    p1: tuple[float, float, float],
    lateral: tuple[float, float],
    half_width_m: float,
    capacity_cells: float,
) -> float:
    """Lower the cells of ``window`` the teeth sweep from ``p0`` to ``p1``; return heights removed.

    ``cx`` (nx,) and ``cy`` (ny,) are the window's cell-centre coordinates. A cell is swept when
    its centre lies in the parallelogram ``p0 + t (p1 - p0) + s lateral`` with ``0 <= t <= 1`` and
    ``|s| <= half_width_m``; it is lowered to the teeth height at its ``t`` (never below the hard
    layer ``floor_hard``). ``capacity_cells`` is the room left in the bucket divided by the cell
    area: once it is used up, in the order the teeth meet the cells (``t``), the rest stays.
    """
    x0, y0, z0 = p0
    x1, y1, z1 = p1
    vx, vy = lateral
    dx, dy = x1 - x0, y1 - y0
    denom = dx * vy - dy * vx
    if abs(denom) < 1e-12 or capacity_cells <= 0.0:
        return 0.0
    rx = cx[None, :] - x0
    ry = cy[:, None] - y0
    t = (rx * vy - ry * vx) / denom
    s = (dx * ry - dy * rx) / denom
    floor = z0 + t * (z1 - z0)
    if floor_hard is not None:
        floor = np.maximum(floor, floor_hard)
    swept = (t >= 0.0) & (t <= 1.0) & (np.abs(s) <= half_width_m) & (window > floor)
    if not swept.any():
        return 0.0
    iy, ix = np.nonzero(swept)
    old = window[iy, ix]
    new = floor[iy, ix]
    take = old - new
    if take.sum() > capacity_cells:
        new = _partial(old, new, take, t[iy, ix], capacity_cells)
    window[iy, ix] = new
    return float((old - new).sum())


def _partial(
    old: FloatArray, new: FloatArray, take: FloatArray, t: FloatArray, capacity_cells: float
) -> FloatArray:
    """Fill the bucket in the order the teeth meet cells; the one that fills it is cut partly."""
    order = np.argsort(t, kind="stable")
    cum = np.cumsum(take[order])
    k = int(np.searchsorted(cum, capacity_cells, side="right"))
    out = old.copy()
    full = order[:k]
    out[full] = new[full]
    if k < len(order):
        left = capacity_cells - (float(cum[k - 1]) if k else 0.0)
        j = order[k]
        out[j] = old[j] - max(0.0, min(left, float(take[j])))
    return out


def cone_fill(
    window: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    x: float,
    y: float,
    volume_cells: float,
    tan_repose: float,
) -> tuple[FloatArray, bool]:
    """Heights added by pouring ``volume_cells`` (volume / cell area) at (x, y) into a repose cone.

    The new surface is ``max(h, A - tan_repose * distance)`` with the apex height ``A`` solved
    exactly from the piecewise-linear volume function; the rounding residual goes onto the apex
    cell so the returned additions sum to ``volume_cells``. Returns the additions and whether the
    pile reached the window's border (the caller then retries with a larger window).
    """
    dist = np.hypot(cx[None, :] - x, cy[:, None] - y)
    base = window + tan_repose * dist
    flat = np.sort(base, axis=None)
    csum = np.cumsum(flat)
    # F(A) = sum(max(0, A - b)); at A = flat[k] it is k * flat[k] - csum[k - 1]
    k_idx = np.arange(1, len(flat))
    f_at = k_idx * flat[1:] - csum[:-1]
    n = int(np.searchsorted(f_at, volume_cells, side="right")) + 1
    apex = (volume_cells + float(csum[n - 1])) / n
    added = np.maximum(apex - base, 0.0)
    residual = volume_cells - float(added.sum())
    top = np.unravel_index(int(np.argmax(added)), added.shape)
    added[top] += residual
    touches = bool(
        added[0, :].any() or added[-1, :].any() or added[:, 0].any() or added[:, -1].any()
    )
    return added, touches


def relax_window(
    h: FloatArray,
    lowest: FloatArray | None,
    max_step_m: float,
    *,
    max_iter: int = 200,
    tol_m: float = 1e-4,
    rate: float = 0.2,
) -> int:
    """Let material slide downhill until no neighbour step exceeds ``max_step_m``; volume is kept.

    ``h`` is changed in place. ``lowest`` is how low each cell may go by losing material (the
    hard layer, or the surface under freshly deposited loose soil); ``None`` means no limit.
    Each iteration moves ``rate`` of every excess step between 4-neighbours from the high to the
    low cell, scaled down where a cell would give more than it has above ``lowest``. Fluxes are
    antisymmetric, so what leaves a cell enters its neighbour and the sum is unchanged. Returns
    the iterations used.
    """
    for it in range(max_iter):
        fx = _excess(h[:, 1:] - h[:, :-1], max_step_m)  # + : right cell higher
        fy = _excess(h[1:, :] - h[:-1, :], max_step_m)  # + : upper cell higher
        fx *= rate
        fy *= rate
        if lowest is not None:
            fx, fy = _limit_outflow(h, lowest, fx, fy)
        # stop on what can still move: a step of rock or of old ground may stay steep
        worst = max(float(np.abs(fx).max(initial=0.0)), float(np.abs(fy).max(initial=0.0)))
        if worst <= tol_m * rate:
            return it
        h[:, 1:] -= fx
        h[:, :-1] += fx
        h[1:, :] -= fy
        h[:-1, :] += fy
    return max_iter


def _excess(diff: FloatArray, step: float) -> FloatArray:
    return np.sign(diff) * np.maximum(np.abs(diff) - step, 0.0)


def _limit_outflow(
    h: FloatArray, lowest: FloatArray, fx: FloatArray, fy: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Scale every cell's outgoing fluxes so it never drops below ``lowest``."""
    out = np.zeros_like(h)
    out[:, 1:] += np.maximum(fx, 0.0)  # fx > 0: the right cell gives
    out[:, :-1] += np.maximum(-fx, 0.0)
    out[1:, :] += np.maximum(fy, 0.0)
    out[:-1, :] += np.maximum(-fy, 0.0)
    avail = np.maximum(h - lowest, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(out > avail, avail / out, 1.0)
    fx = np.where(fx > 0.0, fx * scale[:, 1:], fx * scale[:, :-1])
    fy = np.where(fy > 0.0, fy * scale[1:, :], fy * scale[:-1, :])
    return fx, fy


def cone_radius_m(volume_m3: float, tan_repose: float) -> float:
    """Base radius of a repose cone of ``volume_m3`` on flat ground."""
    return (3.0 * max(volume_m3, 0.0) / (math.pi * tan_repose)) ** (1.0 / 3.0)
