"""Dig and dump motion primitives (paper section 4.3): joint trajectories for the controllers.

A primitive is a chain of *segments*, each a geometric path ``u in [0, 1] -> q`` (teeth lines and
arcs through the closed-form IK, or straight joint-space moves). ``time_parametrize`` gives every
segment a rest-to-rest trapezoidal profile of its path parameter, so all four joints move in
step (synchronised) and each stays inside its rate and acceleration limits; the result is
sampled at 100 Hz. Targets are planned in the level base frame (``skills.mrsp``) and turned into
``base_link`` with the measured roll and pitch, so a planned cut is level in the map.
``check_trajectory`` verifies limits and terrain clearance before anything is sent.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.errors import KinematicsError, PlanningError
from base.geometry import FloatArray
from skills.catalogue import JOINTS, MachineModel
from skills.kinematics import forward, planar_forward, planar_inverse
from skills.machine_port import BasePose, JointTrajectory
from skills.mrsp import (
    CURLED_PITCH_RAD,
    DigParams,
    DumpTarget,
    base_to_level,
    level_to_base,
    level_to_map,
    swing_elevation_rad,
)

SAMPLE_DT_S = 0.01  # 100 Hz
LIMIT_USE = 0.95  # share of each joint's rate / acceleration limit a plan uses
PathFn = Callable[[FloatArray], FloatArray]  # u (N,) in [0, 1] -> q (N, 4)


@dataclass(frozen=True)
class Segment:
    """One geometric piece of a primitive: a joint path over u in [0, 1]."""

    phase: str
    path: PathFn
    may_cut: bool = False


# -- IK over level-frame teeth paths --------------------------------------------------------------


def ik_level(
    model: MachineModel,
    base: BasePose,
    teeth_level: FloatArray,
    pitch_level: FloatArray,
    swing_ref: float | None = None,
    what: str = "path",
) -> FloatArray:
    """Joints (N, 4) putting the teeth at level-frame points with level-frame pitches.

    Raises ``KinematicsError`` naming the first unreachable point.
    """
    pb = level_to_base(base, np.atleast_2d(teeth_level))
    swing = np.arctan2(pb[:, 1], pb[:, 0])
    if swing_ref is not None:  # the representative nearest the reference, inside the range
        swing = _nearest_swing(model, swing, swing_ref)
    pitch_b = np.asarray(pitch_level, float) - swing_elevation_rad(base, swing)
    boom, stick, bucket, ok = planar_inverse(model, np.hypot(pb[:, 0], pb[:, 1]), pb[:, 2], pitch_b)
    lim = model.joint("swing")
    ok &= (swing >= lim.lo_rad - 1e-9) & (swing <= lim.hi_rad + 1e-9)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        x, y, z = np.atleast_2d(teeth_level)[i]
        raise KinematicsError(
            f"{what}: teeth target ({x:.2f}, {y:.2f}, {z:.2f}) m (level base "
            f"frame) with bucket pitch {math.degrees(float(pitch_b[i])):.0f} deg "
            f"is out of the arm's reach or joint ranges"
        )
    return np.stack([swing, boom, stick, bucket], axis=1)


def _nearest_swing(model: MachineModel, swing: FloatArray, ref: float) -> FloatArray:
    lim = model.joint("swing")
    out = ref + np.remainder(swing - ref + math.pi, 2 * math.pi) - math.pi
    out = np.where(out > lim.hi_rad + 1e-9, out - 2 * math.pi, out)
    return np.where(out < lim.lo_rad - 1e-9, out + 2 * math.pi, out)


def teeth_level(model: MachineModel, base: BasePose, q: ArrayLike) -> tuple[FloatArray, float]:
    """Teeth position (level frame) and level pitch of joint vector ``q``."""
    pts = forward(model, q)
    teeth = base_to_level(base, pts.teeth[None, :])[0]
    pitch = pts.pitch_rad + float(swing_elevation_rad(base, float(np.asarray(q)[0])))
    return teeth, pitch


def cartesian_segment(
    model: MachineModel,
    base: BasePose,
    phase: str,
    teeth_fn: PathFn,
    pitch_fn: PathFn,
    *,
    may_cut: bool,
    swing_ref: float,
) -> Segment:
    """A segment whose teeth follow ``teeth_fn(u)`` (level frame) at pitch ``pitch_fn(u)``."""
    ik_level(
        model,
        base,
        teeth_fn(np.linspace(0, 1, 41)),
        pitch_fn(np.linspace(0, 1, 41)),
        swing_ref,
        phase,
    )  # fail now, with the phase's name, rather than mid-sampling

    def path(u: FloatArray) -> FloatArray:
        return ik_level(model, base, teeth_fn(u), pitch_fn(u), swing_ref, phase)

    return Segment(phase, path, may_cut)


def line_fn(a: ArrayLike, b: ArrayLike) -> PathFn:
    pa, pb = np.asarray(a, float), np.asarray(b, float)
    return lambda u: pa + np.asarray(u, float)[:, None] * (pb - pa)


def ramp_fn(a: float, b: float) -> PathFn:
    return lambda u: a + np.asarray(u, float) * (b - a)


def joint_segment(phase: str, q0: ArrayLike, q1: ArrayLike, *, may_cut: bool = False) -> Segment:
    a, b = np.asarray(q0, float), np.asarray(q1, float)
    return Segment(phase, lambda u: a + np.asarray(u, float)[:, None] * (b - a), may_cut)


# -- time parametrisation -------------------------------------------------------------------------


@dataclass(frozen=True)
class Profile:
    """Rest-to-rest trapezoidal profile of a path parameter from 0 to 1."""

    v_max: float
    a_max: float

    @property
    def t_acc(self) -> float:
        return min(self.v_max / self.a_max, math.sqrt(1.0 / self.a_max))

    @property
    def duration_s(self) -> float:
        ta = self.t_acc
        v = self.a_max * ta
        return 2.0 * ta + max(0.0, 1.0 - v * ta) / v

    def at(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Parameter and its rate at times ``t`` (clipped to the profile)."""
        ta, T, a = self.t_acc, self.duration_s, self.a_max
        v = a * ta
        t = np.clip(t, 0.0, T)
        u = np.where(
            t < ta,
            0.5 * a * t * t,
            np.where(t <= T - ta, 0.5 * v * ta + v * (t - ta), 1.0 - 0.5 * a * (T - t) ** 2),
        )
        du = np.where(t < ta, a * t, np.where(t <= T - ta, v, a * (T - t)))
        return np.clip(u, 0.0, 1.0), du


def segment_profile(
    model: MachineModel, seg: Segment, n: int = 201, speed: float = 1.0
) -> Profile | None:
    """The fastest trapezoid in u that keeps every joint inside its limits; None if it stays put.

    With q' and q'' the path's derivatives, qdot = q' udot and qddot = q' uddot + q'' udot^2, so
    udot <= rate / max|q'| and udot^2 <= accel / (2 max|q''|), uddot <= accel / (2 max|q'|) bound
    every joint everywhere on the segment.
    """
    u = np.linspace(0.0, 1.0, n)
    q = seg.path(u)
    d1 = np.abs(np.gradient(q, u, axis=0)).max(axis=0)
    d2 = np.abs(np.gradient(np.gradient(q, u, axis=0), u, axis=0)).max(axis=0)
    if d1.max() < 1e-9:
        return None
    rate = np.array([model.joint(j).rate_rad_s for j in JOINTS]) * LIMIT_USE * speed
    acc = np.array([model.joint(j).accel_rad_s2 for j in JOINTS]) * LIMIT_USE * speed
    with np.errstate(divide="ignore"):
        v_max = float(np.min(np.where(d1 > 1e-12, rate / d1, np.inf)))
        v_max = min(v_max, float(np.min(np.where(d2 > 1e-12, np.sqrt(acc / (2 * d2)), np.inf))))
        a_max = float(np.min(np.where(d1 > 1e-12, acc / (2 * d1), np.inf)))
    return Profile(v_max, a_max)


def time_parametrize(
    model: MachineModel,
    segments: Sequence[Segment],
    *,
    label: str = "",
    dt_s: float = SAMPLE_DT_S,
    speed: float = 1.0,
) -> JointTrajectory:
    """Sample the chain of segments at ``dt_s``, each rest-to-rest, phases named per segment.

    Consecutive segments of one phase share that phase's sample range. The last sample is the
    end of the last segment exactly.
    """
    if not 0.0 < speed <= 1.0:
        raise PlanningError(f"speed must be in (0, 1], got {speed}")
    profiles = [(s, segment_profile(model, s, speed=speed)) for s in segments]
    moving = [(s, p) for s, p in profiles if p is not None]
    if not moving:
        raise PlanningError(f"{label or 'trajectory'}: nothing moves")
    starts = np.cumsum([0.0] + [p.duration_s for _, p in moving])
    total = float(starts[-1])
    times = np.arange(0.0, total, dt_s)
    times = np.append(times, total) if total - times[-1] > 1e-9 else times
    which = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(moving) - 1)
    pos = np.zeros((len(times), 4))
    vel = np.zeros((len(times), 4))
    cut = np.zeros(len(times), dtype=bool)
    for k, (seg, prof) in enumerate(moving):
        idx = np.flatnonzero(which == k)
        if not len(idx):
            continue
        u, du = prof.at(times[idx] - starts[k])
        pos[idx] = seg.path(u)
        vel[idx] = _path_derivative(seg.path, u) * du[:, None]
        cut[idx] = seg.may_cut
    return JointTrajectory(
        times, pos, vel, _phases([s.phase for s, _ in moving], which), cut, label
    )


def _path_derivative(path: PathFn, u: FloatArray, h: float = 1e-4) -> FloatArray:
    lo, hi = np.clip(u - h, 0.0, 1.0), np.clip(u + h, 0.0, 1.0)
    return (path(hi) - path(lo)) / np.maximum(hi - lo, 1e-12)[:, None]


def _phases(names: list[str], which: NDArray[np.int64]) -> tuple[tuple[str, int, int], ...]:
    out: list[tuple[str, int, int]] = []
    for i, k in enumerate(which.tolist()):
        name = names[k]
        if out and out[-1][0] == name and out[-1][2] == i - 1:
            out[-1] = (name, out[-1][1], i)
        else:
            out.append((name, i, i))
    return tuple(out)


# -- checking -------------------------------------------------------------------------------------

TerrainFn = Callable[[FloatArray], FloatArray]  # map (N, 2) -> ground height (N,)


def check_trajectory(
    model: MachineModel,
    traj: JointTrajectory,
    terrain_height_fn: TerrainFn | None = None,
    *,
    base: BasePose | None = None,
    clearance_m: float = 0.0,
    rate_tol: float = 1.02,
    accel_tol: float = 1.10,
) -> None:
    """Raise ``KinematicsError`` / ``PlanningError`` with the reason if ``traj`` must not be sent.

    Checks: shapes and finiteness, increasing times, every joint inside its range, rate and
    (finite-difference) acceleration limits, and, given the terrain, that the teeth and the
    bucket pin stay ``clearance_m`` above it on every sample not marked ``may_cut``.
    """
    _check_shapes(traj)
    names = traj.label or "trajectory"
    for j, name in enumerate(JOINTS):
        lim = model.joint(name)
        q = traj.positions_rad[:, j]
        bad = (q < lim.lo_rad - 1e-6) | (q > lim.hi_rad + 1e-6)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise KinematicsError(
                f"{names}: {name} {math.degrees(q[i]):.1f} deg at "
                f"t={traj.times_s[i]:.2f} s ({traj.phase_at(i)}) is outside "
                f"[{math.degrees(lim.lo_rad):.0f}, "
                f"{math.degrees(lim.hi_rad):.0f}] deg"
            )
        _check_rate(traj, j, name, lim.rate_rad_s * rate_tol, lim.accel_rad_s2 * accel_tol)
    if terrain_height_fn is not None:
        _check_terrain(model, traj, terrain_height_fn, base, clearance_m)


def _check_shapes(traj: JointTrajectory) -> None:
    t, q, v = traj.times_s, traj.positions_rad, traj.velocities_rad_s
    if q.ndim != 2 or q.shape[1] != 4 or v.shape != q.shape or t.shape != (len(q),) or len(t) < 2:
        raise PlanningError(
            f"trajectory arrays must be times (T,), positions and velocities "
            f"(T, 4) with T >= 2; got {t.shape}, {q.shape}, {v.shape}"
        )
    if not (np.isfinite(t).all() and np.isfinite(q).all() and np.isfinite(v).all()):
        raise PlanningError("trajectory contains NaN or infinite values")
    if abs(t[0]) > 1e-9 or (np.diff(t) <= 0).any():
        raise PlanningError("trajectory times must start at 0 and increase strictly")
    if traj.may_cut is not None and traj.may_cut.shape != t.shape:
        raise PlanningError(f"may_cut must have one flag per sample, got {traj.may_cut.shape}")


def _check_rate(traj: JointTrajectory, j: int, name: str, rate: float, accel: float) -> None:
    t = traj.times_s
    v = traj.velocities_rad_s[:, j]
    fd = np.diff(traj.positions_rad[:, j]) / np.diff(t)
    speed = np.maximum(np.abs(v[1:]), np.abs(fd))
    if (np.abs(v) > rate).any() or (speed > rate).any():
        i = int(np.argmax(np.maximum(np.abs(v[1:]), speed)))
        raise KinematicsError(
            f"{traj.label or 'trajectory'}: {name} moves at "
            f"{math.degrees(float(speed[i])):.1f} deg/s at t={t[i]:.2f} s "
            f"({traj.phase_at(i)}), limit {math.degrees(rate):.1f} deg/s"
        )
    acc = np.abs(np.diff(v) / np.diff(t))
    if (acc > accel).any():
        i = int(np.argmax(acc))
        raise KinematicsError(
            f"{traj.label or 'trajectory'}: {name} accelerates at "
            f"{math.degrees(float(acc[i])):.0f} deg/s^2 at t={t[i]:.2f} s "
            f"({traj.phase_at(i)}), limit {math.degrees(accel):.0f} deg/s^2"
        )


def arm_points_map(
    model: MachineModel, q: FloatArray, base: BasePose | None
) -> tuple[FloatArray, FloatArray]:
    """Teeth and bucket-pin positions (T, 3) in the map (base_link if ``base`` is None)."""
    r, z, p = planar_forward(model, q[:, 1], q[:, 2], q[:, 3])
    c, s = np.cos(q[:, 0]), np.sin(q[:, 0])
    teeth = np.stack([r * c, r * s, z], axis=1)
    rp, zp = r - model.bucket_m * np.cos(p), z - model.bucket_m * np.sin(p)
    pin = np.stack([rp * c, rp * s, zp], axis=1)
    if base is None:
        return teeth, pin
    return (
        level_to_map(base, base_to_level(base, teeth)),
        level_to_map(base, base_to_level(base, pin)),
    )


def _check_terrain(
    model: MachineModel,
    traj: JointTrajectory,
    terrain: TerrainFn,
    base: BasePose | None,
    clearance_m: float,
) -> None:
    cut = traj.may_cut if traj.may_cut is not None else np.zeros(len(traj.times_s), bool)
    idx = np.flatnonzero(~cut)
    if not len(idx):
        return
    teeth, pin = arm_points_map(model, traj.positions_rad[idx], base)
    for label, pts in (("teeth", teeth), ("bucket pin", pin)):
        ground = np.asarray(terrain(pts[:, :2]), float)
        low = np.isfinite(ground) & (pts[:, 2] < ground + clearance_m)
        if low.any():
            k = int(np.flatnonzero(low)[0])
            i = int(idx[k])
            raise PlanningError(
                f"{traj.label or 'trajectory'}: {label} {pts[k, 2]:.2f} m under "
                f"the terrain ({ground[k]:.2f} m) at t={traj.times_s[i]:.2f} s "
                f"in phase '{traj.phase_at(i)}', where it may not cut"
            )


def _pin_frame(
    model: MachineModel, base: BasePose, pin_level: FloatArray
) -> tuple[FloatArray, float, float]:
    pin_b = level_to_base(base, pin_level[None, :])[0]
    sw = math.atan2(pin_b[1], pin_b[0])
    return pin_b, sw, float(swing_elevation_rad(base, sw))


def teeth_for_pin(
    model: MachineModel, base: BasePose, pin_level: FloatArray, pitch_level: float
) -> FloatArray:
    """Teeth (level frame) with the bucket pin at ``pin_level`` and the given level pitch."""
    pin_b, sw, e = _pin_frame(model, base, pin_level)
    th = pitch_level - e
    r = math.hypot(pin_b[0], pin_b[1]) + model.bucket_m * math.cos(th)
    teeth_b = np.array(
        [r * math.cos(sw), r * math.sin(sw), pin_b[2] + model.bucket_m * math.sin(th)]
    )
    return base_to_level(base, teeth_b[None, :])[0]


def bucket_rotation(
    model: MachineModel,
    base: BasePose,
    phase: str,
    pin_level: FloatArray,
    pitch_from: float,
    pitch_to: float,
    *,
    may_cut: bool,
    swing_ref: float,
) -> Segment:
    """Turn the bucket about its pin, held still in ``base_link`` (only the bucket joint moves),
    between two level-frame pitches."""
    pin_b, sw, e = _pin_frame(model, base, pin_level)
    rp = math.hypot(pin_b[0], pin_b[1])
    L = model.bucket_m

    def teeth(u: FloatArray) -> FloatArray:
        th = (pitch_from - e) + np.asarray(u, float) * (pitch_to - pitch_from)
        r = rp + L * np.cos(th)
        tb = np.stack([r * math.cos(sw), r * math.sin(sw), pin_b[2] + L * np.sin(th)], axis=1)
        return base_to_level(base, tb)

    return cartesian_segment(
        model,
        base,
        phase,
        teeth,
        ramp_fn(pitch_from, pitch_to),
        may_cut=may_cut,
        swing_ref=swing_ref,
    )


# -- dig ------------------------------------------------------------------------------------------


def _joints(joints_now: object, model: MachineModel) -> FloatArray:
    """The measured joints as an array, nudged into their ranges (encoder noise can put a joint
    parked at its stop a hair outside it)."""
    q = getattr(joints_now, "position_rad", joints_now)
    arr = np.asarray(q, dtype=float).reshape(-1)
    if arr.shape != (4,) or not np.isfinite(arr).all():
        raise PlanningError(
            f"current joints must be 4 finite angles (swing, boom, stick, bucket), got {q!r}"
        )
    lo = np.array([model.joint(j).lo_rad for j in JOINTS])
    hi = np.array([model.joint(j).hi_rad for j in JOINTS])
    return np.clip(arr, lo, hi)


def _norm_pitch(p: float) -> float:
    """Pitch in [-3pi/2, pi/2): curled (-pi) and open (> 0) keep their usual values."""
    return (p + 1.5 * math.pi) % (2 * math.pi) - 1.5 * math.pi


def _cyl(swing: float, r: float, z: float) -> FloatArray:
    return np.array([r * math.cos(swing), r * math.sin(swing), z])


def transfer_segments(
    model: MachineModel,
    base: BasePose,
    q_now: FloatArray,
    phase: str,
    dest_level: FloatArray,
    dest_pitch: float,
    travel_z: float,
) -> tuple[list[Segment], FloatArray]:
    """Raise the teeth to ``travel_z`` (if lower), then move (cylindrical interpolation of swing,
    radius, height and pitch) to ``dest_level`` at ``travel_z``, descending on the way if the teeth
    started higher; returns the segments and the end joints.

    Where the IK of the current pose does not give back ``q_now`` (or a Cartesian move leaves
    the workspace), the move falls back to a straight joint-space move between its ends.
    """
    teeth, pitch = teeth_level(model, base, q_now)
    pitch = _norm_pitch(pitch)
    swing_now = float(q_now[0])
    segs: list[Segment] = []
    q = q_now
    z_start = max(travel_z, float(teeth[2]))  # higher already: descend on the way
    if travel_z > teeth[2] + 1e-6:
        top = _reachable_above(model, base, teeth, travel_z, pitch, swing_now)
        segs.append(_cartesian_or_joint(model, base, phase, q, teeth, top, pitch, pitch, swing_now))
        q = segs[-1].path(np.array([1.0]))[0]
        teeth = top
    sw0, r0 = math.atan2(teeth[1], teeth[0]), math.hypot(teeth[0], teeth[1])
    sw1 = float(
        _nearest_swing(model, np.array([math.atan2(dest_level[1], dest_level[0])]), swing_now)[0]
    )
    r1 = math.hypot(dest_level[0], dest_level[1])
    sw0 = float(_nearest_swing(model, np.array([sw0]), swing_now)[0])

    def cyl(u: FloatArray) -> FloatArray:
        sw, r = sw0 + u * (sw1 - sw0), r0 + u * (r1 - r0)
        return np.stack(
            [r * np.cos(sw), r * np.sin(sw), z_start + u * (travel_z - z_start)], axis=1
        )

    seg = _try_cartesian(model, base, phase, cyl, ramp_fn(pitch, dest_pitch), swing_now)
    if seg is None or not np.allclose(seg.path(np.array([0.0]))[0], q, atol=1e-5):
        q_end = ik_level(
            model, base, cyl(np.array([1.0])), np.array([dest_pitch]), swing_now, phase
        )[0]
        seg = joint_segment(phase, q, q_end)
    segs.append(seg)
    return segs, seg.path(np.array([1.0]))[0]


def _reachable_above(
    model: MachineModel, base: BasePose, teeth: FloatArray, z: float, pitch: float, swing_ref: float
) -> FloatArray:
    """The point at height ``z`` above ``teeth``, or the nearest radius where the arm reaches
    ``z`` with this pitch (close to the machine the arm cannot lift straight up)."""
    sw = math.atan2(teeth[1], teeth[0])
    r0 = math.hypot(teeth[0], teeth[1])
    rs = r0 + np.concatenate(
        [[0.0], np.repeat(np.arange(0.1, 6.01, 0.1), 2) * np.tile([1.0, -1.0], 60)]
    )
    rs = rs[rs > 0.5]
    pts = np.stack([rs * math.cos(sw), rs * math.sin(sw), np.full_like(rs, z)], axis=1)
    for p in pts:
        try:
            ik_level(model, base, p[None, :], np.array([pitch]), swing_ref)
            return p
        except KinematicsError:
            continue
    raise KinematicsError(
        f"cannot lift the teeth to {z:.2f} m (level base frame) at any radius "
        f"with bucket pitch {math.degrees(pitch):.0f} deg"
    )


def _try_cartesian(
    model: MachineModel,
    base: BasePose,
    phase: str,
    teeth_fn: PathFn,
    pitch_fn: PathFn,
    swing_ref: float,
    may_cut: bool = False,
) -> Segment | None:
    try:
        return cartesian_segment(
            model, base, phase, teeth_fn, pitch_fn, may_cut=may_cut, swing_ref=swing_ref
        )
    except KinematicsError:
        return None


def _cartesian_or_joint(
    model: MachineModel,
    base: BasePose,
    phase: str,
    q_from: FloatArray,
    a: FloatArray,
    b: FloatArray,
    pitch_a: float,
    pitch_b: float,
    swing_ref: float,
) -> Segment:
    seg = _try_cartesian(model, base, phase, line_fn(a, b), ramp_fn(pitch_a, pitch_b), swing_ref)
    if seg is not None and np.allclose(seg.path(np.array([0.0]))[0], q_from, atol=1e-5):
        return seg
    q_end = ik_level(model, base, b[None, :], np.array([pitch_b]), swing_ref, phase)[0]
    return joint_segment(phase, q_from, q_end)


def dig_trajectory(
    model: MachineModel,
    params: DigParams,
    base: BasePose,
    joints_now: object,
    *,
    travel_z_b: float | None = None,
    lift_m: float = 0.5,
    speed: float = 1.0,
) -> JointTrajectory:
    """Approach above the attack point, penetrate, drag, curl level, lift (paper 4.1.2, 4.3).

    The teeth travel at ``travel_z_b`` (level frame; default: the plan's, clear of the region's
    highest point), come down vertically to just above the soil at the attack point, then enter
    it (``may_cut`` from there to the end of the lift). Raises ``KinematicsError`` /
    ``PlanningError`` with the reason when the motion cannot be made.
    """
    q_now = _joints(joints_now, model)
    L = model.bucket_m
    p0, p1, p2, _, _ = params.knots_sz(L)
    sw = params.swing_rad
    clear = params.clear_z_b if math.isfinite(params.clear_z_b) else p0[1] + 0.5
    clear = max(clear, p0[1])
    travel = max(clear, params.travel_z_b if travel_z_b is None else travel_z_b)
    segs, q = transfer_segments(
        model, base, q_now, "approach", _cyl(sw, p0[0], travel), params.attack_pitch_rad, travel
    )
    swing_ref = float(q[0])

    def cart(phase: str, teeth_fn: PathFn, pitch_fn: PathFn, cut: bool) -> None:
        segs.append(
            cartesian_segment(
                model, base, phase, teeth_fn, pitch_fn, may_cut=cut, swing_ref=swing_ref
            )
        )

    ap = params.attack_pitch_rad
    dp = params.drag_pitch_rad
    if travel > clear + 1e-6:
        cart(
            "approach",
            line_fn(_cyl(sw, p0[0], travel), _cyl(sw, p0[0], clear)),
            ramp_fn(ap, ap),
            False,
        )
    if clear > p0[1] + 1e-6:
        cart("penetrate", line_fn(_cyl(sw, p0[0], clear), _cyl(sw, *p0)), ramp_fn(ap, ap), True)
    cart("penetrate", line_fn(_cyl(sw, *p0), _cyl(sw, *p1)), ramp_fn(ap, dp), True)
    cart("drag", line_fn(_cyl(sw, *p1), _cyl(sw, *p2)), ramp_fn(dp, dp), True)

    q_drag = segs[-1].path(np.array([1.0]))[0]
    pin_l = base_to_level(base, forward(model, q_drag).bucket_pin[None, :])[0]
    curl = bucket_rotation(
        model, base, "curl", pin_l, dp, CURLED_PITCH_RAD, may_cut=True, swing_ref=swing_ref
    )
    segs.append(curl)
    end = teeth_level(model, base, curl.path(np.array([1.0]))[0])[0]
    top = np.array([end[0], end[1], max(clear, end[2]) + lift_m])
    cart("lift", line_fn(end, top), ramp_fn(CURLED_PITCH_RAD, CURLED_PITCH_RAD), True)
    traj = time_parametrize(model, segs, label="dig", speed=speed)
    check_trajectory(model, traj)
    return traj


# -- dump -----------------------------------------------------------------------------------------


def dump_trajectory(
    model: MachineModel,
    target: DumpTarget,
    base: BasePose,
    joints_now: object,
    *,
    clearance_z_m: float | None = None,
    return_swing_rad: float | None = None,
    speed: float = 1.0,
) -> JointTrajectory:
    """Lift to the clearance, swing to the target, open the bucket, swing back (paper 4.3).

    The bucket stays curled level (the load cannot leak) until it opens with its pin fixed at the
    target. The clearance (map z for teeth and pin while swinging) is the larger of
    ``clearance_z_m`` and the target's own (rails and what the points showed). The return
    swing goes back to ``return_swing_rad`` (default: where the dump started) at the clearance,
    after the bucket has closed again over the bed (the reverse of the opening).
    """
    q_now = _joints(joints_now, model)
    clear = max(target.clearance_z_m, clearance_z_m if clearance_z_m is not None else -math.inf)
    clear_b = clear - base.z
    swing0 = float(q_now[0])
    pin = np.array([target.x_b, target.y_b, target.z_b])
    curled_teeth = teeth_for_pin(model, base, pin, CURLED_PITCH_RAD)
    travel = max(clear_b, target.z_b)
    above = np.array([curled_teeth[0], curled_teeth[1], travel])
    segs, q = transfer_segments(model, base, q_now, "lift", above, CURLED_PITCH_RAD, travel)
    # the transfer's first part lifts, the rest swings
    if len(segs) == 2:
        segs[1] = Segment("swing", segs[1].path, False)
    else:
        segs[0] = Segment("swing", segs[0].path, False)
    swing_ref = float(q[0])
    up = teeth_level(model, base, q)[0]
    if up[2] > target.z_b + 1e-6:
        segs.append(
            cartesian_segment(
                model,
                base,
                "swing",
                line_fn(up, curled_teeth),
                ramp_fn(CURLED_PITCH_RAD, CURLED_PITCH_RAD),
                may_cut=False,
                swing_ref=swing_ref,
            )
        )

    segs_open = bucket_rotation(
        model,
        base,
        "open",
        pin,
        CURLED_PITCH_RAD,
        target.open_pitch_rad,
        may_cut=False,
        swing_ref=swing_ref,
    )
    segs.append(segs_open)
    if target.truck_id is not None:
        # back the same way (pin fixed) so the teeth stay clear of the rails, then swing back
        segs.append(Segment("return", lambda u: segs_open.path(1.0 - np.asarray(u, float)), False))
        q_back = segs_open.path(np.array([0.0]))[0]
    else:  # no rails over a spoil heap: the bucket curls on the way back
        q_back = segs_open.path(np.array([1.0]))[0]
    back = swing0 if return_swing_rad is None else return_swing_rad
    segs += transfer_segments(
        model,
        base,
        q_back,
        "return",
        _cyl(back, target.radius_m - model.bucket_m, travel),
        CURLED_PITCH_RAD,
        travel,
    )[0]
    traj = time_parametrize(model, segs, label="dump", speed=speed)
    check_trajectory(model, traj)
    return traj
