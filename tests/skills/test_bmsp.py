from __future__ import annotations

import math

import numpy as np
import pytest

from base.errors import InputError, PlanningError
from base.geometry import Pose2D
from base.plan import BaseMove, PathSegment, SegmentKind
from skills.bmsp import (
    constraints_for,
    plan_base_move,
    plan_base_move_detailed,
    plan_base_move_from_cloud,
    thin_waypoints,
)
from skills.catalogue import get_machine
from skills.machine_port import BasePath
from skills.occupancy import OccupancyGrid
from tests.skills.bmsp_checks import assert_collision_free, assert_turning_radius

MODEL = get_machine("cat-320")


def grid_with(boxes=(), shape=(160, 160)) -> OccupancyGrid:
    occ = np.zeros(shape, dtype=bool)
    for x0, y0, x1, y1 in boxes:
        occ[int(y0 * 4) : int(y1 * 4), int(x0 * 4) : int(x1 * 4)] = True
    return OccupancyGrid.from_occupied(occ, footprint=MODEL.footprint_m)


def line_move(a: Pose2D, b: Pose2D, **kw) -> BaseMove:
    return BaseMove(b, (PathSegment(SegmentKind.LINE, a, b),), **kw)


def test_the_output_is_a_base_path_with_the_moves_constraints():
    grid = grid_with(boxes=[(14.0, 0.0, 18.0, 24.0)])
    start, target = Pose2D(8.0, 6.0, math.pi / 2), Pose2D(26.0, 6.0, -math.pi / 2)
    move = BaseMove(target, reverse_allowed=False, speed_limit_m_s=0.6, min_turning_radius_m=3.0)
    path = plan_base_move(start, move, grid, MODEL)
    assert isinstance(path, BasePath)
    assert path.speed_limit_m_s == 0.6
    assert path.goal_tolerance_m == 0.2
    assert path.goal_tolerance_rad == pytest.approx(math.radians(3))
    assert not path.reverse.any()  # reverse not allowed
    assert_collision_free(path.poses, grid)
    # the machine's soft-ground radius (4 m) wins over the move's 3 m
    assert_turning_radius(path.poses, MODEL.min_turning_radius_soft_m)
    assert np.allclose(path.poses[-1], [26.0, 6.0, -math.pi / 2])
    spacing = np.hypot(*np.diff(path.poses[:, :2], axis=0).T)
    assert np.median(spacing) >= 0.2 and spacing.max() <= 0.4  # waypoints about every 0.25 m


def test_constraints_are_capped_by_the_machine():
    c = constraints_for(BaseMove(Pose2D(1, 2, 0), speed_limit_m_s=9.0), MODEL)
    assert c.speed_limit_m_s == MODEL.travel_speed_m_s
    assert c.turning_radius_m == MODEL.min_turning_radius_soft_m
    assert c.reverse_allowed is False
    bare = constraints_for(Pose2D(1, 2, 0), MODEL, speed_limit_m_s=0.3)
    assert bare.reverse_allowed is True and bare.speed_limit_m_s == 0.3
    with pytest.raises(InputError, match="move"):
        constraints_for("north", MODEL)
    with pytest.raises(InputError, match="speed_limit_m_s"):
        constraints_for(Pose2D(1, 2, 0), MODEL, speed_limit_m_s=0.0)


def test_a_clear_nominal_path_is_used_as_it_is():
    grid = grid_with()
    a, b = Pose2D(10.0, 10.0, 0.0), Pose2D(25.0, 10.0, 0.0)
    plan = plan_base_move_detailed(a, line_move(a, b), grid, MODEL)
    assert plan.source == "nominal" and plan.planned is None
    assert np.allclose(plan.path.poses[:, 1], 10.0) and np.allclose(plan.path.poses[:, 2], 0.0)
    assert plan.path.length_m == pytest.approx(15.0)


def test_a_blocked_nominal_path_is_replanned_around_the_obstacle():
    grid = grid_with(boxes=[(16.0, 8.0, 19.0, 12.0)])
    a, b = Pose2D(6.0, 10.0, 0.0), Pose2D(32.0, 10.0, 0.0)
    plan = plan_base_move_detailed(a, line_move(a, b, reverse_allowed=True), grid, MODEL)
    assert plan.source == "hybrid_astar" and plan.planned is not None
    assert_collision_free(plan.path.poses, grid)
    assert_turning_radius(plan.path.poses, MODEL.min_turning_radius_soft_m)
    ompl = plan_base_move_detailed(
        a,
        line_move(a, b),
        grid,
        MODEL,
        backend="ompl",
        planner_options={"seed": 4, "planner": "rrtstar"},
    )
    assert ompl.source == "ompl:rrtstar"
    assert_collision_free(ompl.path.poses, grid)


def test_already_there_is_an_in_place_path():
    grid = grid_with()
    a = Pose2D(10.0, 10.0, 0.3)
    plan = plan_base_move_detailed(a, Pose2D(10.05, 10.0, 0.31), grid, MODEL)
    assert plan.source == "in place" and len(plan.path.poses) == 2


def test_unknown_backend_and_unreachable_targets_are_reported():
    grid = grid_with(boxes=[(0.0, 19.0, 40.0, 21.0)])  # a wall across the site
    a = Pose2D(10.0, 10.0, 0.0)
    with pytest.raises(InputError, match="valid: hybrid_astar, ompl"):
        plan_base_move(a, Pose2D(10, 30, 0), grid, MODEL, backend="dijkstra")
    with pytest.raises(PlanningError, match="no corridor"):
        plan_base_move(a, Pose2D(10, 30, 0), grid, MODEL)
    with pytest.raises(PlanningError, match=r"goal pose .* occupied"):
        plan_base_move(a, Pose2D(10, 20, 0), grid, MODEL)


def cloud_with_pile(rng: np.random.Generator, n: int = 60_000) -> np.ndarray:
    xy = rng.uniform(-5.0, 45.0, size=(n, 2))
    z = np.maximum(0.0, 3.0 - 0.7 * np.hypot(xy[:, 0] - 20.0, xy[:, 1] - 10.0))
    return np.column_stack([xy, z + rng.normal(0.0, 0.01, n)]).astype(np.float32)


def test_planning_from_a_point_cloud_drops_nan_points_and_avoids_the_pile():
    rng = np.random.default_rng(7)
    pts = cloud_with_pile(rng)
    pts[::97] = np.nan
    a, b = Pose2D(5.0, 10.0, 0.0), Pose2D(35.0, 10.0, 0.0)
    plan = plan_base_move_from_cloud(a, line_move(a, b), pts, MODEL)
    assert plan.grid_stats is not None
    assert plan.grid_stats.dropped_invalid == len(pts[::97])
    assert plan.grid is not None and not plan.grid.is_free((20.0, 10.0))
    assert plan.source == "hybrid_astar"
    assert_collision_free(plan.path.poses, plan.grid)
    d = np.hypot(plan.path.poses[:, 0] - 20.0, plan.path.poses[:, 1] - 10.0)
    assert d.min() > 3.0 / 0.7  # outside the pile's toe


def test_an_empty_cloud_is_a_clear_planning_error():
    a, b = Pose2D(5.0, 10.0, 0.0), Pose2D(35.0, 10.0, 0.0)
    with pytest.raises(PlanningError, match="point cloud is empty"):
        plan_base_move_from_cloud(a, b, np.empty((0, 3), np.float32), MODEL)


def test_thinning_keeps_ends_and_cusps():
    x = np.concatenate([np.arange(0, 5, 0.1), np.arange(5, 2, -0.1)])
    poses = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    rev = np.concatenate([np.zeros(50, bool), np.ones(30, bool)])
    p, r = thin_waypoints(poses, rev, 1.0)
    assert p[0, 0] == 0.0 and p[-1, 0] == pytest.approx(2.1)
    cusp = int(np.flatnonzero(r[1:] != r[:-1])[0])
    assert p[cusp, 0] == pytest.approx(4.9)
    assert len(p) < 15


def test_every_move_of_the_papers_large_pile_plan_can_be_planned_on_open_ground():
    from pathlib import Path

    from executive.kinds import load_task
    from executive.planner import plan_task

    task = load_task(Path(__file__).parents[2] / "examples" / "paper_large_pile.yaml")
    model = get_machine(task.machine)
    plan = plan_task(task, model)
    points = [rp.move.target for rp in plan.route_points]
    xs, ys = [p.x for p in points], [p.y for p in points]
    origin = (min(xs) - 15.0, min(ys) - 15.0)
    size = (max(xs) - min(xs) + 30.0, max(ys) - min(ys) + 30.0)
    shape = (math.ceil(size[1] / 0.25), math.ceil(size[0] / 0.25))
    grid = OccupancyGrid.from_occupied(
        np.zeros(shape, bool), origin_xy=origin, footprint=model.footprint_m
    )
    sources = set()
    for prev, rp in zip(plan.route_points[:-1], plan.route_points[1:], strict=True):
        result = plan_base_move_detailed(prev.move.target, rp.move, grid, model)
        sources.add(result.source)
        assert_turning_radius(result.path.poses, model.min_turning_radius_soft_m)
        assert np.allclose(result.path.poses[-1, :2], [rp.move.target.x, rp.move.target.y])
    assert "nominal" in sources  # lines and U-turn arcs used as planned
