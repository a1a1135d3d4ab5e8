from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from base.errors import InputError, PlanningError
from base.geometry import Pose2D
from skills.occupancy import OccupancyGrid
from skills.ompl_planner import ompl_plan
from tests.skills.bmsp_checks import assert_collision_free, assert_turning_radius

FOOTPRINT = (4.45, 3.17)
RADIUS = 4.0


def wall_grid() -> OccupancyGrid:
    occ = np.zeros((120, 120), dtype=bool)
    occ[0:80, 48:64] = True  # a wall x 12..16 m, y 0..20 m
    return OccupancyGrid.from_occupied(occ, footprint=FOOTPRINT)


START, GOAL = Pose2D(6.0, 5.0, math.pi / 2), Pose2D(23.0, 5.0, -math.pi / 2)


@pytest.mark.parametrize("planner", ["bitstar", "rrtstar"])
def test_sampling_planners_find_free_paths_in_the_reeds_shepp_space(planner):
    grid = wall_grid()
    path = ompl_plan(START, GOAL, grid, turning_radius_m=RADIUS, planner=planner, seed=3)
    assert path.planner == planner
    assert np.allclose(path.poses[0], [START.x, START.y, START.heading_rad])
    assert np.allclose(path.poses[-1, :2], [GOAL.x, GOAL.y])
    assert abs(math.remainder(path.poses[-1, 2] - GOAL.heading_rad, 2 * math.pi)) < 1e-6
    assert path.poses[:, 1].max() > 20.0
    assert_collision_free(path.poses, grid)
    assert_turning_radius(path.poses, RADIUS)
    assert path.length_m > 17.0 + 2 * 15.0  # at least round the wall


def test_the_same_seed_gives_the_same_path():
    grid = wall_grid()
    a = ompl_plan(START, GOAL, grid, turning_radius_m=RADIUS, seed=11)
    b = ompl_plan(START, GOAL, grid, turning_radius_m=RADIUS, seed=11)
    assert np.array_equal(a.poses, b.poses)
    assert a.expansions == b.expansions  # the same number of state checks


def test_forward_only_uses_dubins_curves():
    grid = wall_grid()
    path = ompl_plan(START, GOAL, grid, turning_radius_m=RADIUS, reverse_allowed=False, seed=5)
    assert not path.reverse.any()
    assert_collision_free(path.poses, grid)
    assert_turning_radius(path.poses, RADIUS)


def test_unreachable_and_occupied_goals_are_reported():
    occ = np.zeros((120, 120), dtype=bool)
    occ[:, 60:64] = True  # a wall across the whole site
    grid = OccupancyGrid.from_occupied(occ, footprint=FOOTPRINT)
    with pytest.raises(PlanningError, match=r"no exact solution after \d+ state checks"):
        ompl_plan(START, GOAL, grid, turning_radius_m=RADIUS, max_checks=3000, seed=2)
    with pytest.raises(PlanningError, match=r"goal pose .* occupied"):
        ompl_plan(START, Pose2D(15.0, 20.0, 0.0), grid, turning_radius_m=RADIUS)
    with pytest.raises(InputError, match="valid: bitstar, rrtstar"):
        ompl_plan(START, GOAL, grid, turning_radius_m=RADIUS, planner="prm")


def test_no_nanobind_leak_report_at_exit():
    code = textwrap.dedent("""
        import math
        import numpy as np
        from base.geometry import Pose2D
        from skills.occupancy import OccupancyGrid
        from skills.ompl_planner import ompl_plan
        from skills.hybrid_astar import hybrid_astar
        grid = OccupancyGrid.from_occupied(np.zeros((80, 80), bool), footprint=(4.45, 3.17))
        a, b = Pose2D(5, 5, 0), Pose2D(14, 12, math.pi / 2)
        ompl_plan(a, b, grid, turning_radius_m=4.0, seed=1)
        hybrid_astar(a, b, grid, turning_radius_m=4.0)
        print("planned")
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert out.returncode == 0, out.stderr
    assert "planned" in out.stdout
    assert "leaked" not in out.stderr
