"""Low-level control (paper section 4.3): PID joint control, valve look-up table, base tracking.

The joint move primitives give trajectories; a ``PidController`` per joint turns the position
error plus the trajectory's velocity into a joint velocity command, and a ``ValveTable`` matches
that velocity to the current of the joint's proportional valve ("matched to current inputs of the
hydraulic system using the look-up table"). The same table, read the other way, is how a plant
(the simulator's hydraulics) turns a valve current back into flow, i.e. joint velocity.

``PurePursuitTracker`` is the default ``BaseTracker``: it follows a ``BasePath`` forwards and in
reverse, stopping inside the path's goal tolerances. Everything here is plain float math, because
it runs at 100 Hz for every joint of every simulated machine.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from base.geometry import Pose2D, wrap_angle
from skills.catalogue import JOINTS, MachineModel
from skills.machine_port import BasePath, TrackCommand

# -- PID ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PidGains:
    """Gains of one joint's position loop; output is a velocity command (rad/s)."""

    kp: float = 3.0  # 1/s: closes the position error in about 1/kp seconds
    ki: float = 0.8  # 1/s^2: removes the offset a valve dead band leaves
    kd: float = 0.0  # s: the encoders are noisy at 100 Hz; off by default
    integral_limit: float = 0.05  # rad s: anti-windup clamp of the integral state


class PidController:
    """One joint: velocity feed-forward plus PID on the position error, with anti-windup.

    Anti-windup is twofold: the integral state is clamped to ``integral_limit`` and it stops
    integrating while the output is saturated in the direction the error would push it.
    """

    __slots__ = ("_prev_error", "gains", "integral", "out_limit")

    def __init__(self, gains: PidGains, out_limit: float) -> None:
        self.gains = gains
        self.out_limit = out_limit
        self.integral = 0.0
        self._prev_error: float | None = None

    def reset(self) -> None:
        self.integral = 0.0
        self._prev_error = None

    def update(self, ref: float, ref_rate: float, measured: float, dt: float) -> float:
        """Velocity command for this step."""
        g = self.gains
        error = ref - measured
        deriv = 0.0 if self._prev_error is None or g.kd == 0.0 else (error - self._prev_error) / dt
        self._prev_error = error
        raw = ref_rate + g.kp * error + g.ki * self.integral + g.kd * deriv
        lim = self.out_limit
        saturated = (raw >= lim and error > 0.0) or (raw <= -lim and error < 0.0)
        if not saturated:
            i = self.integral + error * dt
            il = g.integral_limit
            self.integral = il if i > il else (-il if i < -il else i)
        return lim if raw > lim else (-lim if raw < -lim else raw)

    def state(self) -> tuple[float, float | None]:
        return self.integral, self._prev_error

    def set_state(self, integral: float, prev_error: float | None) -> None:
        self.integral = float(integral)
        self._prev_error = None if prev_error is None else float(prev_error)


# -- valve look-up table ------------------------------------------------------------------------


@dataclass(frozen=True)
class ValveTable:
    """Monotone velocity <-> valve-current table of one hydraulic actuator, symmetric in sign.

    ``velocity`` (rad/s or m/s) and ``current_ma`` are the positive half, ascending, starting at
    ``(0, dead_band_ma)``: below ``dead_band_ma`` the spool does not open and nothing moves.
    ``current_for`` is the controller's direction (it jumps over the dead band, which is what the
    table is for); ``velocity_for`` is the plant's direction (dead band gives zero flow).
    """

    velocity: tuple[float, ...]
    current_ma: tuple[float, ...]

    def __post_init__(self) -> None:
        v, i = self.velocity, self.current_ma
        if len(v) != len(i) or len(v) < 2:
            raise ValueError("velocity and current tables need the same length, at least 2")
        if v[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(v)):
            raise ValueError("velocity breakpoints must start at 0 and increase")
        if i[0] < 0.0 or any(b <= a for a, b in itertools.pairwise(i)):
            raise ValueError("current breakpoints must be non-negative and increase")

    @property
    def dead_band_ma(self) -> float:
        return self.current_ma[0]

    @property
    def max_velocity(self) -> float:
        return self.velocity[-1]

    @property
    def max_current_ma(self) -> float:
        return self.current_ma[-1]

    @staticmethod
    def progressive(
        max_velocity: float,
        *,
        dead_band_ma: float = 180.0,
        max_current_ma: float = 600.0,
        exponent: float = 1.4,
        points: int = 11,
    ) -> ValveTable:
        """A typical proportional valve: flow grows as (i - dead band)^exponent up to full flow."""
        f = [k / (points - 1) for k in range(points)]
        span = max_current_ma - dead_band_ma
        return ValveTable(
            tuple(max_velocity * x for x in f),
            tuple(dead_band_ma + span * x ** (1.0 / exponent) for x in f),
        )

    def current_for(self, velocity: float) -> float:
        """Valve current (mA) that gives ``velocity``; 0 for 0, saturating at full current."""
        a = -velocity if velocity < 0.0 else velocity
        if a == 0.0:
            return 0.0
        v, i = self.velocity, self.current_ma
        if a >= v[-1]:
            out = i[-1]
        else:
            k = bisect.bisect_right(v, a)
            out = i[k - 1] + (i[k] - i[k - 1]) * (a - v[k - 1]) / (v[k] - v[k - 1])
        return -out if velocity < 0.0 else out

    def velocity_for(self, current_ma: float) -> float:
        """Velocity a valve current gives: zero inside the dead band, saturating at full flow."""
        a = -current_ma if current_ma < 0.0 else current_ma
        v, i = self.velocity, self.current_ma
        if a <= i[0]:
            return 0.0
        if a >= i[-1]:
            out = v[-1]
        else:
            k = bisect.bisect_right(i, a)
            out = v[k - 1] + (v[k] - v[k - 1]) * (a - i[k - 1]) / (i[k] - i[k - 1])
        return -out if current_ma < 0.0 else out


def joint_tables(model: MachineModel, **kwargs: float) -> tuple[ValveTable, ...]:
    """One progressive ``ValveTable`` per arm joint, full flow at the joint's rate limit."""

    return tuple(
        ValveTable.progressive(model.joint(n).rate_rad_s, **kwargs)  # type: ignore[arg-type]
        for n in JOINTS
    )


def track_table(model: MachineModel, **kwargs: float) -> ValveTable:
    """The travel motors' table: full flow at the model's travel speed (m/s of one track)."""
    return ValveTable.progressive(model.travel_speed_m_s, **kwargs)  # type: ignore[arg-type]


# -- pure pursuit base tracker ------------------------------------------------------------------


@dataclass(frozen=True)
class PurePursuitParams:
    lookahead_m: float = 2.0
    slow_radius_m: float = 2.5  # speed ramps down linearly inside this distance of a stop
    min_speed_m_s: float = 0.08  # creep speed so the last centimetres are covered
    cusp_tolerance_m: float = 0.3  # how close to a direction change before switching
    heading_gain: float = 1.5  # 1/s, turn-in-place on the goal heading
    progress_timeout_s: float = 20.0  # no 5 cm of progress for this long: fail


class PurePursuitTracker:
    """``BaseTracker`` following a ``BasePath`` with forward and reverse segments.

    The path splits into segments where ``reverse`` changes (cusps). Each segment is followed by
    pure pursuit on the lookahead point, in a frame turned by pi when reversing; the last segment
    is extended past the goal so the lookahead never runs out, and speed falls with the signed
    distance to the segment's end. At the goal the base turns in place onto the goal heading, and
    reports ``done`` inside ``goal_tolerance_m`` / ``goal_tolerance_rad``.
    """

    def __init__(self, model: MachineModel, params: PurePursuitParams | None = None) -> None:
        self.model = model
        self.params = params or PurePursuitParams()
        self._segments: list[tuple[np.ndarray, bool]] = []
        self._arc: list[np.ndarray] = []
        self._path: BasePath | None = None
        self._seg = 0
        self._progress = 0
        self._aligning = False
        self._best_dist = math.inf
        self._best_t = 0.0

    # BaseTracker protocol
    def reset(self, path: BasePath) -> None:
        self._path = path
        self._segments = split_segments(path)
        self._arc = [
            np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
            for p, _ in self._segments
        ]
        self._seg = 0
        self._progress = 0
        self._aligning = False
        self._best_dist = math.inf
        self._best_t = -1.0

    def command(self, pose: Pose2D, v_m_s: float, omega_rad_s: float, t_s: float) -> TrackCommand:
        if self._path is None:
            return TrackCommand(0.0, 0.0, done=False, failure="tracker has no path (reset first)")
        if self._best_t < 0.0:
            self._best_t = t_s
        if self._aligning:
            return self._align(pose)
        pts, reverse = self._segments[self._seg]
        last = self._seg == len(self._segments) - 1
        end = pts[-1]
        self._update_progress(pose, pts)
        remaining = self._remaining(pose, pts)
        dist_end = math.hypot(end[0] - pose.x, end[1] - pose.y)
        failure = self._watch_progress(dist_end, t_s)
        if failure:
            return TrackCommand(0.0, 0.0, failure=failure)
        if not last and (dist_end < self.params.cusp_tolerance_m or remaining <= 0.0):
            self._next_segment()
            return TrackCommand(0.0, 0.0)
        if last and remaining <= 0.0:
            tol = self._path.goal_tolerance_m
            if dist_end > tol:
                return TrackCommand(
                    0.0,
                    0.0,
                    failure=(
                        f"stopped {dist_end:.2f} m from the goal ({end[0]:.2f}, {end[1]:.2f}); "
                        f"tolerance {tol:.2f} m"
                    ),
                )
            self._aligning = True
            return self._align(pose)
        return self._pursue(pose, pts, reverse, remaining, last)

    # the rest
    def _limits(self) -> tuple[float, float]:
        assert self._path is not None
        return (
            min(self._path.speed_limit_m_s, self.model.travel_speed_m_s),
            self.model.turn_rate_rad_s,
        )

    def _pursue(
        self, pose: Pose2D, pts: np.ndarray, reverse: bool, remaining: float, last: bool
    ) -> TrackCommand:
        p = self.params
        v_max, w_max = self._limits()
        target = self._lookahead_point(pose, pts, last)
        heading = pose.heading_rad + (math.pi if reverse else 0.0)
        c, s = math.cos(heading), math.sin(heading)
        dx, dy = target[0] - pose.x, target[1] - pose.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        d2 = lx * lx + ly * ly
        if lx <= 0.1 * math.sqrt(d2):
            # the lookahead point is beside or behind: turn on the spot towards it first
            w = math.copysign(w_max, ly)
            return TrackCommand(0.0, w)
        speed = min(v_max, max(p.min_speed_m_s, v_max * remaining / p.slow_radius_m))
        curvature = 2.0 * ly / max(d2, 1e-9)
        w = curvature * speed
        if abs(w) > w_max:
            speed *= w_max / abs(w)
            w = math.copysign(w_max, w)
        return TrackCommand(-speed if reverse else speed, w)

    def _lookahead_point(self, pose: Pose2D, pts: np.ndarray, last: bool) -> tuple[float, float]:
        L = self.params.lookahead_m
        d = np.hypot(pts[:, 0] - pose.x, pts[:, 1] - pose.y)
        ahead = np.flatnonzero(d[self._progress :] >= L)
        if len(ahead):
            k = self._progress + int(ahead[0])
            return float(pts[k, 0]), float(pts[k, 1])
        end = pts[-1]
        tx, ty = _end_tangent(pts)
        # past the end, aim along the end tangent so the approach is straight and the lookahead
        # never collapses onto the robot
        extra = L - float(d[-1]) if d[-1] < L else 0.0
        return float(end[0] + tx * extra), float(end[1] + ty * extra)

    def _update_progress(self, pose: Pose2D, pts: np.ndarray) -> None:
        """Nearest waypoint, searched forward only so a path that doubles back is not skipped."""
        lo = self._progress
        window = pts[lo : lo + 50]
        d = np.hypot(window[:, 0] - pose.x, window[:, 1] - pose.y)
        self._progress = lo + int(np.argmin(d))

    def _remaining(self, pose: Pose2D, pts: np.ndarray) -> float:
        """Arc length left on the segment; near its end, the signed distance along its tangent."""
        cum = self._arc[self._seg]
        arc = float(cum[-1] - cum[self._progress])
        if arc > self.params.lookahead_m:
            return arc
        return _signed_remaining(pose, pts)

    def _align(self, pose: Pose2D) -> TrackCommand:
        assert self._path is not None
        goal = self._path.goal
        err = wrap_angle(goal.heading_rad - pose.heading_rad)
        if abs(err) <= self._path.goal_tolerance_rad:
            return TrackCommand(0.0, 0.0, done=True)
        w_max = self.model.turn_rate_rad_s
        w = max(-w_max, min(w_max, self.params.heading_gain * err))
        if abs(w) < 0.02:
            w = math.copysign(0.02, err)
        return TrackCommand(0.0, w)

    def _next_segment(self) -> None:
        self._seg += 1
        self._progress = 0
        self._best_dist = math.inf

    def _watch_progress(self, dist: float, t_s: float) -> str | None:
        if dist < self._best_dist - 0.05:
            self._best_dist = dist
            self._best_t = t_s
            return None
        if t_s - self._best_t > self.params.progress_timeout_s:
            return (
                f"no progress towards waypoint for {self.params.progress_timeout_s:.0f} s "
                f"({dist:.2f} m away)"
            )
        return None

    # checkpoints
    def state_dict(self) -> dict[str, Any]:
        return {
            "seg": self._seg,
            "progress": self._progress,
            "aligning": self._aligning,
            "best_dist": self._best_dist,
            "best_t": self._best_t,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._seg = int(state["seg"])
        self._progress = int(state["progress"])
        self._aligning = bool(state["aligning"])
        self._best_dist = float(state["best_dist"])
        self._best_t = float(state["best_t"])


def split_segments(path: BasePath) -> list[tuple[np.ndarray, bool]]:
    """Runs of waypoints of one driving direction; a cusp waypoint ends one, starts the next."""
    poses = np.asarray(path.poses, dtype=float)
    rev = np.asarray(path.reverse, dtype=bool)
    out: list[tuple[np.ndarray, bool]] = []
    start = 0
    for k in range(1, len(poses)):
        if rev[k] != rev[start]:
            out.append((poses[start : k + 1, :2], bool(rev[start])))
            start = k
    out.append((poses[start:, :2], bool(rev[start])))
    return out


def _end_tangent(pts: np.ndarray) -> tuple[float, float]:
    for k in range(len(pts) - 2, -1, -1):
        dx, dy = pts[-1, 0] - pts[k, 0], pts[-1, 1] - pts[k, 1]
        n = math.hypot(dx, dy)
        if n > 1e-6:
            return dx / n, dy / n
    return 1.0, 0.0


def _signed_remaining(pose: Pose2D, pts: np.ndarray) -> float:
    """Distance to the segment end measured along its end tangent (negative once past it)."""
    tx, ty = _end_tangent(pts)
    if len(pts) == 1:
        return math.hypot(pts[0, 0] - pose.x, pts[0, 1] - pose.y)
    return (pts[-1, 0] - pose.x) * tx + (pts[-1, 1] - pose.y) * ty
