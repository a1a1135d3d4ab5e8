"""Unicycle-model MPC (the paper's references 14 and 15) and the base path tracker built on it.

The tracking error is expressed in the frame of the reference pose, (along, lateral, heading),
and its dynamics are linearised about the reference speeds (v_r, w_r) of each horizon step:

    e_along'   =  w_r e_lateral + dv
    e_lateral' = -w_r e_along   + v_r e_heading
    e_heading' =  dw

discretised with a forward Euler step. The problem is built once in cvxpy with the reference
speeds, speed bounds, initial error and previous command as ``Parameter`` objects; it is DPP, so
each step only copies new parameter values and OSQP re-solves warm from the last solution.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from base.errors import InputError
from base.geometry import Pose2D, wrap_angle
from skills.catalogue import MachineModel
from skills.machine_port import TrackCommand

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MPCLimits:
    """Speed and turn-rate limits of the base, and the soft acceleration limits."""

    v_max_m_s: float
    omega_max_rad_s: float
    accel_m_s2: float = 0.5
    omega_accel_rad_s2: float = 1.0

    @classmethod
    def from_model(cls, model: MachineModel) -> MPCLimits:
        return cls(model.travel_speed_m_s, model.turn_rate_rad_s)


@dataclass(frozen=True)
class MPCWeights:
    along: float = 4.0
    lateral: float = 30.0
    heading: float = 15.0
    terminal: float = 4.0  # multiplies the state weights at the last step
    speed: float = 0.2  # on dv, the deviation from the reference speed
    turn: float = 0.5  # on dw
    accel: float = 2.0  # on successive speed changes (and from the last command)
    turn_accel: float = 1.0


def as_limits(model_or_limits: MachineModel | MPCLimits) -> MPCLimits:
    if isinstance(model_or_limits, MPCLimits):
        return model_or_limits
    return MPCLimits.from_model(model_or_limits)


class UnicycleMPC:
    """A linear time-varying MPC for a unicycle base, built once and re-solved per step."""

    def __init__(
        self,
        model_or_limits: MachineModel | MPCLimits,
        horizon: int = 20,
        dt_s: float = 0.1,
        weights: MPCWeights | None = None,
        solver_options: dict[str, Any] | None = None,
    ) -> None:
        import cvxpy as cp

        if horizon < 2 or not dt_s > 0.0:
            raise InputError(
                f"horizon {horizon}, dt {dt_s} s",
                field="horizon",
                valid="horizon >= 2 and dt_s > 0",
            )
        self.limits = as_limits(model_or_limits)
        self.horizon, self.dt_s = horizon, dt_s
        self.weights = weights or MPCWeights()
        self.solver_options = {
            "eps_abs": 1e-4,
            "eps_rel": 1e-4,
            "max_iter": 4000,
            "polishing": False,
            **(solver_options or {}),
        }
        self._cp = cp
        self._build(cp)
        self._warm_up()

    def _build(self, cp: Any) -> None:
        H, dt, w, lim = self.horizon, self.dt_s, self.weights, self.limits
        self.p_e0 = cp.Parameter(3, name="e0")
        self.p_vr = cp.Parameter(H, name="v_ref")
        self.p_wr = cp.Parameter(H, name="omega_ref")
        self.p_vlo = cp.Parameter(H, name="v_lo")
        self.p_vhi = cp.Parameter(H, name="v_hi")
        self.p_uprev = cp.Parameter(2, name="u_prev")
        e1, e2, e3 = cp.Variable(H + 1), cp.Variable(H + 1), cp.Variable(H + 1)
        dv, dw = cp.Variable(H), cp.Variable(H)
        v, om = self.p_vr + dv, self.p_wr + dw
        cons = [
            e1[0] == self.p_e0[0],
            e2[0] == self.p_e0[1],
            e3[0] == self.p_e0[2],
            e1[1:] == e1[:-1] + dt * cp.multiply(self.p_wr, e2[:-1]) + dt * dv,
            e2[1:]
            == e2[:-1]
            - dt * cp.multiply(self.p_wr, e1[:-1])
            + dt * cp.multiply(self.p_vr, e3[:-1]),
            e3[1:] == e3[:-1] + dt * dw,
            v >= self.p_vlo,
            v <= self.p_vhi,
            om >= -lim.omega_max_rad_s,
            om <= lim.omega_max_rad_s,
        ]
        stage = np.ones(H)
        stage[-1] = w.terminal
        cost = (
            w.along * cp.sum(cp.multiply(stage, cp.square(e1[1:])))
            + w.lateral * cp.sum(cp.multiply(stage, cp.square(e2[1:])))
            + w.heading * cp.sum(cp.multiply(stage, cp.square(e3[1:])))
            + w.speed * cp.sum_squares(dv)
            + w.turn * cp.sum_squares(dw)
            + w.accel * (cp.sum_squares(cp.diff(v)) + cp.square(v[0] - self.p_uprev[0]))
            + w.turn_accel * (cp.sum_squares(cp.diff(om)) + cp.square(om[0] - self.p_uprev[1]))
        )
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise AssertionError("the MPC problem must be DPP so steps only change data")
        self._v, self._om, self._e = v, om, (e1, e2, e3)

    def _warm_up(self) -> None:
        """Solve once at rest so the DPP compilation (tens of ms) happens here, not at 10 Hz."""
        still = np.zeros((self.horizon + 1, 3))
        self.solve((0.0, 0.0, 0.0), still)

    def solve(
        self,
        state: Pose2D | ArrayLike,
        reference: ArrayLike,
        *,
        v_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        u_prev: tuple[float, float] = (0.0, 0.0),
    ) -> tuple[float, float, dict[str, Any]]:
        """Command (v, omega) that tracks ``reference`` (H+1, 3) poses spaced ``dt_s`` apart.

        Reference speeds come from the poses (signed: negative along a reverse stretch).
        ``v_bounds`` (lo, hi) per step default to [0, v_max] forward, [-v_max, 0] in reverse and
        [-v_max, v_max] where the reference stands still.
        """
        ref = np.asarray(reference, dtype=float)
        if ref.shape != (self.horizon + 1, 3):
            raise InputError(
                f"reference has shape {ref.shape}",
                field="reference",
                valid=f"({self.horizon + 1}, 3) poses",
            )
        x, y, h = _pose_tuple(state)
        vr, wr = reference_speeds(ref, self.dt_s)
        lo, hi = v_bounds if v_bounds is not None else self.default_bounds(vr)
        c, s = math.cos(ref[0, 2]), math.sin(ref[0, 2])
        dx, dy = x - ref[0, 0], y - ref[0, 1]
        self.p_e0.value = np.array([c * dx + s * dy, -s * dx + c * dy, wrap_angle(h - ref[0, 2])])
        self.p_vr.value, self.p_wr.value = vr, wr
        self.p_vlo.value = np.broadcast_to(np.asarray(lo, dtype=float), (self.horizon,)).copy()
        self.p_vhi.value = np.broadcast_to(np.asarray(hi, dtype=float), (self.horizon,)).copy()
        self.p_uprev.value = np.asarray(u_prev, dtype=float)
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=self._cp.OSQP, warm_start=True, **self.solver_options)
            status = self.problem.status
        except self._cp.error.SolverError as exc:
            status = f"solver error: {exc}"
        solve_s = time.perf_counter() - t0
        ok = status in ("optimal", "optimal_inaccurate") and self._v.value is not None
        info: dict[str, Any] = {
            "status": status,
            "ok": ok,
            "solve_s": solve_s,
            "error": self.p_e0.value.copy(),
        }
        if not ok:
            return 0.0, 0.0, info
        v = float(np.clip(self._v.value[0], -self.limits.v_max_m_s, self.limits.v_max_m_s))
        om = float(
            np.clip(self._om.value[0], -self.limits.omega_max_rad_s, self.limits.omega_max_rad_s)
        )
        info["cost"] = float(self.problem.value)
        info["iterations"] = getattr(self.problem.solver_stats, "num_iters", None)
        return v, om, info

    def default_bounds(self, v_ref: FloatArray) -> tuple[FloatArray, FloatArray]:
        vmax = self.limits.v_max_m_s
        lo = np.where(v_ref > 1e-6, 0.0, -vmax)
        hi = np.where(v_ref < -1e-6, 0.0, vmax)
        return lo, hi


def reference_speeds(ref: FloatArray, dt_s: float) -> tuple[FloatArray, FloatArray]:
    """Signed speed (along the heading) and turn rate between consecutive reference poses."""
    d = np.diff(ref[:, :2], axis=0)
    vr = (d[:, 0] * np.cos(ref[:-1, 2]) + d[:, 1] * np.sin(ref[:-1, 2])) / dt_s
    wr = np.angle(np.exp(1j * np.diff(ref[:, 2]))) / dt_s
    return vr, wr


def _pose_tuple(state: Pose2D | ArrayLike) -> tuple[float, float, float]:
    if isinstance(state, Pose2D):
        return state.x, state.y, state.heading_rad
    x, y, h = (float(v) for v in np.asarray(state, dtype=float)[:3])
    return x, y, h


# -- the base path tracker -------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Segment:
    """A stretch of a path driven in one direction, between cusps."""

    poses: FloatArray  # (n, 3), headings unwrapped along the stretch
    s_m: FloatArray  # (n,) arc length from the stretch's start
    reverse: bool
    v_cap_m_s: FloatArray  # (n,) speed allowed by the turn-rate limit
    offset_m: float  # arc length of the path before this stretch

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def end(self) -> FloatArray:
        return self.poses[-1]

    def at(self, s: ArrayLike) -> FloatArray:
        """Poses (..., 3) at arc lengths ``s`` (clamped to the stretch)."""
        q = np.clip(np.asarray(s, dtype=float), 0.0, self.length_m)
        return np.stack([np.interp(q, self.s_m, self.poses[:, i]) for i in range(3)], axis=-1)

    def project(
        self, x: float, y: float, s_hint: float, behind_m: float = 1.0, ahead_m: float = 4.0
    ) -> tuple[float, float]:
        """(arc length, distance) of the closest point near ``s_hint`` on the stretch."""
        lo = max(0, int(np.searchsorted(self.s_m, s_hint - behind_m)) - 1)
        hi = min(len(self.s_m), int(np.searchsorted(self.s_m, s_hint + ahead_m)) + 2)
        p = self.poses[lo:hi, :2]
        if len(p) < 2:
            return float(self.s_m[lo]), float(math.hypot(x - p[0, 0], y - p[0, 1]))
        d = np.diff(p, axis=0)
        seg2 = np.maximum((d * d).sum(axis=1), 1e-12)
        t = np.clip(((x - p[:-1, 0]) * d[:, 0] + (y - p[:-1, 1]) * d[:, 1]) / seg2, 0.0, 1.0)
        cx, cy = p[:-1, 0] + t * d[:, 0], p[:-1, 1] + t * d[:, 1]
        dist = np.hypot(x - cx, y - cy)
        j = int(np.argmin(dist))
        s = self.s_m[lo + j] + t[j] * (self.s_m[lo + j + 1] - self.s_m[lo + j])
        return float(s), float(dist[j])


def split_at_cusps(path: Any, omega_max_rad_s: float) -> list[_Segment]:
    """The stretches of a ``BasePath`` between changes of driving direction."""
    poses = np.asarray(path.poses, dtype=float)
    rev = np.asarray(path.reverse, dtype=bool)
    cuts = [0, *(np.flatnonzero(rev[1:] != rev[:-1]) + 0).tolist(), len(poses) - 1]
    cuts = sorted(set(cuts))
    out, offset = [], 0.0
    for a, b in itertools.pairwise(cuts):
        p = poses[a : b + 1].copy()
        p[:, 2] = np.unwrap(p[:, 2])
        ds = np.hypot(*np.diff(p[:, :2], axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(ds)])
        kappa = np.abs(np.diff(p[:, 2])) / np.maximum(ds, 1e-6)
        kappa = np.maximum(np.concatenate([kappa[:1], kappa]), np.concatenate([kappa, kappa[-1:]]))
        v_cap = 0.8 * omega_max_rad_s / np.maximum(kappa, 1e-6)
        out.append(_Segment(p, s, bool(rev[min(a + 1, b)]), v_cap, offset))
        offset += float(s[-1])
    if not out:  # a single pose
        p = poses[:1].copy()
        out.append(_Segment(p, np.zeros(1), False, np.full(1, np.inf), 0.0))
    return out


class MPCTracker:
    """``BaseTracker`` that follows a ``BasePath`` with ``UnicycleMPC`` at ``dt_s`` (10 Hz).

    The reference is re-anchored every step at the machine's projection on the current stretch
    and runs ahead along it at a speed profile: the path's speed limit, the turn-rate limit on
    curves, and a braking ramp to a stop at each cusp and at the goal. At a cusp the tracker waits
    for the machine to stop near it, then takes the next stretch. It reports ``done`` once the
    machine stands within the path's goal tolerances, and ``failure`` when it strays more than
    ``max_cross_track_m`` or ``max_heading_error_rad`` off the path, when no progress is made
    for ``stall_timeout_s``, or when the solver fails three steps in a row.
    """

    def __init__(
        self,
        model_or_limits: MachineModel | MPCLimits,
        *,
        horizon: int = 20,
        dt_s: float = 0.1,
        weights: MPCWeights | None = None,
        decel_m_s2: float = 0.15,
        creep_m_s: float = 0.04,
        max_cross_track_m: float = 1.5,
        max_heading_error_rad: float = math.radians(60),
        stall_timeout_s: float = 10.0,
        cusp_tolerance_m: float = 0.3,
        stop_speed_m_s: float = 0.03,
    ) -> None:
        self.mpc = UnicycleMPC(model_or_limits, horizon, dt_s, weights)
        self.limits = self.mpc.limits
        self.dt_s = dt_s
        self.decel_m_s2, self.creep_m_s = decel_m_s2, creep_m_s
        self.max_cross_track_m = max_cross_track_m
        self.max_heading_error_rad = max_heading_error_rad
        self.stall_timeout_s = stall_timeout_s
        self.cusp_tolerance_m = cusp_tolerance_m
        self.stop_speed_m_s = stop_speed_m_s
        self.solve_times_s: list[float] = []
        self.path: Any = None

    def reset(self, path: Any) -> None:
        self.path = path
        self.segments = split_at_cusps(path, self.limits.omega_max_rad_s)
        self.index, self.s_m = 0, 0.0
        self.total_m = self.segments[-1].offset_m + self.segments[-1].length_m
        self.speed_m_s = min(float(path.speed_limit_m_s), self.limits.v_max_m_s)
        self.best_remaining: float = math.inf
        self.t_best: float | None = None
        self.solver_failures = 0
        self.finished = False
        self.solve_times_s = []

    def command(self, pose: Pose2D, v_m_s: float, omega_rad_s: float, t_s: float) -> Any:
        if self.path is None:
            return TrackCommand(0.0, 0.0, failure="tracker has no path: call reset(path) first")
        if self.finished:
            return TrackCommand(0.0, 0.0, done=True)
        seg = self._advance(pose, v_m_s)
        s_proj, cross = seg.project(pose.x, pose.y, self.s_m)
        self.s_m = max(self.s_m, s_proj)
        ref_here = seg.at(self.s_m)
        heading_err = wrap_angle(pose.heading_rad - float(ref_here[2]))
        failure = self._failure(cross, heading_err, pose, seg, t_s)
        if failure:
            return TrackCommand(0.0, 0.0, failure=failure)
        if self._at_goal(pose, v_m_s, seg):
            self.finished = True
            return TrackCommand(0.0, 0.0, done=True)
        v, om, info = self.mpc.solve(pose, self._reference(seg), u_prev=(v_m_s, omega_rad_s))
        self.solve_times_s.append(info["solve_s"])
        if not info["ok"]:
            self.solver_failures += 1
            if self.solver_failures >= 3:
                return TrackCommand(
                    0.0, 0.0, failure=f"MPC solver failed 3 steps in a row ({info['status']})"
                )
            return TrackCommand(0.0, 0.0)
        self.solver_failures = 0
        return TrackCommand(v, om)

    # -- steps -----------------------------------------------------------------------------

    def _advance(self, pose: Pose2D, v_m_s: float) -> _Segment:
        """Take the next stretch once the machine stands at the current one's cusp."""
        seg = self.segments[self.index]
        while self.index < len(self.segments) - 1:
            end = seg.end
            near = math.hypot(pose.x - end[0], pose.y - end[1]) <= self.cusp_tolerance_m
            if not (
                near
                and abs(v_m_s) <= self.stop_speed_m_s * 2.0
                and self.s_m >= seg.length_m - self.cusp_tolerance_m
            ):
                break
            self.index += 1
            self.s_m = 0.0
            seg = self.segments[self.index]
        return seg

    def _at_goal(self, pose: Pose2D, v_m_s: float, seg: _Segment) -> bool:
        if self.index < len(self.segments) - 1:
            return False
        goal = seg.end
        dist = math.hypot(pose.x - goal[0], pose.y - goal[1])
        dh = abs(wrap_angle(pose.heading_rad - float(goal[2])))
        return (
            dist <= self.path.goal_tolerance_m
            and dh <= self.path.goal_tolerance_rad
            and abs(v_m_s) <= self.stop_speed_m_s
        )

    def _failure(
        self, cross: float, heading_err: float, pose: Pose2D, seg: _Segment, t_s: float
    ) -> str | None:
        where = f"at {seg.offset_m + self.s_m:.1f} of {self.total_m:.1f} m"
        if cross > self.max_cross_track_m:
            return f"tracking error {cross:.2f} m exceeds {self.max_cross_track_m:g} m {where}"
        if abs(heading_err) > self.max_heading_error_rad:
            return (
                f"heading error {math.degrees(heading_err):.0f} deg exceeds "
                f"{math.degrees(self.max_heading_error_rad):.0f} deg {where}"
            )
        goal = self.segments[-1].end
        remaining = (
            self.total_m
            - seg.offset_m
            - self.s_m
            + math.hypot(pose.x - goal[0], pose.y - goal[1]) * (seg is self.segments[-1])
            + abs(wrap_angle(pose.heading_rad - float(goal[2])))
        )
        if self.t_best is None or remaining < self.best_remaining - 0.02:
            self.best_remaining, self.t_best = remaining, t_s
        elif t_s - self.t_best > self.stall_timeout_s:
            return f"no progress along the path for {t_s - self.t_best:.1f} s {where}"
        return None

    def _reference(self, seg: _Segment) -> FloatArray:
        """H+1 poses from the current arc length along the speed profile, ``dt_s`` apart."""
        s = self.s_m
        out = np.empty(self.mpc.horizon + 1)
        out[0] = s
        for k in range(1, self.mpc.horizon + 1):
            s = min(seg.length_m, s + self._profile(seg, s) * self.dt_s)
            out[k] = s
        ref = seg.at(out)
        ref[:, 2] = np.angle(np.exp(1j * ref[:, 2]))
        return ref

    def _profile(self, seg: _Segment, s: float) -> float:
        to_go = seg.length_m - s
        if to_go <= 1e-6:
            return 0.0
        brake = math.sqrt(self.creep_m_s**2 + 2.0 * self.decel_m_s2 * to_go)
        cap = float(np.interp(s, seg.s_m, seg.v_cap_m_s))
        return min(self.speed_m_s, cap, brake)
