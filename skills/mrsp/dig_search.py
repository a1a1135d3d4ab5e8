"""The search for dig parameters along one attack line (paper 4.1.2).

A grid over the attack height z0, penetration depth p_d and length p_l and tilt, times drag
lengths; per grid combination the drag length where the predicted volume crosses the target is
interpolated, and the candidate that fills the bucket while cutting lowest under the highest
point (then with the shortest path) wins, once its whole teeth path is checked reachable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from base.errors import PlanningError
from base.geometry import FloatArray
from skills.catalogue import MachineModel
from skills.kinematics import planar_inverse
from skills.machine_port import BasePose
from skills.mrsp.attack import AttackPoint
from skills.mrsp.dig_motion import (
    ATTACK_PITCH_RAD,
    CURLED_PITCH_RAD,
    DRAG_PITCH_RAD,
    MAX_TILT_RAD,
    DigParams,
    cut_depth_profile,
    dig_knots,
    dig_pitch_along,
)
from skills.mrsp.frames import level_to_base, swing_elevation_rad
from skills.mrsp.strip import StripTerrain

N_DRAG = 8  # drag-length fractions on the grid
APPROACH_CLEARANCE_M = 0.3


@dataclass(frozen=True)
class DigLimits:
    """Bounds of the dig-parameter search (metres, radians)."""

    floor_z_b: float  # teeth never below this level height
    s_min_m: float  # drag end no closer to the swing axis than this
    max_cut_depth_m: float  # teeth no deeper than this below the estimated surface
    max_penetration_m: float


@dataclass(frozen=True, eq=False)
class Candidates:
    """Scored candidate digs, one per array element."""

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
    def concat(a: Candidates, b: Candidates) -> Candidates:
        def cat(f: str) -> FloatArray:
            return np.concatenate([getattr(a, f), getattr(b, f)])

        return Candidates(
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


@dataclass(frozen=True, eq=False)
class LineSearch:
    """The dig search on one attack line: its strip of terrain, the attack radius ``r0`` the arm
    reaches, the limits and the target volume."""

    strip: StripTerrain
    model: MachineModel
    base: BasePose
    ap: AttackPoint
    r0: float
    limits: DigLimits
    target_m3: float

    def best(self, tol: float) -> DigParams:
        """The best dig on this line (volume within ``tol`` of the target, else the closest)."""
        return self.choose(self.candidates(), tol)

    def candidates(self) -> Candidates:
        """A grid over (z0, p_d, p_l, tilt) x drag-length fractions, then, per grid combination,
        the drag length where the volume crosses the target, interpolated between fractions."""
        fracs = np.linspace(0.1, 1.0, N_DRAG)
        g = np.meshgrid(*self._grid_axes(), fracs, indexing="ij")
        grid = self.evaluate(*(a.ravel() for a in g))
        vol = grid.volume.reshape(-1, N_DRAG)
        above = vol >= self.target_m3
        first = np.where(above.any(axis=1), above.argmax(axis=1), N_DRAG - 1)
        lo = np.maximum(first - 1, 0)
        rows = np.arange(len(vol))
        v0, v1 = vol[rows, lo], vol[rows, first]
        gap = np.maximum(v1 - v0, 1e-12)
        t = np.where(v1 - v0 > 1e-12, np.clip((self.target_m3 - v0) / gap, 0, 1), 1)
        frac = fracs[lo] + t * (fracs[first] - fracs[lo])
        z0c, p_dc, p_lc, tiltc = (a[..., 0].ravel() for a in g[:4])
        return Candidates.concat(grid, self.evaluate(z0c, p_dc, p_lc, tiltc, frac))

    def _grid_axes(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The grid's z0, p_d, p_l and tilt values."""
        strip, ap, floor = self.strip, self.ap, self.limits.floor_z_b
        near = np.abs(strip.s - self.r0) <= strip.resolution_m
        surf0 = float(np.max(strip.top[near], initial=-np.inf))  # the crest across the bucket
        top = max(surf0, ap.z_b, floor)
        z0s = np.unique(np.concatenate([[max(ap.z_b, floor)], np.linspace(floor, top, 6)]))
        tilt_surf = surface_tilt(strip, self.limits.s_min_m, self.r0)
        tilts = np.unique(np.round([0.0, tilt_surf, tilt_surf / 2.0], 4))
        p_ds = np.linspace(0.0, self.limits.max_penetration_m, 5)
        p_ls = np.array([0.25, 0.5]) * self.model.bucket_m
        return z0s, p_ds, p_ls, tilts

    def evaluate(
        self, z0: FloatArray, p_d: FloatArray, p_l: FloatArray, tilt: FloatArray, frac: FloatArray
    ) -> Candidates:
        """Volume, limits and cut height under the highest point of each candidate dig."""
        bucket_m, strip, limits = self.model.bucket_m, self.strip, self.limits
        r = np.full_like(z0, self.r0)
        p1 = dig_knots(r, z0, p_d, p_l, np.zeros_like(z0), tilt, bucket_m, DRAG_PITCH_RAD)[1]
        avail = np.maximum(p1[:, 0] - limits.s_min_m, 0.0) / np.cos(tilt)
        d_l = np.maximum(frac * avail, 0.05)
        knots = dig_knots(r, z0, p_d, p_l, d_l, tilt, bucket_m, DRAG_PITCH_RAD)
        res = strip.resolution_m
        s_path_lo, s_path_hi = knots[4][:, 0:1], knots[0][:, 0:1]
        sk = strip.s[None, :]
        cover = np.clip(
            (np.minimum(sk + res / 2, s_path_hi) - np.maximum(sk - res / 2, s_path_lo)) / res,
            0.0,
            1.0,
        )
        z_cut = cut_depth_profile(knots, np.clip(sk, s_path_lo, s_path_hi), bucket_m)
        volume = strip.volumes(z_cut, cover)
        ok = self.feasible(knots, z_cut, cover)
        k_peak = int(np.argmin(np.abs(strip.s - self.ap.highest_radius_m)))  # the peak's column
        z_peak = np.where(cover[:, k_peak] > 0, z_cut[:, k_peak], np.inf)
        return Candidates(z0, p_d, p_l, d_l, tilt, volume, z_peak, ok, self.r0)

    def feasible(
        self, knots: FloatArray, z_cut: FloatArray, cover: FloatArray
    ) -> NDArray[np.bool_]:
        """Which candidates keep to the floor, the near limit, the cut depth and the arm."""
        p0, p1, p2, _, end = knots
        limits = self.limits
        ok = np.minimum(p1[:, 1], p2[:, 1]) >= limits.floor_z_b - 1e-9
        ok &= p2[:, 0] >= limits.s_min_m - 1e-9
        surf = self.strip.top[None, :]  # the highest cell across the bucket: the deepest cut
        depth = np.where((cover > 0) & np.isfinite(z_cut), surf - z_cut, 0.0)
        ok &= depth.max(axis=1) <= limits.max_cut_depth_m + 1e-9
        for pt, pitch in (
            (p0, ATTACK_PITCH_RAD),
            (p1, DRAG_PITCH_RAD),
            (p2, DRAG_PITCH_RAD),
            (end, CURLED_PITCH_RAD),
        ):
            ok &= planar_inverse(self.model, pt[:, 0], pt[:, 1], pitch)[3]
        return ok

    def choose(self, c: Candidates, tol: float) -> DigParams:
        """The best feasible candidate whose whole teeth path the arm reaches."""
        self._check_any(c)
        err = np.abs(c.volume - self.target_m3) / self.target_m3
        good = c.ok & (err <= tol)
        if good.any():  # a full bucket: cut lowest under the highest point, then the shortest path
            key = np.lexsort((c.p_l + c.d_l, np.round(c.z_at_peak, 2), ~good))
        else:  # less than a bucket left on this line (or only over-full digs): closest
            key = np.lexsort((c.p_l + c.d_l, np.where(c.ok, err, np.inf)))
        for i in key[:25]:
            if not c.ok[i]:
                break
            params = self.params(c, int(i))
            if path_reachable(params, self.model, self.base):
                return params
        raise PlanningError(
            f"the best digs from the attack point at {c.r0:.2f} m leave the arm's "
            f"reach part-way (checked the whole teeth path)"
        )

    def _check_any(self, c: Candidates) -> None:
        """Raise when no candidate is feasible, or when nothing lies above the floor."""
        limits = self.limits
        if not c.ok.any():
            raise PlanningError(
                f"no dig from the attack point at {c.r0:.2f} m stays within the "
                f"joint, reach and depth limits (floor {limits.floor_z_b:.2f} m, "
                f"drag end >= {limits.s_min_m:.2f} m)"
            )
        best_v = float(c.volume[c.ok].max())
        peak_z_b = self.ap.highest_m - (self.ap.z_map - self.ap.z_b)
        # (a sliver above the floor is still dug: the end condition may be waiting for it)
        if best_v < 0.02 * self.model.bucket_heaped_m3 and peak_z_b <= limits.floor_z_b + 0.01:
            raise PlanningError(
                f"nothing to dig along the attack line: at most {best_v:.3f} m^3 "
                f"lies above the floor {limits.floor_z_b + self.base.z:.2f} m within reach"
            )

    def params(self, c: Candidates, i: int) -> DigParams:
        """Candidate ``i`` as dig parameters, with its approach and travel clearances."""
        ap, model, strip = self.ap, self.model, self.strip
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
            floor_z_b=self.limits.floor_z_b,
            clear_z_b=clear,
            travel_z_b=travel,
            candidates=len(c.z0),
        )


def surface_tilt(strip: StripTerrain, s_from: float, s_to: float) -> float:
    """Tilt that follows the surface between ``s_from`` and ``s_to`` (rising towards the base)."""
    m = (strip.s >= s_from) & (strip.s <= s_to) & np.isfinite(strip.surface)
    if m.sum() < 3:
        return 0.0
    slope = np.polyfit(strip.s[m], strip.surface[m], 1)[0]
    return float(np.clip(math.atan(-slope), -MAX_TILT_RAD, MAX_TILT_RAD))


def path_reachable(params: DigParams, model: MachineModel, base: BasePose) -> bool:
    """Whether the arm reaches every sample of the teeth path at its pitch, on the tilted base."""
    path = params.teeth_path_level(model.bucket_m, step_m=0.1)
    pitch = dig_pitch_along(params, model, path)
    pb = level_to_base(base, path)
    sw = np.arctan2(pb[:, 1], pb[:, 0])
    r = np.hypot(pb[:, 0], pb[:, 1])
    _, _, _, ok = planar_inverse(model, r, pb[:, 2], pitch - swing_elevation_rad(base, sw))
    return bool(ok.all())
