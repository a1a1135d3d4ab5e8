"""Reeds-Shepp and Dubins curves through OMPL, sampled into poses with reverse flags.

One ``Curves`` object owns an OMPL space and three scratch states; it is made per planning call
and closed at the end, so no OMPL object outlives the call (nanobind warns at exit about
objects still alive). The scratch states are not handed to ``freeState``: with the nanobind
bindings of OMPL 2.0.1 that crashes the interpreter, so three states (~400 bytes) per call stay
allocated.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def ompl_modules() -> tuple[object, object, object]:
    """(base, geometric, util) of OMPL, imported on first use (the import costs ~0.1 s)."""
    from ompl import base, geometric, util

    util.setLogLevel(util.LOG_WARN)
    return base, geometric, util


class Curves:
    """Shortest car paths of a minimum turning radius: Reeds-Shepp, or Dubins when forward only."""

    def __init__(self, turning_radius_m: float, reverse_allowed: bool = True) -> None:
        ob, _, _ = ompl_modules()
        self.turning_radius_m = float(turning_radius_m)
        self.reverse_allowed = reverse_allowed
        self.space = (
            ob.ReedsSheppStateSpace(self.turning_radius_m)  # type: ignore[attr-defined]
            if reverse_allowed
            else ob.DubinsStateSpace(self.turning_radius_m)  # type: ignore[attr-defined]
        )
        self._a = self.space.allocState()
        self._b = self.space.allocState()
        self._c = self.space.allocState()

    def close(self) -> None:
        self._a = self._b = self._c = None
        self.space = None

    def __enter__(self) -> Curves:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- lengths ---------------------------------------------------------------------------

    def set_goal(self, x: float, y: float, heading_rad: float) -> None:
        """Fix the second state for ``distance_to_goal`` (the search calls it per node)."""
        self._b.setXY(x, y)
        self._b.setYaw(heading_rad)

    def distance_to_goal(self, x: float, y: float, heading_rad: float) -> float:
        self._a.setXY(x, y)
        self._a.setYaw(heading_rad)
        return float(self.space.distance(self._a, self._b))

    def length(self, start: tuple[float, float, float], goal: tuple[float, float, float]) -> float:
        self._set(self._a, start)
        self._set(self._b, goal)
        return float(self.space.distance(self._a, self._b))

    # -- sampling --------------------------------------------------------------------------

    def sample(
        self, start: tuple[float, float, float], goal: tuple[float, float, float], step_m: float
    ) -> FloatArray:
        """Poses (N, 3) along the curve every ``step_m`` or less, both ends included."""
        length = self.length(start, goal)
        n = max(1, math.ceil(length / step_m))
        out = np.empty((n + 1, 3))
        for i in range(n + 1):
            out[i] = self._at(i / n)
        out[0], out[-1] = start, goal
        return out

    def sample_with_cusps(
        self, start: tuple[float, float, float], goal: tuple[float, float, float], step_m: float
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """``sample`` plus the exact cusp poses, and per pose whether it is reached in reverse."""
        length = self.length(start, goal)
        n = max(1, math.ceil(length / step_m))
        ts = list(np.linspace(0.0, 1.0, n + 1))
        poses = np.array([self._at(t) for t in ts])
        poses[0], poses[-1] = start, goal
        rev = motion_reverse(poses)
        extra_t = [
            self._cusp_between(ts[i - 1], ts[i + 1], bool(rev[i]))
            for i in range(1, n)
            if rev[i] != rev[i + 1]
        ]
        if extra_t:
            ts = sorted(set(ts) | set(extra_t))
            poses = np.array([self._at(t) for t in ts])
            poses[0], poses[-1] = start, goal
            rev = motion_reverse(poses)
        return poses, rev

    def _at(self, t: float) -> tuple[float, float, float]:
        self.space.interpolate(self._a, self._b, t, self._c)
        return self._c.getX(), self._c.getY(), self._c.getYaw()

    def _reverse_at(self, t: float) -> bool:
        eps = 1e-6
        x0, y0, _ = self._at(max(0.0, t - eps))
        x1, y1, _ = self._at(min(1.0, t + eps))
        h = self._at(t)[2]
        return (x1 - x0) * math.cos(h) + (y1 - y0) * math.sin(h) < 0.0

    def _cusp_between(self, lo: float, hi: float, rev_lo: bool) -> float:
        """The parameter where the direction of motion changes, by bisection (about 1e-6)."""
        for _ in range(24):
            mid = 0.5 * (lo + hi)
            if self._reverse_at(mid) == rev_lo:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    @staticmethod
    def _set(state: object, pose: tuple[float, float, float]) -> None:
        state.setXY(float(pose[0]), float(pose[1]))  # type: ignore[attr-defined]
        state.setYaw(float(pose[2]))  # type: ignore[attr-defined]


def motion_reverse(poses: FloatArray) -> NDArray[np.bool_]:
    """Per pose, whether the motion that reaches it runs against the heading.

    The first pose takes the flag of the first step. Steps of (near) zero length inherit the
    previous flag, so a repeated pose does not make a spurious cusp.
    """
    p = np.asarray(poses, dtype=float)
    if len(p) < 2:
        return np.zeros(len(p), dtype=bool)
    d = np.diff(p[:, :2], axis=0)
    mid = p[:-1, 2] + 0.5 * np.angle(np.exp(1j * (p[1:, 2] - p[:-1, 2])))
    along = d[:, 0] * np.cos(mid) + d[:, 1] * np.sin(mid)
    step_rev = along < 0.0
    tiny = np.abs(along) < 1e-9
    for i in np.flatnonzero(tiny):
        step_rev[i] = step_rev[i - 1] if i > 0 else False
    return np.concatenate([step_rev[:1], step_rev])
