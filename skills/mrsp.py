"""Material-removal sub-task planner (paper section 4.1): region state, attack point, dig
parameters, end conditions, dump targets (4.1.3).

Frames. *Level* base frame: origin at the base (``BasePose`` x, y, z), x along the base heading,
z up along map z; it ignores the base's roll and pitch. Every planned point here (the attack
point, ``DigParams``) is in the level frame so a planned cut is level in the map; the motion
primitives turn level targets into ``base_link`` targets with the measured roll and pitch
(``level_to_base``). The *swing plane* of a dig is the vertical plane through the base origin and
the attack point; in it ``s`` is the horizontal distance from the swing axis and ``z`` the level
height.

Volume prediction mirrors the simulator's cut model (docs/soil-model.md): every cell whose centre
lies in the bucket-wide strip under the teeth path is lowered to the teeth height, so the volume a
dig removes is the sum over strip cells of max(0, h - z_teeth(s)) x cell area. docs/mrsp.md
describes the search.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.errors import PlanningError
from base.geometry import FloatArray
from base.regions import LocalRegion
from base.tasks import DumpMode, DumpSpec, EndCondition
from skills.catalogue import MachineModel
from skills.heightmap import Fill, LocalHeightmap, finite_points
from skills.kinematics import planar_inverse
from skills.machine import BasePose, PointCloud, TruckBed

# Bucket pitch (map frame, pin->teeth above horizontal) while the teeth enter the soil, while
# they drag towards the base, and curled level at the end so nothing leaks (paper 4.1.2).
ATTACK_PITCH_RAD = math.radians(-100.0)
DRAG_PITCH_RAD = math.radians(-120.0)
CURLED_PITCH_RAD = -math.pi
MAX_TILT_RAD = math.radians(30.0)
MAX_CUT_DEPTH_BUCKETS = 0.6  # teeth at most this many bucket lengths below the surface
# ... in a pile (``contain_bucket`` false): a face above the ground is dug through its height,
# as loaders do; at 0.6 a 2 m stockpile gave the Cat 365C L 0.41 of a bucket a pass, at 1.0
# 0.62 (default site's pile, first 900 s). A trench keeps 0.6: deeper cuts there left ridges on
# the floor (paper trench: one region of five missed the regular end condition).
PILE_CUT_DEPTH_BUCKETS = 1.0
# Last resort when no dig keeps to that: material left against a wall the drag runs into (the
# near end wall of a trench dug backwards, where the curl must pass through the wall) is taken
# with a cut this deep, which cuts into the wall too.
DEEP_CUT_BUCKETS = 1.0


# -- frames --------------------------------------------------------------------------------------


def _tilt_matrix(base: BasePose) -> FloatArray:
    """Ry(pitch) Rx(roll): base_link vectors to level-frame vectors (REP-103 roll/pitch/yaw)."""
    cr, sr = math.cos(base.roll_rad), math.sin(base.roll_rad)
    cp, sp = math.cos(base.pitch_rad), math.sin(base.pitch_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return ry @ rx


def map_to_level(base: BasePose, points_map: ArrayLike) -> FloatArray:
    """Map points (N, 3) to the level base frame."""
    p = np.asarray(points_map, dtype=float)
    out = base.pose2d().to_local(p)
    out[..., 2] = p[..., 2] - base.z
    return out


def level_to_map(base: BasePose, points_level: ArrayLike) -> FloatArray:
    p = np.asarray(points_level, dtype=float)
    out = base.pose2d().to_map(p)
    out[..., 2] = p[..., 2] + base.z
    return out


def level_to_base(base: BasePose, points_level: ArrayLike) -> FloatArray:
    """Level-frame points (N, 3) to ``base_link`` using the measured roll and pitch."""
    return np.asarray(points_level, dtype=float) @ _tilt_matrix(base)


def base_to_level(base: BasePose, points_base: ArrayLike) -> FloatArray:
    return np.asarray(points_base, dtype=float) @ _tilt_matrix(base).T


def swing_elevation_rad(base: BasePose, swing_rad: ArrayLike) -> FloatArray:
    """How far the base tilt raises the arm's radial direction at ``swing_rad`` above level.

    A bucket pitch wanted in the level frame is ``pitch_level - elevation`` in base_link.
    """
    sw = np.asarray(swing_rad, dtype=float)
    radial = np.stack([np.cos(sw), np.sin(sw), np.zeros_like(sw)], axis=-1)
    return np.arcsin(np.clip((radial @ _tilt_matrix(base).T)[..., 2], -1.0, 1.0))


# -- region state and attack point ---------------------------------------------------------------


@dataclass(frozen=True)
class RegionState:
    """Heights of the material in a sub-task region (paper 4.1.4's h and a)."""

    highest_m: float
    average_m: float
    n_points: int
    dropped_invalid: int
    highest_xy_map: tuple[float, float] = (math.nan, math.nan)
    coverage: float = math.nan  # share of the region's 0.1 m cells the points saw


def region_points(
    points_map: ArrayLike | PointCloud, region: LocalRegion
) -> tuple[FloatArray, int]:
    """Finite points inside ``region`` and how many non-finite points were dropped.

    Raises ``PlanningError`` for an empty cloud or a region no point falls in.
    """
    pts, dropped = finite_points(points_map)
    if len(pts) == 0:
        extra = f" ({dropped} non-finite points dropped)" if dropped else ""
        raise PlanningError(f"the point cloud is empty{extra}: nothing to plan the region on")
    poly = np.asarray(region.polygon_map, dtype=float)
    if len(poly):
        lo, hi = poly.min(axis=0) - 1e-6, poly.max(axis=0) + 1e-6
        box = (
            (pts[:, 0] >= lo[0])
            & (pts[:, 0] <= hi[0])
            & (pts[:, 1] >= lo[1])
            & (pts[:, 1] <= hi[1])
        )
        pts = pts[box]
    inside = pts[region.contains(pts)] if len(pts) else pts
    if len(inside) == 0:
        raise PlanningError(
            f"no LiDAR point falls in the sub-task region (centre "
            f"{region.centroid_map[0]:.1f}, {region.centroid_map[1]:.1f}); "
            f"the region is occluded or outside the scan"
        )
    return inside, dropped


def region_state(
    points_map: ArrayLike | PointCloud, region: LocalRegion, *, resolution_m: float = 0.1
) -> RegionState:
    """Highest and area-average height of the material in ``region`` (paper 4.1.4's h and a).

    ``h`` is the highest point (per-cell maxima), except that no cell may stand above its
    highest neighbour: a lone spike (dust, a bird) is not a heap, while a ridge one cell wide
    (what a bucket strip leaves at its edge) still counts. ``a`` is the mean over observed cells
    of their mean height: each cell weighs its area, not its point count, which LiDAR makes
    uneven.
    """
    inside, dropped = region_points(points_map, region)
    hm = LocalHeightmap.from_points(inside, region, resolution_m, reduce="max", fill="none")
    mean = LocalHeightmap.from_points(inside, region, resolution_m, reduce="mean", fill="none")
    seen = hm.counts > 0
    top = np.where(seen, hm.heights_m, -np.inf)
    h = np.minimum(top, _neighbour_max(top))
    if not np.isfinite(h).any():  # a single observed cell: nothing to compare it with
        h = top
    iv, iu = np.unravel_index(int(np.argmax(h)), h.shape)
    centre = hm.frame.to_map(
        np.array([[hm.u0_m + (iu + 0.5) * hm.resolution_m, hm.v0_m + (iv + 0.5) * hm.resolution_m]])
    )[0]
    cells = hm.region_mask(region)
    coverage = float((seen & cells).sum() / max(int(cells.sum()), 1))
    return RegionState(
        float(h[iv, iu]),
        float(mean.heights_m[seen].mean()),
        len(inside),
        dropped,
        (float(centre[0]), float(centre[1])),
        min(coverage, 1.0),
    )


def _neighbour_max(grid: FloatArray) -> FloatArray:
    """Highest of the 8 neighbours of every cell (-inf outside the grid)."""
    nv, nu = grid.shape
    p = np.pad(grid, 1, constant_values=-np.inf)
    out = np.full_like(grid, -np.inf)
    for dv in (0, 1, 2):
        for du in (0, 1, 2):
            if dv != 1 or du != 1:
                np.maximum(out, p[dv : dv + nv, du : du + nu], out=out)
    return out


def mrsp_cycle_done(
    points_map: ArrayLike | PointCloud,
    region: LocalRegion,
    subtask_end: EndCondition,
    goal_m: float,
    *,
    min_coverage: float = 0.5,
    resolution_m: float = 0.1,
) -> bool:
    """Whether the sub-task's end condition (rigid / regular / loose) holds now.

    A scan that sees less than ``min_coverage`` of the region cannot tell: False (face the
    region and look again; the dump's return swing can end facing its centre).
    """
    st = region_state(points_map, region, resolution_m=resolution_m)
    return st.coverage >= min_coverage and subtask_end.holds(st.highest_m, st.average_m, goal_m)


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


# -- dig parameters -------------------------------------------------------------------------------


@dataclass(frozen=True)
class DigParams:
    """Dig motion D = [x_b, y_b, z_b, p_d, p_l, d_l, tilt] (paper 4.1.2), level base frame.

    From the attack point P0 the teeth penetrate ``p_l`` towards the base and ``p_d`` down (both
    in the frame tilted by ``tilt_rad``), drag ``d_l`` towards the base, then curl about the
    bucket pin until the pin-to-teeth line is level. A positive tilt raises the drag as it comes
    towards the base.
    """

    x_b: float
    y_b: float
    z_b: float
    p_d: float
    p_l: float
    d_l: float
    tilt_rad: float
    predicted_volume_m3: float
    fill_ratio: float
    attack_pitch_rad: float = ATTACK_PITCH_RAD
    drag_pitch_rad: float = DRAG_PITCH_RAD
    floor_z_b: float = -math.inf  # lowest level-frame height the teeth may reach
    clear_z_b: float = math.nan  # teeth above this near the attack point are clear of soil
    travel_z_b: float = -math.inf  # ... and above this, clear of the whole region
    candidates: int = 0  # how many parameter sets the search scored
    note: str = ""  # why this dig departs from the usual limits ("" when it does not)

    @property
    def swing_rad(self) -> float:
        return math.atan2(self.y_b, self.x_b)

    @property
    def radius_m(self) -> float:
        return math.hypot(self.x_b, self.y_b)

    def knots_sz(self, bucket_m: float) -> FloatArray:
        """Swing-plane (s, z) of attack, penetration end, drag end, curl pin and curl end."""
        k = dig_knots(
            np.array([self.radius_m]),
            np.array([self.z_b]),
            np.array([self.p_d]),
            np.array([self.p_l]),
            np.array([self.d_l]),
            np.array([self.tilt_rad]),
            bucket_m,
            self.drag_pitch_rad,
        )
        return k[:, 0, :]

    def teeth_path_level(self, bucket_m: float, step_m: float = 0.05) -> FloatArray:
        """The planned teeth path (N, 3) in the level frame, penetrate to curl end."""
        s, z = teeth_profile(self.knots_sz(bucket_m), bucket_m, step_m)
        c, sn = math.cos(self.swing_rad), math.sin(self.swing_rad)
        return np.stack([s * c, s * sn, z], axis=1)


def dig_knots(
    r0: FloatArray,
    z0: FloatArray,
    p_d: FloatArray,
    p_l: FloatArray,
    d_l: FloatArray,
    tilt: FloatArray,
    bucket_m: float,
    drag_pitch: float,
) -> FloatArray:
    """Knots (5, C, 2) of C candidate digs: P0, P1, P2, curl pin, curl end (s, z)."""
    a = np.stack([-np.cos(tilt), np.sin(tilt)], axis=-1)  # along the drag, towards the base
    n = np.stack([-np.sin(tilt), -np.cos(tilt)], axis=-1)  # into the soil
    p0 = np.stack([r0, z0], axis=-1)
    p1 = p0 + p_l[:, None] * a + p_d[:, None] * n
    p2 = p1 + d_l[:, None] * a
    pin = p2 - bucket_m * np.array([math.cos(drag_pitch), math.sin(drag_pitch)])
    end = pin + bucket_m * np.array([math.cos(CURLED_PITCH_RAD), math.sin(CURLED_PITCH_RAD)])
    return np.stack([p0, p1, p2, pin, end])


def teeth_profile(
    knots: FloatArray, bucket_m: float, step_m: float = 0.05
) -> tuple[FloatArray, FloatArray]:
    """Teeth (s, z) from P0 through P1, P2 and the curl arc, sampled about every ``step_m``."""
    p0, p1, p2, pin, _ = knots
    parts = []
    for a, b in ((p0, p1), (p1, p2)):
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / step_m) + 1)
        parts.append(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))
    th0 = math.atan2(p2[1] - pin[1], p2[0] - pin[0])
    th1 = CURLED_PITCH_RAD if th0 < 0 else math.pi
    n = max(2, math.ceil(abs(th1 - th0) * bucket_m / step_m) + 1)
    th = np.linspace(th0, th1, n)
    parts.append(pin + bucket_m * np.stack([np.cos(th), np.sin(th)], axis=1))
    sz = np.concatenate([parts[0], parts[1][1:], parts[2][1:]])
    return sz[:, 0], sz[:, 1]


def cut_depth_profile(knots: FloatArray, s: FloatArray, bucket_m: float) -> FloatArray:
    """Teeth height z_cut (C, K) over columns ``s`` (K,) or (C, K) for C candidates; +inf off it.

    The path is monotone in s (penetrate, drag and curl all move the teeth towards the base), so
    the lowest teeth height over a column is the path's height there.
    """
    p0, p1, p2, pin, end = (k[:, None, :] for k in knots)
    sk = s if s.ndim == 2 else s[None, :]
    out = np.full((knots.shape[1], sk.shape[-1]), np.inf)

    def seg(a: FloatArray, b: FloatArray) -> tuple[NDArray[np.bool_], FloatArray]:
        lo, hi = b[..., 0], a[..., 0]
        span = np.where(hi - lo > 1e-9, hi - lo, 1e-9)
        return (sk >= lo) & (sk <= hi), b[..., 1] + (sk - lo) * (a[..., 1] - b[..., 1]) / span

    for mask, z in (seg(p0, p1), seg(p1, p2)):
        out = np.where(mask, np.minimum(out, z), out)
    on_arc = (sk >= end[..., 0]) & (sk <= p2[..., 0])
    z_arc = pin[..., 1] - np.sqrt(np.clip(bucket_m**2 - (sk - pin[..., 0]) ** 2, 0.0, None))
    return np.where(on_arc, np.minimum(out, z_arc), out)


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


HOLE_FILL: Fill = "repose"
HOLE_RADIUS_M = 1.0  # fill LiDAR holes this far from seen cells; beyond, the soil is unknown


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
    share = np.clip(
        (
            np.minimum(v + resolution_m / 2, width_m / 2)
            - np.maximum(v - resolution_m / 2, -width_m / 2)
        )
        / resolution_m,
        0.0,
        1.0,
    )
    w = share * resolution_m * resolution_m
    h = np.where(np.isfinite(heights), heights, -np.inf)
    dz = 0.01
    z_lo = z_floor - dz
    z_hi = max(float(np.max(h)), z_lo + dz) + dz
    z = np.arange(z_lo, z_hi + dz, dz)
    table = (np.clip(h[:, :, None] - z[None, None, :], 0.0, None) * w[None, :, None]).sum(axis=1)
    known = np.isfinite(heights) & (share[None, :] > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(known, heights, 0.0).sum(axis=1) / known.sum(axis=1)
    top = np.where(known, heights, -np.inf).max(axis=1)
    s = np.asarray(hm.u0_m + (np.arange(heights.shape[0]) + 0.5) * resolution_m, dtype=float)
    return StripTerrain(s, resolution_m, mean, top, table, z_lo, dz)


@dataclass(frozen=True)
class DigLimits:
    """Bounds of the dig-parameter search (metres, radians)."""

    floor_z_b: float  # teeth never below this level height
    s_min_m: float  # drag end no closer to the swing axis than this
    max_cut_depth_m: float  # teeth no deeper than this below the estimated surface
    max_penetration_m: float


def dig_parameters(
    points_map: ArrayLike | PointCloud,
    region: LocalRegion,
    base: BasePose,
    model: MachineModel,
    *,
    target_height_m: float,
    penetration_scale: float = 1.0,
    offset_m: float = 0.5,
    floor_tolerance_m: float = 0.05,
    fill_target: float = 1.0,
    fill_tolerance: float = 0.05,
    resolution_m: float = 0.2,
    near_margin_m: float = 1.0,
    max_cut_depth_m: float | None = None,
    attack: AttackPoint | None = None,
    contain_bucket: bool = True,
) -> DigParams:
    """Choose D so the predicted swept volume is the bucket's heaped volume (paper 4.1.2).

    The teeth never go below ``target_height_m - floor_tolerance_m`` (the tolerance lets the
    average fall strictly below the goal, as the end conditions require), never deeper than
    ``max_cut_depth_m`` below the estimated surface (default 0.6 bucket lengths; 1.0 without
    ``contain_bucket``, and 1.0 as a last resort when nothing else can be dug: see
    ``DigParams.note``), and the drag ends no closer than ``near_margin_m`` inside the region's
    near edge. ``penetration_scale`` below 1 shrinks the depths (a shallower retry after a
    stall). With ``contain_bucket`` the bucket stays inside the region's sides (a trench: cutting
    beside it would widen it); without, it may pass them (a pile: the ground beside the zone is
    at the goal height already, and the zone's edge rows are only reached that way). Raises
    ``PlanningError`` with the reason when no reachable dig removes any soil.
    """
    if not 0.0 < penetration_scale <= 1.0:
        raise PlanningError(f"penetration_scale must be in (0, 1], got {penetration_scale}")
    pts, _ = finite_points(points_map)

    def plan(ap: AttackPoint, depth_m: float | None) -> DigParams:
        return _dig_parameters(
            pts,
            region,
            base,
            model,
            ap,
            target_height_m,
            penetration_scale,
            floor_tolerance_m,
            fill_target,
            fill_tolerance,
            resolution_m,
            near_margin_m,
            depth_m,
            contain_bucket,
        )

    if attack is not None:
        return plan(attack, max_cut_depth_m)
    # The offset ahead of the highest point can land beyond a wall (the near wall of a deep
    # cut): no bite from there stays within the cut depth, while one from the wall's top does.
    state = region_state(pts, region)
    failure: PlanningError | None = None
    for off in dict.fromkeys((offset_m, offset_m / 2.0, 0.0)):
        try:
            return plan(attack_point(pts, region, base, offset_m=off, state=state), max_cut_depth_m)
        except PlanningError as exc:
            failure = failure or exc
    assert failure is not None
    if max_cut_depth_m is None and contain_bucket:
        # the depth limit, measured from the highest cell across the bucket, also counts a wall
        # beyond the material (the end wall of a trench) that the drag or the curl runs into
        deep = DEEP_CUT_BUCKETS * model.bucket_m
        try:
            d = plan(attack_point(pts, region, base, offset_m=offset_m, state=state), deep)
        except PlanningError:
            raise failure from None
        return replace(
            d,
            note=f"{failure}; dug with the cut depth raised to {deep * penetration_scale:.2f} m "
            f"(material against a wall the drag runs into)",
        )
    raise failure


def _dig_parameters(
    pts: FloatArray,
    region: LocalRegion,
    base: BasePose,
    model: MachineModel,
    ap: AttackPoint,
    target_height_m: float,
    penetration_scale: float,
    floor_tolerance_m: float,
    fill_target: float,
    fill_tolerance: float,
    resolution_m: float,
    near_margin_m: float,
    max_cut_depth_m: float | None,
    contain_bucket: bool,
) -> DigParams:
    if max_cut_depth_m is None and not contain_bucket:
        max_cut_depth_m = PILE_CUT_DEPTH_BUCKETS * model.bucket_m
    limits = _dig_limits(
        region,
        base,
        model,
        target_height_m,
        floor_tolerance_m,
        penetration_scale,
        near_margin_m,
        max_cut_depth_m,
    )
    target = fill_target * model.bucket_heaped_m3
    best: DigParams | None = None
    failure: PlanningError | None = None
    near = _near_attack(pts, base, ap, limits.s_min_m - model.bucket_m, ap.radius_m + 0.5)
    if contain_bucket:
        offsets = _fitting_offsets(ap, base, model, region)
    else:
        offsets = [s * model.bucket_width_m for s in LATERAL_SHIFTS]
    if not offsets:
        raise PlanningError(
            f"the {model.bucket_width_m:g} m bucket does not fit inside the "
            f"region along any attack line near the highest point"
        )
    room = replace(region, r_max_m=region.r_max_m + ATTACK_BEYOND_M)
    for offset in offsets:
        try:
            line = _shifted(ap, offset, base)
            if contain_bucket:
                line = _inside_radius(line, base, room)
            d = _plan_line(near, line, base, model, limits, target, fill_tolerance, resolution_m)
        except PlanningError as exc:
            failure = failure or exc
            continue
        if (
            best is None
            or abs(d.predicted_volume_m3 - target) < abs(best.predicted_volume_m3 - target) - 1e-9
        ):
            best = d
        if abs(best.predicted_volume_m3 - target) <= fill_tolerance * target:
            break
    if best is None:
        assert failure is not None
        raise failure
    return best


# Sideways offsets (x bucket width) of the attack line tried, in order, while the line through
# the highest point holds less than a bucket (it often runs along the last cut): the highest
# point stays under the bucket for offsets below one half.
LATERAL_SHIFTS = (0.0, 0.25, -0.25, 0.4, -0.4)
# How far the bucket's edge may pass the region's side (a trench wall): the base stands within
# 0.2 m / 3 deg of its route point, so a drag is a little skewed to the trench.
OVERCUT_M = 0.05
REACH_SLACK_M = 0.15
ATTACK_BEYOND_M = 0.6


def _fitting_offsets(
    ap: AttackPoint, base: BasePose, model: MachineModel, region: LocalRegion
) -> list[float]:
    """Sideways offsets (m) of the attack line to try, in order, whose bucket stays inside the
    region: the bucket's edges at the attack point and a drag's length nearer must lie in it.

    A bucket half outside would cut beyond the region (widening a trench, undercutting its
    wall); in a trench about as wide as the bucket only the centred lines pass. The preferred
    offsets are ``LATERAL_SHIFTS``; when the highest point's own line does not fit, the nearest
    line that does is tried first.
    """
    w = model.bucket_width_m
    # the cut may start past the region's remote end (the paper's offset ahead of the highest
    # point), but not outside the zone nor beside the region
    room = replace(region, r_max_m=region.r_max_m + ATTACK_BEYOND_M)

    def fits(o: float) -> bool:
        return _bucket_fits(_inside_radius(_shifted(ap, o, base), base, room), base, model, room)

    # lazily, nearest first: each test is a few region lookups, and the grid has 41 lines
    grid = sorted((k * 0.05 * w for k in range(-20, 21)), key=abs)
    known: dict[float, bool] = {}

    def fits_on_grid(o: float) -> bool:
        if o not in known:
            known[o] = fits(o)
        return known[o]

    def preferred() -> list[float]:
        on_grid = [next((g for g in grid if abs(s * w - g) < 1e-9), None) for s in LATERAL_SHIFTS]
        return [
            s * w
            for s, g in zip(LATERAL_SHIFTS, on_grid, strict=True)
            if g is not None and fits_on_grid(g)
        ]

    nearest = next((o for o in grid if fits_on_grid(o)), None)
    if nearest is None:
        return []
    if nearest == 0.0:
        return preferred()
    # the line nearest the highest point's that still fits (bisect to 1 cm): in a trench about
    # as wide as the bucket this is the pass that reaches the strip left along one wall
    pref = preferred()
    inner, outer = nearest, 0.0
    while abs(inner - outer) > 0.01:
        mid = 0.5 * (inner + outer)
        inner, outer = (mid, outer) if fits(mid) else (inner, mid)
    return [inner, *pref]


def _inside_radius(ap: AttackPoint, base: BasePose, region: LocalRegion) -> AttackPoint:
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


def _bucket_fits(ap: AttackPoint, base: BasePose, model: MachineModel, region: LocalRegion) -> bool:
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


def _near_attack(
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


def _shifted(ap: AttackPoint, offset_m: float, base: BasePose) -> AttackPoint:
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


def _plan_line(
    pts: FloatArray,
    ap: AttackPoint,
    base: BasePose,
    model: MachineModel,
    limits: DigLimits,
    target_m3: float,
    tol: float,
    resolution_m: float,
) -> DigParams:
    """The best dig along one attack line."""
    r0 = _reachable_attack_radius(model, ap, limits)
    # columns from where the curl can end (half a bucket nearer than the drag) to past P0
    s_lo = limits.s_min_m - model.bucket_m * (1.0 + math.cos(DRAG_PITCH_RAD)) - 0.2
    s_hi = r0 + 0.5
    near = strip_points(
        pts, base, ap.swing_rad, s_lo, s_hi, model.bucket_width_m / 2.0 + resolution_m
    )
    strip = strip_terrain(near, s_lo, s_hi, model.bucket_width_m, resolution_m, limits.floor_z_b)
    cand = _candidates(strip, model, ap, r0, limits, target_m3)
    return _choose(cand, strip, model, ap, limits, target_m3, tol, base)


def _dig_limits(
    region: LocalRegion,
    base: BasePose,
    model: MachineModel,
    target_height_m: float,
    floor_tolerance_m: float,
    scale: float,
    near_margin_m: float,
    max_cut_depth_m: float | None,
) -> DigLimits:
    if not math.isfinite(target_height_m):
        raise PlanningError(f"target height must be finite, got {target_height_m}")
    near = region.seen_from(base.pose2d()).r_near_m
    reach_lo = model.boom_foot_x_m + model.bucket_m
    depth = (
        max_cut_depth_m if max_cut_depth_m is not None else MAX_CUT_DEPTH_BUCKETS * model.bucket_m
    ) * scale
    return DigLimits(
        target_height_m - floor_tolerance_m - base.z,
        max(near - near_margin_m, reach_lo),
        depth,
        depth,
    )


def _reachable_attack_radius(model: MachineModel, ap: AttackPoint, limits: DigLimits) -> float:
    """The attack radius, pulled in to what the arm reaches at the attack pitch."""
    z = max(ap.z_b, limits.floor_z_b)
    rs = np.linspace(limits.s_min_m, ap.radius_m, 64)
    _, _, _, ok = planar_inverse(model, rs, z, ATTACK_PITCH_RAD)
    if not ok.any():
        raise PlanningError(
            f"attack point at {ap.radius_m:.2f} m, height {z:.2f} m (base frame) "
            f"is out of the arm's reach for digging"
        )
    r0 = float(rs[np.flatnonzero(ok)[-1]])
    # the highest cell's centre may sit a little past the region's (and the band's) edge
    if r0 < ap.highest_radius_m - REACH_SLACK_M:
        raise PlanningError(
            f"the region's highest point, {ap.highest_radius_m:.2f} m from the "
            f"swing axis, is beyond the arm's digging reach ({r0:.2f} m at "
            f"height {z:.2f} m): move the base closer"
        )
    return r0


@dataclass(frozen=True, eq=False)
class _Candidates:
    z0: FloatArray
    p_d: FloatArray
    p_l: FloatArray
    d_l: FloatArray
    tilt: FloatArray
    volume: FloatArray
    z_at_peak: FloatArray
    ok: NDArray[np.bool_]
    r0: float

    @staticmethod
    def concat(a: _Candidates, b: _Candidates) -> _Candidates:
        def cat(f: str) -> FloatArray:
            return np.concatenate([getattr(a, f), getattr(b, f)])

        return _Candidates(
            cat("z0"),
            cat("p_d"),
            cat("p_l"),
            cat("d_l"),
            cat("tilt"),
            cat("volume"),
            cat("z_at_peak"),
            cat("ok").astype(bool),
            a.r0,
        )


def _surface_tilt(strip: StripTerrain, s_from: float, s_to: float) -> float:
    """Tilt that follows the surface between ``s_from`` and ``s_to`` (rising towards the base)."""
    m = (strip.s >= s_from) & (strip.s <= s_to) & np.isfinite(strip.surface)
    if m.sum() < 3:
        return 0.0
    slope = np.polyfit(strip.s[m], strip.surface[m], 1)[0]
    return float(np.clip(math.atan(-slope), -MAX_TILT_RAD, MAX_TILT_RAD))


N_DRAG = 8


def _candidates(
    strip: StripTerrain,
    model: MachineModel,
    ap: AttackPoint,
    r0: float,
    limits: DigLimits,
    target_m3: float,
) -> _Candidates:
    """A grid over (z0, p_d, p_l, tilt) x drag-length fractions, then, per grid combination,
    the drag length where the volume crosses the target, interpolated between grid fractions."""
    floor = limits.floor_z_b
    near = np.abs(strip.s - r0) <= strip.resolution_m
    surf0 = float(np.max(strip.top[near], initial=-np.inf))  # the crest across the bucket
    top = max(surf0, ap.z_b, floor)
    z0s = np.unique(np.concatenate([[max(ap.z_b, floor)], np.linspace(floor, top, 6)]))
    tilt_surf = _surface_tilt(strip, limits.s_min_m, r0)
    tilts = np.unique(np.round([0.0, tilt_surf, tilt_surf / 2.0], 4))
    p_ds = np.linspace(0.0, limits.max_penetration_m, 5)
    p_ls = np.array([0.25, 0.5]) * model.bucket_m
    fracs = np.linspace(0.1, 1.0, N_DRAG)
    g = np.meshgrid(z0s, p_ds, p_ls, tilts, fracs, indexing="ij")
    grid = _evaluate(strip, model, ap, r0, limits, *(a.ravel() for a in g))
    vol = grid.volume.reshape(-1, N_DRAG)
    above = vol >= target_m3
    first = np.where(above.any(axis=1), above.argmax(axis=1), N_DRAG - 1)
    lo = np.maximum(first - 1, 0)
    rows = np.arange(len(vol))
    v0, v1 = vol[rows, lo], vol[rows, first]
    t = np.where(v1 - v0 > 1e-12, np.clip((target_m3 - v0) / np.maximum(v1 - v0, 1e-12), 0, 1), 1)
    frac = fracs[lo] + t * (fracs[first] - fracs[lo])
    z0c, p_dc, p_lc, tiltc = (a[..., 0].ravel() for a in g[:4])
    refined = _evaluate(strip, model, ap, r0, limits, z0c, p_dc, p_lc, tiltc, frac)
    return _Candidates.concat(grid, refined)


def _evaluate(
    strip: StripTerrain,
    model: MachineModel,
    ap: AttackPoint,
    r0: float,
    limits: DigLimits,
    z0: FloatArray,
    p_d: FloatArray,
    p_l: FloatArray,
    tilt: FloatArray,
    frac: FloatArray,
) -> _Candidates:
    """Volume, limits and cut height under the highest point of each candidate dig."""
    r = np.full_like(z0, r0)
    p1 = dig_knots(r, z0, p_d, p_l, np.zeros_like(z0), tilt, model.bucket_m, DRAG_PITCH_RAD)[1]
    avail = np.maximum(p1[:, 0] - limits.s_min_m, 0.0) / np.cos(tilt)
    d_l = np.maximum(frac * avail, 0.05)
    knots = dig_knots(r, z0, p_d, p_l, d_l, tilt, model.bucket_m, DRAG_PITCH_RAD)
    res = strip.resolution_m
    s_path_lo, s_path_hi = knots[4][:, 0:1], knots[0][:, 0:1]
    sk = strip.s[None, :]
    cover = np.clip(
        (np.minimum(sk + res / 2, s_path_hi) - np.maximum(sk - res / 2, s_path_lo)) / res, 0.0, 1.0
    )
    z_cut = cut_depth_profile(knots, np.clip(sk, s_path_lo, s_path_hi), model.bucket_m)
    volume = strip.volumes(z_cut, cover)
    ok = _feasible(knots, z_cut, cover, strip, model, limits)
    k_peak = int(np.argmin(np.abs(strip.s - ap.highest_radius_m)))  # the peak's column
    z_peak = np.where(cover[:, k_peak] > 0, z_cut[:, k_peak], np.inf)
    return _Candidates(z0, p_d, p_l, d_l, tilt, volume, z_peak, ok, r0)


def _feasible(
    knots: FloatArray,
    z_cut: FloatArray,
    cover: FloatArray,
    strip: StripTerrain,
    model: MachineModel,
    limits: DigLimits,
) -> NDArray[np.bool_]:
    p0, p1, p2, _, end = knots
    ok = np.minimum(p1[:, 1], p2[:, 1]) >= limits.floor_z_b - 1e-9
    ok &= p2[:, 0] >= limits.s_min_m - 1e-9
    surf = strip.top[None, :]  # the highest cell across the bucket: the deepest the teeth go
    depth = np.where((cover > 0) & np.isfinite(z_cut), surf - z_cut, 0.0)
    ok &= depth.max(axis=1) <= limits.max_cut_depth_m + 1e-9
    for pt, pitch in (
        (p0, ATTACK_PITCH_RAD),
        (p1, DRAG_PITCH_RAD),
        (p2, DRAG_PITCH_RAD),
        (end, CURLED_PITCH_RAD),
    ):
        ok &= planar_inverse(model, pt[:, 0], pt[:, 1], pitch)[3]
    return ok


def _choose(
    c: _Candidates,
    strip: StripTerrain,
    model: MachineModel,
    ap: AttackPoint,
    limits: DigLimits,
    target: float,
    tol: float,
    base: BasePose,
) -> DigParams:
    if not c.ok.any():
        raise PlanningError(
            f"no dig from the attack point at {c.r0:.2f} m stays within the "
            f"joint, reach and depth limits (floor {limits.floor_z_b:.2f} m, "
            f"drag end >= {limits.s_min_m:.2f} m)"
        )
    best_v = float(c.volume[c.ok].max())
    peak_z_b = ap.highest_m - (ap.z_map - ap.z_b)
    if best_v < 0.02 * model.bucket_heaped_m3 and peak_z_b <= limits.floor_z_b + 0.01:
        raise PlanningError(
            f"nothing to dig along the attack line: at most {best_v:.3f} m^3 "
            f"lies above the floor {limits.floor_z_b + base.z:.2f} m within reach"
        )
    # (a sliver above the floor is still dug: the end condition may be waiting for it)
    err = np.abs(c.volume - target) / target
    good = c.ok & (err <= tol)
    if good.any():  # a full bucket: cut lowest under the highest point, then the shortest path
        key = np.lexsort((c.p_l + c.d_l, np.round(c.z_at_peak, 2), ~good))
    else:  # less than a bucket left on this line (or only over-full digs): closest
        key = np.lexsort((c.p_l + c.d_l, np.where(c.ok, err, np.inf)))
    for i in key[:25]:
        if not c.ok[i]:
            break
        params = _params(c, int(i), ap, model, limits, strip)
        if _path_reachable(params, model, base):
            return params
    raise PlanningError(
        f"the best digs from the attack point at {c.r0:.2f} m leave the arm's "
        f"reach part-way (checked the whole teeth path)"
    )


APPROACH_CLEARANCE_M = 0.3


def _params(
    c: _Candidates,
    i: int,
    ap: AttackPoint,
    model: MachineModel,
    limits: DigLimits,
    strip: StripTerrain,
) -> DigParams:
    cs, sn = math.cos(ap.swing_rad), math.sin(ap.swing_rad)
    v = float(c.volume[i])
    near = np.abs(strip.s - c.r0) <= model.bucket_m
    top = float(strip.top[near].max()) if near.any() else -math.inf
    clear = max(top, float(c.z0[i])) + APPROACH_CLEARANCE_M
    travel = max(clear, ap.highest_m - (ap.z_map - ap.z_b) + APPROACH_CLEARANCE_M)
    return DigParams(
        c.r0 * cs,
        c.r0 * sn,
        float(c.z0[i]),
        float(c.p_d[i]),
        float(c.p_l[i]),
        float(c.d_l[i]),
        float(c.tilt[i]),
        v,
        v / model.bucket_heaped_m3,
        floor_z_b=limits.floor_z_b,
        clear_z_b=clear,
        travel_z_b=travel,
        candidates=len(c.z0),
    )


def _path_reachable(params: DigParams, model: MachineModel, base: BasePose) -> bool:
    path = params.teeth_path_level(model.bucket_m, step_m=0.1)
    pitch = dig_pitch_along(params, model, path)
    pb = level_to_base(base, path)
    sw = np.arctan2(pb[:, 1], pb[:, 0])
    r = np.hypot(pb[:, 0], pb[:, 1])
    _, _, _, ok = planar_inverse(model, r, pb[:, 2], pitch - swing_elevation_rad(base, sw))
    return bool(ok.all())


def dig_pitch_along(params: DigParams, model: MachineModel, path_level: FloatArray) -> FloatArray:
    """Level-frame bucket pitch at each teeth-path sample: attack pitch turning to the drag pitch
    over the penetration, held along the drag, then the curl (from the pin-to-teeth geometry)."""
    p0, p1, p2, pin, _ = params.knots_sz(model.bucket_m)
    s = np.hypot(path_level[:, 0], path_level[:, 1])
    z = path_level[:, 2]
    span = max(p0[0] - p1[0], 1e-9)
    t = np.clip((p0[0] - s) / span, 0.0, 1.0)
    pitch = params.attack_pitch_rad + t * (params.drag_pitch_rad - params.attack_pitch_rad)
    on_arc = s < p2[0] - 1e-9
    arc = np.arctan2(z - pin[1], s - pin[0])
    arc = np.where(arc > 0, arc - 2 * math.pi, arc)
    return np.where(on_arc, arc, pitch)


# -- dump targets (paper 4.1.3) -------------------------------------------------------------------

OPEN_PITCH_RAD = -math.pi / 2  # opened 90 deg from curled: teeth straight down
GROUND_OPEN_PITCH_RAD = -math.pi + math.radians(60.0)  # opened 60 deg: well past the release
DROP_OPENING_RAD = math.radians(40.0)  # nominal opening where the load leaves (the sim's default)
RELEASE_RANGE_RAD = (math.radians(20.0), math.radians(90.0))  # it leaves somewhere in here
DUMP_MARGIN_M = 0.3  # bucket clear of rails, load and ground by this much when opening
REPOSE_DEG = 35.0  # angle of repose of loose soil (field notes: 30-40 deg)
DUMP_RAISE_M = 5.0  # how far above its lowest allowed height a release point may go
DUMP_WHY = (
    f"the bucket cannot turn from curled to open ({math.degrees(OPEN_PITCH_RAD):.0f} deg "
    f"pitch) there within the joint ranges, up to {DUMP_RAISE_M:.0f} m higher"
)


@dataclass(frozen=True)
class DumpTarget:
    """Where the bucket opens: its pin, held still while it opens (level frame and map), and
    the drop point, where the bucket's centre is when the load leaves."""

    mode: DumpMode
    x_b: float
    y_b: float
    z_b: float
    x_map: float
    y_map: float
    z_map: float
    clearance_z_m: float  # map height the bucket keeps while swinging
    drop_x_map: float
    drop_y_map: float
    open_pitch_rad: float = OPEN_PITCH_RAD
    truck_id: str | None = None
    spot_height_m: float = math.nan  # truck mode: load height at the chosen spot

    @property
    def swing_rad(self) -> float:
        return math.atan2(self.y_b, self.x_b)

    @property
    def radius_m(self) -> float:
        return math.hypot(self.x_b, self.y_b)


def drop_offset_m(model: MachineModel, opening_rad: float) -> float:
    """Radial offset of the bucket centre from the pin, opened ``opening_rad`` from curled."""
    return -0.5 * model.bucket_m * math.cos(opening_rad)


def dump_target(
    spec: DumpSpec | DumpMode,
    base: BasePose,
    model: MachineModel,
    *,
    points_map: ArrayLike | PointCloud | None = None,
    truck: TruckBed | None = None,
    plan_point_map: tuple[float, float, float] | None = None,
    point_base_m: tuple[float, float, float] | None = None,
    rail_margin_m: float = 0.3,
    margin_m: float = DUMP_MARGIN_M,
    spot_step_m: float = 0.25,
    bucket_load_t: float | None = None,
) -> DumpTarget | None:
    """Where to open the bucket this cycle, by dump mode (paper 4.1.3).

    * fixed: ``point_base_m`` (or the spec's) in ``base_link``, the same point every cycle;
    * floating: ``plan_point_map`` (or the spec's point nearest the base) in the map;
    * truck: the lowest spot of ``truck``'s bed seen in ``points_map``, reachable, with every
      place the load may leave the bucket clear of the rails by ``rail_margin_m``; ``None``
      when no truck is spotted (the caller waits). With ``bucket_load_t`` it refuses a load
      that would take the truck past its maximum payload.

    A point's x, y is where the load should land (the bucket centre as it opens); its z is the
    lowest pin height wanted. The pin is raised as needed so the opening bucket (the teeth
    swing a bucket length below the pin) clears the ground, rails and load by ``margin_m`` and
    the arm can open it there. Raises ``PlanningError`` when the target cannot be reached.
    """
    mode = spec.mode if isinstance(spec, DumpSpec) else DumpMode(spec)
    pts = None if points_map is None else finite_points(points_map)[0]
    if mode is DumpMode.TRUCK:
        if truck is None:
            return None
        _check_payload(truck, bucket_load_t)
        return _truck_target(base, model, pts, truck, rail_margin_m, margin_m, spot_step_m)
    if mode is DumpMode.FIXED:
        p = point_base_m or (spec.point_base_m if isinstance(spec, DumpSpec) else None)
        if p is None:
            raise PlanningError("fixed dump mode needs a point in the base frame (point_base_m)")
        if not all(math.isfinite(v) for v in p):
            raise PlanningError(f"fixed dump point must be finite, got {p}")
        level = base_to_level(base, np.array([p], dtype=float))[0]
    else:
        level = _floating_point(spec, base, plan_point_map)
    # over a spoil heap the bucket need only open past the load's release (40 deg), not to
    # 90 deg as over a bed whose rails the whole release span must clear
    return replace(
        _point_target(mode, base, model, pts, level, margin_m), open_pitch_rad=GROUND_OPEN_PITCH_RAD
    )


def _check_payload(truck: TruckBed, bucket_load_t: float | None) -> None:
    if bucket_load_t is None or truck.max_payload_t <= 0.0:
        return
    if truck.payload_t + bucket_load_t > truck.max_payload_t + 1e-9:
        raise PlanningError(
            f"truck '{truck.truck_id}' is full: {truck.payload_t:.1f} t aboard "
            f"plus {bucket_load_t:.1f} t in the bucket is over its maximum "
            f"payload of {truck.max_payload_t:.1f} t; wait for the next truck"
        )


def _floating_point(
    spec: DumpSpec | DumpMode, base: BasePose, plan_point_map: tuple[float, float, float] | None
) -> FloatArray:
    if plan_point_map is not None:
        cands = np.array([plan_point_map], dtype=float)
    elif isinstance(spec, DumpSpec) and spec.points_map_m:
        cands = np.array(spec.points_map_m, dtype=float)
    else:
        raise PlanningError("floating dump mode needs a map point from the plan (plan_point_map)")
    if not np.isfinite(cands).all():
        raise PlanningError(f"floating dump point must be finite, got {cands.tolist()}")
    level = map_to_level(base, cands)
    return level[int(np.argmin(np.hypot(level[:, 0], level[:, 1])))]


def _pins_for_drops(model: MachineModel, drops_level_xy: FloatArray) -> FloatArray:
    """Pin xy (N, 2) that puts the bucket centre over each drop point at the nominal opening."""
    rho = np.maximum(np.hypot(drops_level_xy[:, 0], drops_level_xy[:, 1]), 1e-9)
    out = -drop_offset_m(model, DROP_OPENING_RAD)
    return drops_level_xy * ((rho + out) / rho)[:, None]


def _release_span(model: MachineModel, pins_xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Both ends (N, 2) of where the bucket centre can be while the load leaves."""
    rho = np.maximum(np.hypot(pins_xy[:, 0], pins_xy[:, 1]), 1e-9)
    ends = [pins_xy * ((rho + drop_offset_m(model, a)) / rho)[:, None] for a in RELEASE_RANGE_RAD]
    return ends[0], ends[1]


def _point_target(
    mode: DumpMode,
    base: BasePose,
    model: MachineModel,
    pts: FloatArray | None,
    level: FloatArray,
    margin_m: float,
) -> DumpTarget:
    pin_xy = _pins_for_drops(model, level[None, :2])[0]
    drop_map = level_to_map(base, np.array([[level[0], level[1], 0.0]]))[:, :2]
    # out of the LiDAR's view the ground is taken level with the machine's
    obstacles = with_fresh_heap(
        obstacle_heights(pts, unseen_z=base.z), drop_map, model.bucket_heaped_m3
    )
    sweep = sweep_clearance_z(model, base, pin_xy[None, :], obstacles, margin_m)[0]
    z_min = max(float(level[2]), sweep, -base.z + model.bucket_m + margin_m)
    z = lowest_dump_height(model, pin_xy[None, :], np.array([z_min]))[0]
    if not math.isfinite(z):
        raise PlanningError(
            f"{mode.value} dump point ({level[0]:.2f}, {level[1]:.2f}, "
            f"{z_min:.2f}) m (level base frame) is out of reach: {DUMP_WHY}"
        )
    return _target(
        mode, base, model, np.array([*pin_xy, z]), level[:2], pts, None, math.nan, margin_m
    )


def sweep_clearance_z(
    model: MachineModel,
    base: BasePose,
    pins_xy: FloatArray,
    obstacle_fn: Callable[[FloatArray], FloatArray],
    margin_m: float,
    n: int = 9,
) -> FloatArray:
    """Lowest level-frame pin height at each pin (N, 2) so the teeth clear ``obstacle_fn``
    (map xy (M, 2) -> map z) by ``margin_m`` while the bucket opens: from curled (teeth level
    with the pin, a bucket length nearer the machine) to open (teeth a bucket length below)."""
    rho = np.maximum(np.hypot(pins_xy[:, 0], pins_xy[:, 1]), 1e-9)
    u = pins_xy / rho[:, None]
    need = np.full(len(pins_xy), -np.inf)
    for th in np.linspace(CURLED_PITCH_RAD, OPEN_PITCH_RAD, n):
        teeth = pins_xy + model.bucket_m * math.cos(th) * u
        xy_map = level_to_map(base, np.column_stack([teeth, np.zeros(len(teeth))]))[:, :2]
        ground = np.asarray(obstacle_fn(xy_map), float) - base.z
        need = np.maximum(need, ground + margin_m - model.bucket_m * math.sin(th))
    return need


def with_fresh_heap(
    obstacle_fn: Callable[[FloatArray], FloatArray],
    drops_map: FloatArray,
    volume_m3: float,
    repose_deg: float = REPOSE_DEG,
    walls: float = 1.2,
) -> Callable[[FloatArray], FloatArray]:
    """``obstacle_fn`` plus the heap a load of ``volume_m3`` makes at each drop point (N, 2).

    The bucket keeps opening after the load leaves; its teeth must clear the heap it just made:
    a repose cone, made ``walls`` times higher because a bed's walls keep it from spreading.
    Query points must come in the drop points' order, ``len(drops)`` of them per call.
    """
    tan = math.tan(math.radians(repose_deg))
    radius = (3.0 * volume_m3 / (math.pi * tan)) ** (1.0 / 3.0)
    under = np.asarray(obstacle_fn(drops_map), float)
    under = np.where(np.isfinite(under), under, -np.inf)

    def heights(xy: FloatArray) -> FloatArray:
        d = np.hypot(xy[:, 0] - drops_map[:, 0], xy[:, 1] - drops_map[:, 1])
        cone = np.where(d <= radius, under + walls * tan * (radius - d), -np.inf)
        return np.maximum(np.asarray(obstacle_fn(xy), float), cone)

    return heights


def obstacle_heights(
    pts: FloatArray | None,
    truck: TruckBed | None = None,
    resolution_m: float = 0.2,
    unseen_z: float = -math.inf,
) -> Callable[[FloatArray], FloatArray]:
    """Map z of what the bucket could hit at map points: the highest LiDAR point within a cell
    of each query (``unseen_z`` where none was seen), and, for a truck, its rails along the bed's
    edges and, inside the bed, what ``unseen_bed_z`` allows where no point was seen."""
    grid = None
    unseen = unseen_bed_z(truck, pts) if truck is not None else -math.inf
    if pts is not None and len(pts):
        lo, hi = pts[:, :2].min(axis=0) - resolution_m, pts[:, :2].max(axis=0) + resolution_m
        hm = LocalHeightmap.from_points(
            pts, (lo[0], lo[1], hi[0], hi[1]), resolution_m, reduce="max", fill="none"
        )
        top = np.where(hm.counts > 0, hm.heights_m, -np.inf)
        grid = (hm, np.maximum(top, _neighbour_max(top)))

    def heights(xy: FloatArray) -> FloatArray:
        out = np.full(len(xy), -np.inf)
        if grid is not None:
            hm, top = grid
            iu, iv, ok = hm.index_of(xy)
            out = np.where(ok, top[iv, iu], -np.inf)
        out = np.where(np.isfinite(out), out, unseen_z)
        if truck is not None:
            out = np.maximum(out, _truck_surface(truck, xy, out, unseen))
        return out

    return heights


def _truck_surface(
    truck: TruckBed, xy: FloatArray, seen: FloatArray, unseen_z: float
) -> FloatArray:
    local = truck.pose.to_local(xy)
    au, av = np.abs(local[:, 0]), np.abs(local[:, 1])
    hl, hw, rail = truck.length_m / 2, truck.width_m / 2, 0.3
    inside = (au <= hl) & (av <= hw)
    on_rails = (au <= hl + rail) & (av <= hw + rail) & ~((au <= hl - rail) & (av <= hw - rail))
    inner = np.where(np.isfinite(seen), seen, unseen_z)
    out = np.where(inside, np.maximum(inner, truck.floor_z_m), -np.inf)
    return np.where(on_rails, np.maximum(out, truck.rail_z_m), out)


def unseen_bed_z(truck: TruckBed, pts: FloatArray | None) -> float:
    """What a bed cell the LiDAR does not see may hold: up to the rails, or to the highest load
    seen, if higher. From a cab about as high as the rails the floor is hidden behind the near
    rail, while anything heaped above the rails is in view."""
    if pts is None or not len(pts):
        return truck.rail_z_m
    local = truck.pose.to_local(pts[:, :2])
    inside = (np.abs(local[:, 0]) <= truck.length_m / 2) & (
        np.abs(local[:, 1]) <= truck.width_m / 2
    )
    seen = pts[inside, 2]
    seen = seen[seen <= truck.rail_z_m + 3.0]
    return max(truck.rail_z_m, float(seen.max())) if len(seen) else truck.rail_z_m


def lowest_dump_height(
    model: MachineModel, xy_level: FloatArray, z_min: FloatArray, step_m: float = 0.1
) -> FloatArray:
    """Lowest pin height >= ``z_min`` (within ``DUMP_RAISE_M``) at which the bucket can open at
    each level-frame spot; NaN where none."""
    dz = np.arange(0.0, DUMP_RAISE_M + 1e-9, step_m)
    z = z_min[:, None] + dz[None, :]
    pins = np.stack(
        [
            np.broadcast_to(xy_level[:, None, 0], z.shape),
            np.broadcast_to(xy_level[:, None, 1], z.shape),
            z,
        ],
        axis=-1,
    )
    ok = _dump_reachable(model, pins.reshape(-1, 3)).reshape(z.shape)
    first = np.argmax(ok, axis=1)
    return np.where(ok.any(axis=1), z[np.arange(len(z)), first], np.nan)


REACH_SLACK_M = 0.15
ATTACK_BEYOND_M = 0.6  # a dump pin this far off in any direction must still be reachable


def _dump_reachable(model: MachineModel, pins_level: FloatArray) -> NDArray[np.bool_]:
    """Whether the bucket can stand curled and open (and in between) with its pin at each point,
    and ``REACH_SLACK_M`` around it: a target on the very edge of the workspace would be lost to
    the base's tilt or the controller's tracking error."""
    r = np.hypot(pins_level[:, 0], pins_level[:, 1])
    z = pins_level[:, 2]
    ok = np.ones(len(r), dtype=bool)
    e = REACH_SLACK_M
    for dr, dz in ((0.0, 0.0), (e, 0.0), (-e, 0.0), (0.0, e), (0.0, -e)):
        for pitch in np.linspace(CURLED_PITCH_RAD, OPEN_PITCH_RAD, 7):
            tr = r + dr + model.bucket_m * math.cos(pitch)
            tz = z + dz + model.bucket_m * math.sin(pitch)
            ok &= planar_inverse(model, tr, tz, pitch)[3]
    return ok


def _target(
    mode: DumpMode,
    base: BasePose,
    model: MachineModel,
    pin: FloatArray,
    drop_xy: FloatArray,
    pts: FloatArray | None,
    truck: TruckBed | None,
    spot_m: float,
    margin_m: float,
) -> DumpTarget:
    """The target with the swing clearance: rails, and what the points show along the way."""
    r = math.hypot(pin[0], pin[1])
    clear = float(pin[2]) + base.z
    if pts is not None and len(pts):
        lv = map_to_level(base, pts)
        band = np.abs(np.hypot(lv[:, 0], lv[:, 1]) - r) <= 1.5 * model.bucket_m
        if band.any():
            clear = max(clear, float(lv[band, 2].max()) + base.z + margin_m)
    if truck is not None:
        clear = max(clear, truck.rail_z_m + margin_m)
    m = level_to_map(base, pin[None, :])[0]
    d = level_to_map(base, np.array([[drop_xy[0], drop_xy[1], 0.0]]))[0]
    return DumpTarget(
        mode,
        float(pin[0]),
        float(pin[1]),
        float(pin[2]),
        float(m[0]),
        float(m[1]),
        float(m[2]),
        clear,
        float(d[0]),
        float(d[1]),
        truck_id=truck.truck_id if truck else None,
        spot_height_m=spot_m,
    )


def bed_spots(truck: TruckBed, rail_margin_m: float, step_m: float) -> FloatArray:
    """Candidate drop spots (N, 2) in the bed frame, clear of the rails by ``rail_margin_m``."""
    hl, hw = truck.length_m / 2 - rail_margin_m, truck.width_m / 2 - rail_margin_m
    if hl <= 0 or hw <= 0:
        raise PlanningError(
            f"truck '{truck.truck_id}': its bed ({truck.length_m:.2f} x "
            f"{truck.width_m:.2f} m) has no room clear of the rails by "
            f"{rail_margin_m:.2f} m"
        )
    us = np.linspace(-hl, hl, max(1, math.floor(2 * hl / step_m) + 1))
    vs = np.linspace(-hw, hw, max(1, math.floor(2 * hw / step_m) + 1))
    uu, vv = np.meshgrid(us, vs)
    return np.stack([uu.ravel(), vv.ravel()], axis=1)


def bed_load_heights(
    truck: TruckBed, pts: FloatArray | None, spots: FloatArray, window_m: float
) -> FloatArray:
    """Load surface (map z) around each spot: the highest bed point within ``window_m``.

    Spots with no point near them take the highest seen load (or the floor, if the bed shows no
    point at all): an unseen corner is never taken for the lowest.
    """
    if pts is None or not len(pts):
        return np.full(len(spots), truck.floor_z_m)
    local = truck.pose.to_local(pts[:, :2])
    inside = (
        (np.abs(local[:, 0]) <= truck.length_m / 2)
        & (np.abs(local[:, 1]) <= truck.width_m / 2)
        & (pts[:, 2] >= truck.floor_z_m - 0.3)
        & (pts[:, 2] <= truck.rail_z_m + 3.0)
    )
    if not inside.any():
        return np.full(len(spots), truck.floor_z_m)
    lp, z = local[inside], pts[inside, 2]
    d = np.hypot(lp[None, :, 0] - spots[:, None, 0], lp[None, :, 1] - spots[:, None, 1])
    h = np.where(d <= window_m, z[None, :], -np.inf).max(axis=1)
    return np.where(np.isfinite(h), h, max(float(z.max()), truck.floor_z_m))


def _in_bed(
    truck: TruckBed, base: BasePose, pts_level_xy: FloatArray, margin: float
) -> NDArray[np.bool_]:
    m = level_to_map(base, np.column_stack([pts_level_xy, np.zeros(len(pts_level_xy))]))
    local = truck.pose.to_local(m[:, :2])
    return (np.abs(local[:, 0]) <= truck.length_m / 2 - margin + 1e-9) & (
        np.abs(local[:, 1]) <= truck.width_m / 2 - margin + 1e-9
    )


def _truck_target(
    base: BasePose,
    model: MachineModel,
    pts: FloatArray | None,
    truck: TruckBed,
    rail_margin_m: float,
    margin_m: float,
    step_m: float,
) -> DumpTarget:
    spots = bed_spots(truck, rail_margin_m, step_m)
    heights = bed_load_heights(truck, pts, spots, 0.5 * model.bucket_width_m)
    drops = map_to_level(base, np.column_stack([truck.pose.to_map(spots), heights]))[:, :2]
    pins_xy = _pins_for_drops(model, drops)
    near_end, far_end = _release_span(model, pins_xy)
    inside = _in_bed(truck, base, near_end, rail_margin_m) & _in_bed(
        truck, base, far_end, rail_margin_m
    )
    obstacles = with_fresh_heap(
        obstacle_heights(pts, truck), truck.pose.to_map(spots), model.bucket_heaped_m3
    )
    z_min = np.maximum(
        sweep_clearance_z(model, base, pins_xy, obstacles, margin_m),
        truck.rail_z_m + margin_m - base.z,
    )
    z = np.where(inside, lowest_dump_height(model, pins_xy, z_min), np.nan)
    ok = np.isfinite(z)
    if not ok.any():
        d = math.hypot(*map_to_level(base, np.array([[truck.pose.x, truck.pose.y, 0.0]]))[0, :2])
        why = (
            DUMP_WHY
            if inside.any()
            else (
                f"the load would not land clear of the rails by {rail_margin_m:.2f} m from any spot"
            )
        )
        raise PlanningError(
            f"truck '{truck.truck_id}': no spot of its bed ({d:.1f} m from the "
            f"swing axis, rails at {truck.rail_z_m:.2f} m) is reachable: {why}"
        )
    # lowest load first; among equals the one nearest the bed centre spreads the load evenly
    key = np.lexsort((np.hypot(spots[:, 0], spots[:, 1]), np.round(heights, 2), ~ok))
    i = int(key[0])
    return _target(
        DumpMode.TRUCK,
        base,
        model,
        np.array([*pins_xy[i], z[i]]),
        drops[i],
        pts,
        truck,
        float(heights[i]),
        margin_m,
    )
