"""The sampling backend of the BMSP: OMPL's BIT* or RRT* in the Reeds-Shepp (or Dubins) space.

The state validity checker is the occupancy grid's O(1) footprint check (``pose_free``), the
same one Hybrid A* uses, so both backends answer the same question. OMPL seeds its samplers
from ``ou.RNG.setSeed``. The search is bounded by counts, so a seed gives the same path every
time: it stops ``improve`` x the checks it took to find a first solution after that solution
(the anytime planners shorten it meanwhile), or at ``max_checks``; ``time_s`` is a safety cap
only (a run stopped by it may differ from run to run).
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

from base.errors import InputError, PlanningError
from base.geometry import Pose2D
from skills.curves import Curves, motion_reverse, ompl_modules
from skills.hybrid_astar import PlannedPath, _check_endpoints
from skills.occupancy import OccupancyGrid

PLANNERS = ("bitstar", "rrtstar")


def ompl_plan(
    start: Pose2D,
    goal: Pose2D,
    grid: OccupancyGrid,
    *,
    turning_radius_m: float,
    reverse_allowed: bool = True,
    planner: str = "bitstar",
    time_s: float = 5.0,
    max_checks: int = 200_000,
    improve: float = 1.0,
    seed: int = 1,
    rrt_range_m: float = 15.0,
) -> PlannedPath:
    """Plan with an OMPL sampling planner; raises ``PlanningError`` when no exact path is found."""
    if planner not in PLANNERS:
        raise InputError(
            f"unknown OMPL planner '{planner}'", field="planner", valid=", ".join(PLANNERS)
        )
    if grid.footprint is None:
        raise InputError(
            "the occupancy grid has no footprint: build it with footprint=",
            field="grid.footprint",
            valid="(length_m, width_m) of the tracks",
        )
    if not turning_radius_m > 0.0:
        raise InputError(
            f"turning radius {turning_radius_m} m", field="turning_radius_m", valid="> 0"
        )
    _check_endpoints(start, goal, grid)
    t0 = time.perf_counter()
    vertices, checks = _solve(
        start,
        goal,
        grid,
        turning_radius_m,
        reverse_allowed,
        planner,
        time_s,
        max_checks,
        improve,
        seed,
        rrt_range_m,
    )
    poses, reverse = _densify(vertices, turning_radius_m, reverse_allowed, grid.check_step_m)
    bad = ~grid.footprint_free(poses)
    if bad.any():
        x, y, h = poses[int(np.argmax(bad))]
        raise PlanningError(
            f"the OMPL {planner} path touches an obstacle between its checks near "
            f"({x:.2f}, {y:.2f}, {math.degrees(h):.0f} deg); try another seed"
        )
    length = float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum())
    return PlannedPath(poses, reverse, length, checks, time.perf_counter() - t0, planner)


def _solve(
    start: Pose2D,
    goal: Pose2D,
    grid: OccupancyGrid,
    radius_m: float,
    reverse_allowed: bool,
    planner: str,
    time_s: float,
    max_checks: int,
    improve: float,
    seed: int,
    rrt_range_m: float,
) -> tuple[list[tuple[float, float, float]], int]:
    """Run the planner; returns the solution's vertices and the number of state checks."""
    ob, og, ou = ompl_modules()
    _seed(ou, seed)
    space = (
        ob.ReedsSheppStateSpace(radius_m)  # type: ignore[attr-defined]
        if reverse_allowed
        else ob.DubinsStateSpace(radius_m)  # type: ignore[attr-defined]
    )
    x0, y0, x1, y1 = grid.bounds
    bounds = ob.RealVectorBounds(2)  # type: ignore[attr-defined]
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)  # type: ignore[attr-defined]
    checks = [0]
    pose_free = grid.pose_free

    def valid(state: object) -> bool:
        checks[0] += 1
        return pose_free(state.getX(), state.getY(), state.getYaw())  # type: ignore[attr-defined]

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(grid.check_step_m / 2.0 / space.getMaximumExtent())
    a, b = space.allocState(), space.allocState()
    for st, p in ((a, start), (b, goal)):
        st.setXY(p.x, p.y)
        st.setYaw(p.heading_rad)
    ss.setStartAndGoalStates(a, b)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))  # type: ignore[attr-defined]
    algo = og.BITstar(si) if planner == "bitstar" else og.RRTstar(si)  # type: ignore[attr-defined]
    if planner == "rrtstar":
        algo.setRange(rrt_range_m)
    ss.setPlanner(algo)
    first = [0]

    def done() -> bool:
        # the planners publish their solution only when solve() returns: ask for the best cost
        if not first[0] and math.isfinite(algo.bestCost().value()):
            first[0] = checks[0]
        return checks[0] >= max_checks or (first[0] > 0 and checks[0] >= first[0] * (1.0 + improve))

    stop = ob.plannerOrTerminationCondition(  # type: ignore[attr-defined]
        ob.PlannerTerminationCondition(done),  # type: ignore[attr-defined]
        ob.timedPlannerTerminationCondition(time_s),  # type: ignore[attr-defined]
    )
    ss.solve(stop)
    if not ss.haveExactSolutionPath():
        raise PlanningError(
            f"no path: OMPL {planner} found no exact solution after {checks[0]} state checks "
            f"(budget {max_checks} checks, {time_s:g} s); the goal may be unreachable"
        )
    vertices = [(s.getX(), s.getY(), s.getYaw()) for s in ss.getSolutionPath().getStates()]
    return vertices, checks[0]


def _seed(ou: object, seed: int) -> None:
    # OMPL logs an error when the seed is set after its first sampler was made; the seed still
    # takes effect for the planners made afterwards (checked: equal seeds give equal paths)
    level = ou.getLogLevel()  # type: ignore[attr-defined]
    ou.setLogLevel(ou.LOG_NONE)  # type: ignore[attr-defined]
    ou.RNG.setSeed(max(1, int(seed)))  # type: ignore[attr-defined]
    ou.setLogLevel(level)  # type: ignore[attr-defined]


def _densify(
    vertices: list[tuple[float, float, float]],
    radius_m: float,
    reverse_allowed: bool,
    step_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Poses every ``step_m`` along the curves joining the vertices, with the exact cusps."""
    parts, flags = [np.asarray([vertices[0]], dtype=float)], [np.zeros(1, dtype=bool)]
    with Curves(radius_m, reverse_allowed) as curves:
        for a, b in itertools.pairwise(vertices):
            poses, rev = curves.sample_with_cusps(a, b, step_m)
            parts.append(poses[1:])
            flags.append(rev[1:])
    out = np.concatenate(parts)
    out[:, 2] = np.angle(np.exp(1j * out[:, 2]))
    rev = np.concatenate(flags)
    if len(out) > 1:
        rev[0] = rev[1]
    # a vertex where the direction flips between two curves is a cusp too; recompute the
    # flags from the motion so both kinds agree
    return out, motion_reverse(out) if len(out) > 1 else rev
