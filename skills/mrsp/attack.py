"""Point of attack (paper 4.1.1) and the attack lines beside it that a bucket may take.

The attack point lies ``offset_m`` beyond the region's highest point on the line from the base
origin through it, at the region's average height. When that line holds less than a bucket (it
often runs along the last cut) the dig search tries lines passing beside the highest point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from base.errors import PlanningError
from base.geometry import FloatArray
from base.regions import LocalRegion
from skills.catalogue import MachineModel
from skills.machine_port import BasePose, PointCloud
from skills.mrsp.frames import level_to_map, map_to_level
from skills.mrsp.region import RegionState, region_state

# Sideways offsets (x bucket width) of the attack line tried, in order, while the line through
# the highest point holds less than a bucket (it often runs along the last cut): the highest
# point stays under the bucket for offsets below one half.
LATERAL_SHIFTS = (0.0, 0.25, -0.25, 0.4, -0.4)
# How far the bucket's edge may pass the region's side (a trench wall): the base stands within
# 0.2 m / 3 deg of its route point, so a drag is a little skewed to the trench.
OVERCUT_M = 0.05
# The cut may start this far past the region's remote end (the paper's offset ahead of the
# highest point), but not outside the zone nor beside the region.
ATTACK_BEYOND_M = 0.6


@dataclass(frozen=True)
class AttackPoint:
    """Point of attack (paper 4.1.1): ``offset_m`` beyond the highest point on the line from the
    base origin through it, at the region's average height."""

    x_b: float  # level base frame
    y_b: float
    z_b: float
    x_map: float
    y_map: float
    z_map: float
    swing_rad: float  # bearing of the attack line in the level frame
    radius_m: float  # horizontal distance of the attack point from the swing axis
    highest_radius_m: float  # ... and of the highest point, on the same line
    highest_m: float  # map heights of the highest point and the region average
    average_m: float


def attack_point(
    points_map: ArrayLike | PointCloud,
    region: LocalRegion,
    base: BasePose,
    *,
    offset_m: float = 0.5,
    state: RegionState | None = None,
) -> AttackPoint:
    """The point of attack for the next dig in ``region`` seen from ``base``."""
    st = state or region_state(points_map, region)
    hx, hy = st.highest_xy_map
    local = map_to_level(base, np.array([[hx, hy, st.highest_m]]))[0]
    rho = math.hypot(local[0], local[1])
    if rho < 1e-6:
        raise PlanningError("the region's highest point is on the swing axis; cannot attack it")
    swing = math.atan2(local[1], local[0])
    r = rho + offset_m
    xb, yb, zb = r * math.cos(swing), r * math.sin(swing), st.average_m - base.z
    xm, ym, zm = level_to_map(base, np.array([[xb, yb, zb]]))[0]
    return AttackPoint(
        xb, yb, zb, float(xm), float(ym), float(zm), swing, r, rho, st.highest_m, st.average_m
    )


def shifted(ap: AttackPoint, offset_m: float, base: BasePose) -> AttackPoint:
    """The attack point on the line from the base origin passing ``offset_m`` beside the
    highest point (to its left for a positive offset), the same distance beyond it."""
    if offset_m == 0.0:
        return ap
    rho = ap.highest_radius_m
    if abs(offset_m) >= rho:
        return ap
    swing = ap.swing_rad - math.asin(offset_m / rho)
    along = math.sqrt(rho * rho - offset_m * offset_m)
    r = along + (ap.radius_m - rho)
    xb, yb = r * math.cos(swing), r * math.sin(swing)
    xm, ym, _ = level_to_map(base, np.array([[xb, yb, ap.z_b]]))[0]
    return replace(
        ap,
        x_b=xb,
        y_b=yb,
        x_map=float(xm),
        y_map=float(ym),
        swing_rad=swing,
        radius_m=r,
        highest_radius_m=along,
    )


def inside_radius(ap: AttackPoint, base: BasePose, region: LocalRegion) -> AttackPoint:
    """``ap`` pulled back along its line to the region's far edge if it lies beyond it (the
    paper's offset ahead of the highest point must not start the cut outside the region)."""
    heading = base.yaw_rad + ap.swing_rad
    c, s = math.cos(heading), math.sin(heading)
    back = np.arange(0.0, min(ap.radius_m, 3.0), 0.05)
    xy = np.column_stack([ap.x_map - back * c, ap.y_map - back * s])
    inside = region.contains(xy, tol_m=0.02)
    if inside[0] or not inside.any():
        return ap
    k = int(np.argmax(inside))
    r = ap.radius_m - float(back[k])
    xb, yb = r * math.cos(ap.swing_rad), r * math.sin(ap.swing_rad)
    return replace(ap, x_b=xb, y_b=yb, x_map=float(xy[k, 0]), y_map=float(xy[k, 1]), radius_m=r)


def room_for_attack(region: LocalRegion) -> LocalRegion:
    """``region`` with its remote end moved out by ``ATTACK_BEYOND_M``."""
    return replace(region, r_max_m=region.r_max_m + ATTACK_BEYOND_M)


def bucket_fits(ap: AttackPoint, base: BasePose, model: MachineModel, region: LocalRegion) -> bool:
    """Whether the bucket's edges at ``ap`` and along the drag stay in ``region``."""
    half = model.bucket_width_m / 2.0
    heading = base.yaw_rad + ap.swing_rad
    c, s = math.cos(heading), math.sin(heading)
    back = np.arange(0.0, min(1.5, ap.radius_m - 0.5) + 1e-9, 0.5)
    centre = np.column_stack([ap.x_map - back * c, ap.y_map - back * s])
    inside = region.contains(centre, tol_m=0.05)
    if not inside[0]:
        return False
    centre = centre[inside]  # where the drag is still in the region, it must fit
    normal = np.array([-s, c]) * half
    edges = np.concatenate([centre + normal, centre - normal])
    return bool(region.contains(edges, tol_m=OVERCUT_M).all())


def fitting_offsets(
    ap: AttackPoint, base: BasePose, model: MachineModel, region: LocalRegion
) -> list[float]:
    """Sideways offsets (m) of the attack line to try, in order, whose bucket stays inside the
    region: the bucket's edges at the attack point and a drag's length nearer must lie in it.

    A bucket half outside would cut beyond the region (widening a trench, undercutting its
    wall); in a trench about as wide as the bucket only the centred lines pass. The preferred
    offsets are ``LATERAL_SHIFTS``; when the highest point's own line does not fit, the nearest
    line that does is tried first.
    """
    room = room_for_attack(region)
    fits = _OffsetTest(ap, base, model, room)
    nearest = next((o for o in fits.grid if fits.on_grid(o)), None)
    if nearest is None:
        return []
    preferred = fits.preferred()
    if nearest == 0.0:
        return preferred
    # the line nearest the highest point's that still fits (bisect to 1 cm): in a trench about
    # as wide as the bucket this is the pass that reaches the strip left along one wall
    inner, outer = nearest, 0.0
    while abs(inner - outer) > 0.01:
        mid = 0.5 * (inner + outer)
        inner, outer = (mid, outer) if fits(mid) else (inner, mid)
    return [inner, *preferred]


class _OffsetTest:
    """Whether the bucket fits on the line at a sideways offset, tested lazily, nearest first:
    each test is a few region lookups, and the grid has 41 lines."""

    def __init__(
        self, ap: AttackPoint, base: BasePose, model: MachineModel, room: LocalRegion
    ) -> None:
        self.ap, self.base, self.model, self.room = ap, base, model, room
        self.width_m = model.bucket_width_m
        self.grid = sorted((k * 0.05 * self.width_m for k in range(-20, 21)), key=abs)
        self.known: dict[float, bool] = {}

    def __call__(self, offset_m: float) -> bool:
        line = inside_radius(shifted(self.ap, offset_m, self.base), self.base, self.room)
        return bucket_fits(line, self.base, self.model, self.room)

    def on_grid(self, offset_m: float) -> bool:
        if offset_m not in self.known:
            self.known[offset_m] = self(offset_m)
        return self.known[offset_m]

    def preferred(self) -> list[float]:
        """The ``LATERAL_SHIFTS`` (in metres) whose grid line fits."""
        w = self.width_m
        on_grid = [
            next((g for g in self.grid if abs(s * w - g) < 1e-9), None) for s in LATERAL_SHIFTS
        ]
        return [
            s * w
            for s, g in zip(LATERAL_SHIFTS, on_grid, strict=True)
            if g is not None and self.on_grid(g)
        ]


def near_attack(
    pts: FloatArray, base: BasePose, ap: AttackPoint, s_lo: float, s_hi: float
) -> FloatArray:
    """The points every candidate line's strip can use: within ``s_lo - 1 .. s_hi`` of the swing
    axis and ahead of it, within 60 deg of the attack line (one pass over the cloud)."""
    heading = base.yaw_rad + ap.swing_rad
    c, sn = math.cos(heading), math.sin(heading)
    dx, dy = pts[:, 0] - base.x, pts[:, 1] - base.y
    along = c * dx + sn * dy
    r2 = dx * dx + dy * dy
    lo = max(s_lo - 1.0, 0.0)
    keep = (r2 <= (s_hi + 1.0) ** 2) & (r2 >= lo * lo) & (along >= 0.5 * np.sqrt(r2))
    return pts[keep]
