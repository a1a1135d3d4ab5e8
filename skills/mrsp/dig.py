"""Dig motion parameters (paper 4.1.2): choose D so the predicted swept volume is a bucket.

``dig_parameters`` finds the attack point (4.1.1), tries attack lines beside it while the line
through the highest point holds less than a bucket, and on each line runs the grid search of
``skills.mrsp.dig_search`` on the strip of terrain under it (``skills.mrsp.strip``).
docs/mrsp.md describes the search.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from base.errors import PlanningError
from base.geometry import FloatArray
from base.regions import LocalRegion
from skills.catalogue import MachineModel
from skills.heightmap import finite_points
from skills.kinematics import planar_inverse
from skills.machine_port import BasePose, PointCloud
from skills.mrsp.attack import (
    LATERAL_SHIFTS,
    AttackPoint,
    attack_point,
    fitting_offsets,
    inside_radius,
    near_attack,
    room_for_attack,
    shifted,
)
from skills.mrsp.dig_motion import ATTACK_PITCH_RAD, DRAG_PITCH_RAD, DigParams
from skills.mrsp.dig_search import DigLimits, LineSearch
from skills.mrsp.options import DEFAULT_OPTIONS, MrspOptions
from skills.mrsp.region import RegionState, region_state
from skills.mrsp.strip import strip_points, strip_terrain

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
# the highest cell's centre may sit this far past the region's (and the band's) edge
REACH_SLACK_M = 0.15

Knob = float | bool | None


def dig_parameters(
    points_map: ArrayLike | PointCloud,
    region: LocalRegion,
    base: BasePose,
    model: MachineModel,
    *,
    target_height_m: float,
    attack: AttackPoint | None = None,
    options: MrspOptions | None = None,
    **knobs: Knob,
) -> DigParams:
    """Choose D so the predicted swept volume is the bucket's heaped volume (paper 4.1.2).

    ``options`` (``knobs`` override its fields by name) bound the search: see ``MrspOptions``.
    Without ``attack`` the attack point is found here, and pulled back towards the highest
    point when no dig from it keeps to the cut depth; a trench's last resort is a cut
    ``DEEP_CUT_BUCKETS`` deep (see ``DigParams.note``). Raises ``PlanningError`` with the
    reason when no reachable dig removes any soil.
    """
    opts = (options or DEFAULT_OPTIONS).updated(**knobs) if knobs else options or DEFAULT_OPTIONS
    planner = _DigPlanner(finite_points(points_map)[0], region, base, model, target_height_m)
    if attack is not None:
        return planner.plan(attack, opts)
    state = region_state(planner.pts, region)
    try:
        return planner.retreating(state, opts)
    except PlanningError as failure:
        if opts.max_cut_depth_m is not None or not opts.contain_bucket:
            raise
        return planner.deep(state, opts, failure)


@dataclass(frozen=True, eq=False)
class _DigPlanner:
    """One dig to plan: the finite points, the region, the base, the machine and the goal."""

    pts: FloatArray
    region: LocalRegion
    base: BasePose
    model: MachineModel
    goal_m: float

    def retreating(self, state: RegionState, opts: MrspOptions) -> DigParams:
        """The dig from the attack point ``offset_m`` ahead of the highest point, else half as
        far, else at it: the offset can land beyond a wall (the near wall of a deep cut), where
        no bite stays within the cut depth, while one from the wall's top does."""
        failure: PlanningError | None = None
        for off in dict.fromkeys((opts.offset_m, opts.offset_m / 2.0, 0.0)):
            try:
                return self.plan(self._attack(off, state), opts)
            except PlanningError as exc:
                failure = failure or exc
        assert failure is not None
        raise failure

    def deep(self, state: RegionState, opts: MrspOptions, failure: PlanningError) -> DigParams:
        """The last resort: the depth limit, measured from the highest cell across the bucket,
        also counts a wall beyond the material (the end wall of a trench) that the drag or the
        curl runs into; dig with it raised to ``DEEP_CUT_BUCKETS``."""
        deep = DEEP_CUT_BUCKETS * self.model.bucket_m
        try:
            d = self.plan(self._attack(opts.offset_m, state), replace(opts, max_cut_depth_m=deep))
        except PlanningError:
            raise failure from None
        return replace(
            d,
            note=f"{failure}; dug with the cut depth raised to "
            f"{deep * opts.penetration_scale:.2f} m (material against a wall the drag runs into)",
        )

    def _attack(self, offset_m: float, state: RegionState) -> AttackPoint:
        return attack_point(self.pts, self.region, self.base, offset_m=offset_m, state=state)

    def plan(self, ap: AttackPoint, opts: MrspOptions) -> DigParams:
        """The best dig over the attack lines near ``ap``: the first within the fill tolerance,
        else the one closest to a bucket."""
        model = self.model
        limits = dig_limits(self.region, self.base, model, self.goal_m, opts)
        target = opts.fill_target * model.bucket_heaped_m3
        near = near_attack(
            self.pts, self.base, ap, limits.s_min_m - model.bucket_m, ap.radius_m + 0.5
        )
        best: DigParams | None = None
        failure: PlanningError | None = None
        for line in self._lines(ap, opts):
            try:
                d = plan_line(near, line, self.base, model, limits, target, opts)
            except PlanningError as exc:
                failure = failure or exc
                continue
            if (
                best is None
                or abs(d.predicted_volume_m3 - target)
                < abs(best.predicted_volume_m3 - target) - 1e-9
            ):
                best = d
            if abs(best.predicted_volume_m3 - target) <= opts.fill_tolerance * target:
                break
        if best is None:
            assert failure is not None
            raise failure
        return best

    def _lines(self, ap: AttackPoint, opts: MrspOptions) -> Iterator[AttackPoint]:
        """The attack lines to try, in order: with ``contain_bucket`` those whose bucket fits in
        the region (a cut beside a trench would widen it), else the ``LATERAL_SHIFTS``."""
        model = self.model
        if opts.contain_bucket:
            offsets = fitting_offsets(ap, self.base, model, self.region)
        else:
            offsets = [s * model.bucket_width_m for s in LATERAL_SHIFTS]
        if not offsets:
            raise PlanningError(
                f"the {model.bucket_width_m:g} m bucket does not fit inside the "
                f"region along any attack line near the highest point"
            )
        room = room_for_attack(self.region)
        for offset in offsets:
            line = shifted(ap, offset, self.base)
            yield inside_radius(line, self.base, room) if opts.contain_bucket else line


def plan_line(
    pts: FloatArray,
    ap: AttackPoint,
    base: BasePose,
    model: MachineModel,
    limits: DigLimits,
    target_m3: float,
    opts: MrspOptions,
) -> DigParams:
    """The best dig along one attack line."""
    r0 = reachable_attack_radius(model, ap, limits)
    # columns from where the curl can end (half a bucket nearer than the drag) to past P0
    s_lo = limits.s_min_m - model.bucket_m * (1.0 + math.cos(DRAG_PITCH_RAD)) - 0.2
    s_hi = r0 + 0.5
    res = opts.resolution_m
    near = strip_points(pts, base, ap.swing_rad, s_lo, s_hi, model.bucket_width_m / 2.0 + res)
    strip = strip_terrain(near, s_lo, s_hi, model.bucket_width_m, res, limits.floor_z_b)
    search = LineSearch(strip, model, base, ap, r0, limits, target_m3)
    return search.best(opts.fill_tolerance)


def dig_limits(
    region: LocalRegion, base: BasePose, model: MachineModel, goal_m: float, opts: MrspOptions
) -> DigLimits:
    """Floor, near limit and depths of the search for goal height ``goal_m``."""
    if not math.isfinite(goal_m):
        raise PlanningError(f"target height must be finite, got {goal_m}")
    near = region.seen_from(base.pose2d()).r_near_m
    reach_lo = model.boom_foot_x_m + model.bucket_m
    depth_m = opts.max_cut_depth_m
    if depth_m is None:
        buckets = MAX_CUT_DEPTH_BUCKETS if opts.contain_bucket else PILE_CUT_DEPTH_BUCKETS
        depth_m = buckets * model.bucket_m
    depth = depth_m * opts.penetration_scale
    return DigLimits(
        goal_m - opts.floor_tolerance_m - base.z,
        max(near - opts.near_margin_m, reach_lo),
        depth,
        depth,
    )


def reachable_attack_radius(model: MachineModel, ap: AttackPoint, limits: DigLimits) -> float:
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
    if r0 < ap.highest_radius_m - REACH_SLACK_M:
        raise PlanningError(
            f"the region's highest point, {ap.highest_radius_m:.2f} m from the "
            f"swing axis, is beyond the arm's digging reach ({r0:.2f} m at "
            f"height {z:.2f} m): move the base closer"
        )
    return r0
