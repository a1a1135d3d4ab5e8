"""Forward and closed-form inverse kinematics of the excavator arm.

Joint vector ``q = (swing, boom, stick, bucket)`` in radians (``skills.catalogue`` explains the
angle convention). The bucket *pitch* is the angle of the bucket-pin-to-teeth line above the
horizontal in the swing plane: -pi/2 is teeth straight down, -pi is teeth pointing back at the
machine with the bucket level (curled, nothing leaks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.errors import KinematicsError
from skills.machine_model import JOINTS, MachineModel

FloatArray = NDArray[np.float64]

# Bucket pitches at which the teeth can dig: from curled (-180 deg) to steeply open (-30 deg).
DIG_PITCH_RANGE_RAD = (-math.pi, -math.pi / 6)


@dataclass(frozen=True)
class ArmPoints:
    """Pins and teeth of one arm pose, in ``base_link`` (metres)."""

    boom_foot: FloatArray
    stick_pin: FloatArray
    bucket_pin: FloatArray
    teeth: FloatArray
    pitch_rad: float


def planar_forward(
    model: MachineModel, boom: ArrayLike, stick: ArrayLike, bucket: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Teeth radius, height and pitch in the swing plane (vectorised over the angles)."""
    b = np.asarray(boom, dtype=float)
    s = b + np.asarray(stick, dtype=float)
    p = s + np.asarray(bucket, dtype=float)
    r = (
        model.boom_foot_x_m
        + model.boom_m * np.cos(b)
        + model.stick_m * np.cos(s)
        + model.bucket_m * np.cos(p)
    )
    z = (
        model.boom_foot_z_m
        + model.boom_m * np.sin(b)
        + model.stick_m * np.sin(s)
        + model.bucket_m * np.sin(p)
    )
    return r, z, p


def forward(model: MachineModel, q: ArrayLike) -> ArmPoints:
    """Pins and teeth in ``base_link`` for joint vector ``q``."""
    swing, boom, stick, bucket = (float(v) for v in np.asarray(q, dtype=float))
    c, s_ = math.cos(swing), math.sin(swing)

    def lift(r: float, z: float) -> FloatArray:
        return np.array([r * c, r * s_, z])

    fx, fz = model.boom_foot_x_m, model.boom_foot_z_m
    r1 = fx + model.boom_m * math.cos(boom)
    z1 = fz + model.boom_m * math.sin(boom)
    a2 = boom + stick
    r2 = r1 + model.stick_m * math.cos(a2)
    z2 = z1 + model.stick_m * math.sin(a2)
    pitch = a2 + bucket
    r3 = r2 + model.bucket_m * math.cos(pitch)
    z3 = z2 + model.bucket_m * math.sin(pitch)
    return ArmPoints(lift(fx, fz), lift(r1, z1), lift(r2, z2), lift(r3, z3), pitch)


def planar_inverse(
    model: MachineModel, r: ArrayLike, z: ArrayLike, pitch: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Closed-form IK in the swing plane, vectorised: (boom, stick, bucket, feasible).

    The stick always folds below the boom (negative relative angle), the one configuration an
    excavator has. ``feasible`` is False where the pin circle is out of reach or a joint leaves
    its range.
    """
    r, z, pitch = np.broadcast_arrays(
        np.asarray(r, float), np.asarray(z, float), np.asarray(pitch, float)
    )
    px = r - model.bucket_m * np.cos(pitch) - model.boom_foot_x_m
    pz = z - model.bucket_m * np.sin(pitch) - model.boom_foot_z_m
    l1, l2 = model.boom_m, model.stick_m
    d2 = px * px + pz * pz
    cos_s = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    reach_ok = np.abs(cos_s) <= 1.0
    stick = -np.arccos(np.clip(cos_s, -1.0, 1.0))
    boom = np.arctan2(pz, px) - np.arctan2(l2 * np.sin(stick), l1 + l2 * np.cos(stick))
    bucket = pitch - boom - stick
    bucket = (bucket + np.pi) % (2 * np.pi) - np.pi
    ok = reach_ok.copy()
    for name, angle in (("boom", boom), ("stick", stick), ("bucket", bucket)):
        lim = model.joint(name)
        ok &= (angle >= lim.lo_rad - 1e-9) & (angle <= lim.hi_rad + 1e-9)
    return boom, stick, bucket, ok


def inverse(model: MachineModel, teeth_base: ArrayLike, pitch_rad: float) -> FloatArray:
    """Joint vector that puts the teeth at ``teeth_base`` (x, y, z in base_link) with ``pitch_rad``.

    Raises ``KinematicsError`` naming what is out of reach or out of range.
    """
    x, y, z = (float(v) for v in np.asarray(teeth_base, dtype=float))
    if not all(math.isfinite(v) for v in (x, y, z, pitch_rad)):
        raise KinematicsError(f"IK target must be finite, got ({x}, {y}, {z}), pitch {pitch_rad}")
    swing = math.atan2(y, x)
    r = math.hypot(x, y)
    sw = model.joint("swing")
    if not sw.contains(swing):
        raise KinematicsError(
            f"swing {math.degrees(swing):.1f} deg to reach ({x:.2f}, {y:.2f}) is "
            f"outside [{math.degrees(sw.lo_rad):.0f}, {math.degrees(sw.hi_rad):.0f}] deg"
        )
    boom, stick, bucket, ok = planar_inverse(model, r, z, pitch_rad)
    if not bool(ok):
        _explain_unreachable(model, r, z, pitch_rad, float(boom), float(stick), float(bucket))
    return np.array([swing, float(boom), float(stick), float(bucket)])


def _explain_unreachable(
    model: MachineModel, r: float, z: float, pitch: float, boom: float, stick: float, bucket: float
) -> None:
    px = r - model.bucket_m * math.cos(pitch) - model.boom_foot_x_m
    pz = z - model.bucket_m * math.sin(pitch) - model.boom_foot_z_m
    dist = math.hypot(px, pz)
    if dist > model.boom_m + model.stick_m or dist < abs(model.boom_m - model.stick_m):
        raise KinematicsError(
            f"teeth target r={r:.2f} m, z={z:.2f} m with pitch {math.degrees(pitch):.0f} deg is "
            "out of "
            f"reach: bucket pin {dist:.2f} m from the boom foot, arm spans "
            f"{abs(model.boom_m - model.stick_m):.2f}..{model.boom_m + model.stick_m:.2f} m"
        )
    for name, angle in (("boom", boom), ("stick", stick), ("bucket", bucket)):
        lim = model.joint(name)
        if not lim.contains(angle):
            raise KinematicsError(
                f"teeth target r={r:.2f} m, z={z:.2f} m needs {name} "
                f"{math.degrees(angle):.1f} deg, "
                f"outside [{math.degrees(lim.lo_rad):.0f}, {math.degrees(lim.hi_rad):.0f}] deg"
            )
    raise KinematicsError(
        f"teeth target r={r:.2f} m, z={z:.2f} m is unreachable"
    )  # pragma: no cover


def reachable(
    model: MachineModel,
    r: ArrayLike,
    z: ArrayLike,
    pitch_range: tuple[float, float] = DIG_PITCH_RANGE_RAD,
    n_pitch: int = 37,
) -> NDArray[np.bool_]:
    """Whether the teeth can be at (r, z) with some digging pitch (vectorised over r, z)."""
    r_arr, z_arr = np.broadcast_arrays(np.asarray(r, float), np.asarray(z, float))
    pitches = np.linspace(pitch_range[0], pitch_range[1], n_pitch)
    _, _, _, ok = planar_inverse(model, r_arr[..., None], z_arr[..., None], pitches)
    return np.asarray(ok.any(axis=-1))


def reach_interval(model: MachineModel, z: float, tol_m: float = 1e-3) -> tuple[float, float]:
    """Smallest and largest teeth radius reachable for digging at height ``z`` (m).

    A 0.1 m scan finds the reachable run, then bisection refines both ends to ``tol_m``.
    Memoised on the (frozen) model.
    """
    key = round(z, 9)
    if tol_m == 1e-3 and key in model.reach_cache:
        return model.reach_cache[key]
    result = _reach_interval(model, z, tol_m)
    if tol_m == 1e-3:
        model.reach_cache[key] = result
    return result


def _reach_interval(model: MachineModel, z: float, tol_m: float) -> tuple[float, float]:
    span = model.boom_foot_x_m + model.boom_m + model.stick_m + model.bucket_m
    rs = np.arange(0.0, span + 0.1, 0.1)
    ok = reachable(model, rs, np.full_like(rs, z))
    if not ok.any():
        return (math.inf, -math.inf)
    idx = np.flatnonzero(ok)

    def edge(inside: float, outside: float) -> float:
        while abs(outside - inside) > tol_m:
            mid = 0.5 * (inside + outside)
            if bool(reachable(model, mid, z)):
                inside = mid
            else:
                outside = mid
        return inside

    lo = float(rs[idx[0]]) if idx[0] == 0 else edge(float(rs[idx[0]]), float(rs[idx[0] - 1]))
    hi = edge(float(rs[idx[-1]]), float(rs[idx[-1]] + 0.1))
    return lo, hi


def joint_names() -> tuple[str, ...]:
    return JOINTS


def ready_pose(
    model: MachineModel, clearance_z_m: float
) -> tuple[float, float, float, float] | None:
    """Joints with the bucket curled level at the near edge of the band, ``clearance_z_m`` above
    the ground the machine stands on (over a pile's top, so the first approach starts above the
    material); None when no height near it is reachable."""
    for z in (clearance_z_m, clearance_z_m - 0.5, clearance_z_m + 0.5, 1.0):
        try:
            q = inverse(model, (model.r_min_m, 0.0, z), -math.pi)
        except KinematicsError:  # out of reach at this height: try the next
            continue
        return float(q[0]), float(q[1]), float(q[2]), float(q[3])
    return None
