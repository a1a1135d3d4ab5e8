"""The run summary's design-surface figures (``executive.report.tolerance_metrics``,
``task_design``): the share of the task zone within the tolerance of the design surface."""

from __future__ import annotations

import numpy as np
import pytest

from executive.kinds import parse_task_text
from executive.planner import plan_task
from executive.report import task_design, tolerance_metrics, zone_metrics
from sim.terrain import Terrain
from skills.catalogue import get_machine
from tests.executive.test_pit import pit_text


def _site():
    task = parse_task_text(pit_text())
    plan = plan_task(task, get_machine(task.machine))
    terrain = Terrain.flat(-6.0, -6.0, 12.0, 12.0, 0.1, height_m=0.0)
    return task, plan, terrain


def test_the_untouched_ground_is_within_tolerance_only_where_the_design_is():
    task, plan, terrain = _site()
    design, tol = task_design(terrain, task)
    assert tol == pytest.approx(0.1)
    assert design is not None and design.shape == terrain.heights.shape
    fit = tolerance_metrics(terrain, plan, design, tol)
    mask = terrain.mask_polygon(np.asarray(plan.task.zone_polygon_map))
    expected = float((np.abs(0.0 - design[mask]) <= tol).mean())
    assert fit["within_tolerance"] == pytest.approx(expected)
    assert 0.0 < fit["within_tolerance"] < 0.2  # the rim's thin band only
    assert fit["below_tolerance"] == 0.0
    assert fit["above_tolerance"] == pytest.approx(1.0 - expected)
    # the soil above the design is the pit's volume: floor 3 x 2, 0.6 deep, walls 1:2
    volume = zone_metrics(terrain, plan, design)["volume_above_goal_m3"]
    top, mid = (3.0 + 2.4) * (2.0 + 2.4), (3.0 + 1.2) * (2.0 + 1.2)
    exact = 0.6 / 6 * (6.0 + 4 * mid + top)  # the prismoidal formula, exact for planar walls
    assert volume == pytest.approx(exact, rel=0.01)


def test_the_dug_design_is_all_within_and_an_overcut_counts_below():
    task, plan, terrain = _site()
    design, tol = task_design(terrain, task)
    assert design is not None
    terrain.heights[:] = design
    assert tolerance_metrics(terrain, plan, design, tol)["within_tolerance"] == 1.0
    mask = terrain.mask_polygon(np.asarray(plan.task.zone_polygon_map))
    rows = np.flatnonzero(mask.any(axis=1))
    low = mask.copy()
    low[rows[len(rows) // 2] :, :] = False  # about half the zone's rows dug 0.3 m too deep
    terrain.heights[low] -= 0.3
    fit = tolerance_metrics(terrain, plan, design, tol)
    share = low.sum() / mask.sum()
    assert fit["below_tolerance"] == pytest.approx(share)
    assert fit["within_tolerance"] == pytest.approx(1.0 - share)
    assert fit["design_max_below_m"] == pytest.approx(0.3)


def test_a_kind_without_a_design_is_measured_against_its_target():
    text = (
        "kind: trench\nmachine: xcmg-xe490dk\nstart_m: [0, 0]\nheading_deg: 0\nlength_m: 4\n"
        "width_m: 1.5\ndepth_m: 1\ndump: {mode: fixed, point_base_m: [3.5, 5.5, 1.5]}\n"
    )
    task = parse_task_text(text)
    plan = plan_task(task, get_machine(task.machine))
    terrain = Terrain.flat(-10.0, -10.0, 25.0, 20.0, 0.1, height_m=0.0)
    design, tol = task_design(terrain, task)
    assert design is None and tol == task.end.margin_m
    assert tolerance_metrics(terrain, plan, None, tol)["within_tolerance"] == 0.0
    mask = terrain.mask_polygon(np.asarray(plan.task.zone_polygon_map))
    terrain.heights[mask] = -1.0
    assert tolerance_metrics(terrain, plan, None, tol)["within_tolerance"] == 1.0
