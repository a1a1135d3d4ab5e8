from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import InputError, PlanningError
from base.geometry import Pose2D
from skills.hybrid_astar import hybrid_astar
from skills.occupancy import OccupancyGrid
from tests.skills.bmsp_checks import assert_collision_free, assert_turning_radius

FOOTPRINT = (4.45, 3.17)  # Cat 320 tracks
RADIUS = 4.0  # its soft-ground minimum turning radius


def field(shape=(120, 120), boxes=(), res=0.25) -> OccupancyGrid:
    occ = np.zeros(shape, dtype=bool)
    for x0, y0, x1, y1 in boxes:  # metres
        occ[int(y0 / res) : int(y1 / res), int(x0 / res) : int(x1 / res)] = True
    return OccupancyGrid.from_occupied(occ, resolution_m=res, footprint=FOOTPRINT)


def check(path, start, goal, grid, radius=RADIUS):
    assert np.allclose(path.poses[0], [start.x, start.y, start.heading_rad])
    end = path.poses[-1]
    assert math.hypot(end[0] - goal.x, end[1] - goal.y) < 1e-6
    assert abs(math.remainder(end[2] - goal.heading_rad, 2 * math.pi)) < 1e-6
    assert len(path.reverse) == len(path.poses)
    assert_collision_free(path.poses, grid)
    assert_turning_radius(path.poses, radius)
    steps = np.hypot(*np.diff(path.poses[:, :2], axis=0).T)
    assert steps.max() <= grid.check_step_m + 1e-6
    assert path.length_m == pytest.approx(steps.sum())


def test_a_path_around_a_wall_is_free_and_keeps_the_turning_radius():
    grid = field(boxes=[(12.0, 0.0, 16.0, 20.0)])
    start, goal = Pose2D(6.0, 5.0, math.pi / 2), Pose2D(23.0, 5.0, -math.pi / 2)
    path = hybrid_astar(start, goal, grid, turning_radius_m=RADIUS)
    check(path, start, goal, grid)
    assert path.poses[:, 1].max() > 20.0  # it went round the wall's end
    assert path.expansions > 0 and path.elapsed_s > 0.0


def test_the_same_problem_gives_the_same_path():
    grid = field(boxes=[(12.0, 0.0, 16.0, 20.0)])
    start, goal = Pose2D(6.0, 5.0, math.pi / 2), Pose2D(23.0, 5.0, -math.pi / 2)
    a = hybrid_astar(start, goal, grid, turning_radius_m=RADIUS)
    b = hybrid_astar(start, goal, grid, turning_radius_m=RADIUS)
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.reverse, b.reverse)


def test_turning_round_in_a_tight_space_uses_reverse_and_cusps():
    grid = field(shape=(40, 120))  # 30 x 10 m: too narrow for a forward U-turn
    start, goal = Pose2D(12.0, 5.0, 0.0), Pose2D(16.0, 5.0, math.pi)
    path = hybrid_astar(start, goal, grid, turning_radius_m=RADIUS)
    check(path, start, goal, grid)
    assert path.reverse.any() and path.cusps >= 1
    with pytest.raises(PlanningError, match=r"no path: search exhausted after \d+ expansions"):
        hybrid_astar(start, goal, grid, turning_radius_m=RADIUS, reverse_allowed=False)


def test_forward_only_paths_never_reverse():
    grid = field(boxes=[(12.0, 0.0, 16.0, 20.0)])
    start, goal = Pose2D(6.0, 5.0, math.pi / 2), Pose2D(23.0, 5.0, -math.pi / 2)
    path = hybrid_astar(start, goal, grid, turning_radius_m=RADIUS, reverse_allowed=False)
    check(path, start, goal, grid)
    assert not path.reverse.any() and path.cusps == 0


def test_a_larger_turning_radius_is_respected():
    grid = field(shape=(160, 160))
    start, goal = Pose2D(10.0, 10.0, 0.0), Pose2D(28.0, 28.0, math.pi / 2)
    path = hybrid_astar(start, goal, grid, turning_radius_m=7.0)
    check(path, start, goal, grid, radius=7.0)


def test_occupied_goal_and_start_are_reported():
    grid = field(boxes=[(12.0, 12.0, 16.0, 16.0)])
    with pytest.raises(PlanningError, match=r"goal pose \(14.00, 14.00.*occupied"):
        hybrid_astar(Pose2D(5, 5, 0), Pose2D(14, 14, 0), grid, turning_radius_m=RADIUS)
    with pytest.raises(PlanningError, match=r"start pose .* occupied"):
        hybrid_astar(Pose2D(12, 10, 0), Pose2D(25, 5, 0), grid, turning_radius_m=RADIUS)
    with pytest.raises(PlanningError, match="outside the grid"):
        hybrid_astar(Pose2D(5, 5, 0), Pose2D(45, 5, 0), grid, turning_radius_m=RADIUS)


def test_a_walled_in_goal_is_unreachable_with_a_reason():
    grid = field(
        boxes=[
            (17.0, 17.0, 29.0, 18.0),
            (17.0, 28.0, 29.0, 29.0),
            (17.0, 17.0, 18.0, 29.0),
            (28.0, 17.0, 29.0, 29.0),
        ]
    )
    with pytest.raises(PlanningError, match="no corridor wide enough"):
        hybrid_astar(Pose2D(6, 6, 0), Pose2D(23, 23, 0), grid, turning_radius_m=RADIUS)


def test_search_limits_give_their_reason():
    grid = field(shape=(160, 160), boxes=[(15.0, 0.0, 20.0, 32.0)])
    start, goal = Pose2D(8.0, 5.0, math.pi / 2), Pose2D(28.0, 5.0, -math.pi / 2)
    with pytest.raises(PlanningError, match=r"expansion limit \(30 expansions"):
        hybrid_astar(start, goal, grid, turning_radius_m=RADIUS, max_expansions=30)
    with pytest.raises(PlanningError, match="time budget"):
        hybrid_astar(start, goal, grid, turning_radius_m=RADIUS, time_budget_s=0.0)


def test_bad_arguments_are_input_errors():
    grid = field()
    with pytest.raises(InputError, match="turning_radius_m"):
        hybrid_astar(Pose2D(5, 5, 0), Pose2D(20, 5, 0), grid, turning_radius_m=0.0)
    bare = OccupancyGrid.from_occupied(np.zeros((40, 40), bool))
    with pytest.raises(InputError, match="footprint"):
        hybrid_astar(Pose2D(5, 5, 0), Pose2D(8, 5, 0), bare, turning_radius_m=RADIUS)


def random_field(seed: int, n_boxes: int) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    occ = np.zeros((120, 120), dtype=bool)
    for _ in range(n_boxes):
        x, y = rng.integers(0, 120, size=2)
        w, h = rng.integers(2, 14, size=2)
        occ[y : y + h, x : x + w] = True
    occ[4:40, 4:40] = False  # keep start and goal clear
    occ[80:116, 80:116] = False
    return OccupancyGrid.from_occupied(occ, footprint=FOOTPRINT)


@settings(max_examples=25)
@given(
    seed=st.integers(0, 100_000),
    n_boxes=st.integers(0, 40),
    goal_heading=st.sampled_from([0.0, math.pi / 2, math.pi, -math.pi / 2]),
    reverse=st.booleans(),
)
def test_random_obstacle_fields_give_free_paths_or_reasons(seed, n_boxes, goal_heading, reverse):
    grid = random_field(seed, n_boxes)
    start, goal = Pose2D(5.0, 5.0, 0.0), Pose2D(25.0, 25.0, goal_heading)
    try:
        path = hybrid_astar(
            start, goal, grid, turning_radius_m=RADIUS, reverse_allowed=reverse, max_expansions=4000
        )
    except PlanningError as exc:
        assert "no path" in str(exc) or "no corridor" in str(exc)
        return
    check(path, start, goal, grid)
    assert reverse or not path.reverse.any()
