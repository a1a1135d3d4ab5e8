"""The terrain under a dig's swing plane, binned for volume prediction (paper 4.1.2).

Volume prediction mirrors the simulator's cut model (docs/soil-model.md): every cell whose centre
lies in the bucket-wide strip under the teeth path is lowered to the teeth height, so the volume a
dig removes is the sum over strip cells of max(0, h - z_teeth(s)) x cell area.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from base.errors import PlanningError
from base.geometry import FloatArray
from skills.heightmap import Fill, LocalHeightmap
from skills.machine_port import BasePose

HOLE_FILL: Fill = "repose"
HOLE_RADIUS_M = 1.0  # fill LiDAR holes this far from seen cells; beyond, the soil is unknown
VOLUME_STEP_M = 0.01  # height step of the volume table


@dataclass(frozen=True, eq=False)
class StripTerrain:
    """The terrain under a dig's swing plane: columns along ``s``, each a bucket-wide row of cells.

    ``volume_table[k, m]`` is the soil above height ``z_lo + m * dz`` in column k (m^3), with
    cells weighed by the share of their width inside the bucket strip, so the strip is exactly
    ``bucket_width_m`` wide whatever the grid; ``surface[k]`` is the column's mean height.
    """

    s: FloatArray
    resolution_m: float
    surface: FloatArray
    top: FloatArray  # the highest cell across each column
    volume_table: FloatArray
    z_lo: float
    dz: float

    def volumes(self, z_cut: FloatArray, cover: FloatArray) -> FloatArray:
        """Volume (C,) removed by cuts ``z_cut`` (C, K) covering ``cover`` (C, K) of each column."""
        m = self.volume_table.shape[1] - 1
        x = np.clip((z_cut - self.z_lo) / self.dz, 0.0, float(m))
        i = np.minimum(x.astype(np.int64), m - 1)
        f = x - i
        k = np.arange(len(self.s))[None, :]
        v = self.volume_table[k, i] * (1.0 - f) + self.volume_table[k, i + 1] * f
        return (v * cover).sum(axis=1)


def strip_points(
    points_map: FloatArray,
    base: BasePose,
    swing_rad: float,
    s_lo: float,
    s_hi: float,
    half_width_m: float,
) -> FloatArray:
    """Points near the swing plane, as (s, t, level z): one cheap pass over the whole cloud."""
    heading = base.yaw_rad + swing_rad
    c, sn = math.cos(heading), math.sin(heading)
    rot = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    origin = np.array([c * base.x + sn * base.y, -sn * base.x + c * base.y, base.z])
    st = points_map @ rot  # one matrix product; shift only the few points kept
    keep = (
        (np.abs(st[:, 1] - origin[1]) <= half_width_m)
        & (st[:, 0] >= s_lo + origin[0])
        & (st[:, 0] <= s_hi + origin[0])
    )
    out = st[keep]
    out -= origin
    return out


def strip_terrain(
    points_st: FloatArray,
    s_lo: float,
    s_hi: float,
    width_m: float,
    resolution_m: float,
    z_floor: float,
) -> StripTerrain:
    """Bin swing-plane points (s, t, z) into the strip of width ``width_m`` about t = 0."""
    half = math.ceil(width_m / 2.0 / resolution_m - 1e-9) * resolution_m
    hm = LocalHeightmap.from_points(
        points_st,
        (s_lo, -half, s_hi, half),
        resolution_m,
        reduce="mean",
        fill=HOLE_FILL,
        fill_radius_m=HOLE_RADIUS_M,
    )
    heights = hm.heights_m.T  # (K columns along s, J across)
    if not np.isfinite(heights).any():
        raise PlanningError("no LiDAR point lies under the attack line; cannot estimate the soil")
    v = hm.v0_m + (np.arange(heights.shape[1]) + 0.5) * resolution_m
    share = _width_share(v, resolution_m, width_m)
    w = share * resolution_m * resolution_m
    known = np.isfinite(heights) & (share[None, :] > 0)
    table, z_lo = _volume_table(heights, w, z_floor)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(known, heights, 0.0).sum(axis=1) / known.sum(axis=1)
    top = np.where(known, heights, -np.inf).max(axis=1)
    s = np.asarray(hm.u0_m + (np.arange(heights.shape[0]) + 0.5) * resolution_m, dtype=float)
    return StripTerrain(s, resolution_m, mean, top, table, z_lo, VOLUME_STEP_M)


def _width_share(v: NDArray[np.floating[Any]], resolution_m: float, width_m: float) -> FloatArray:
    """Share of each cell row (centres ``v`` across the strip) inside the strip."""
    return np.clip(
        (
            np.minimum(v + resolution_m / 2, width_m / 2)
            - np.maximum(v - resolution_m / 2, -width_m / 2)
        )
        / resolution_m,
        0.0,
        1.0,
    )


def _volume_table(heights: FloatArray, w: FloatArray, z_floor: float) -> tuple[FloatArray, float]:
    """Soil (K, M) above each table height in each column, and the lowest table height."""
    h = np.where(np.isfinite(heights), heights, -np.inf)
    dz = VOLUME_STEP_M
    z_lo = z_floor - dz
    z_hi = max(float(np.max(h)), z_lo + dz) + dz
    z = np.arange(z_lo, z_hi + dz, dz)
    table = (np.clip(h[:, :, None] - z[None, None, :], 0.0, None) * w[None, :, None]).sum(axis=1)
    return table, z_lo
