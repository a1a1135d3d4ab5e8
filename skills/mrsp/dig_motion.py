"""The dig motion D = [x_b, y_b, z_b, p_d, p_l, d_l, tilt] (paper 4.1.2) and its teeth path.

From the attack point P0 the teeth penetrate ``p_l`` towards the base and ``p_d`` down, drag
``d_l`` towards the base, then curl about the bucket pin until the pin-to-teeth line is level.
Knots and profiles are in the swing plane (s, z); see ``skills.mrsp.frames``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from base.geometry import FloatArray
from skills.catalogue import MachineModel

# Bucket pitch (map frame, pin->teeth above horizontal) while the teeth enter the soil, while
# they drag towards the base, and curled level at the end so nothing leaks (paper 4.1.2).
ATTACK_PITCH_RAD = math.radians(-100.0)
DRAG_PITCH_RAD = math.radians(-120.0)
CURLED_PITCH_RAD = -math.pi
MAX_TILT_RAD = math.radians(30.0)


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
