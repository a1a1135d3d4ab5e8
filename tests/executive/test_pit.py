"""The pit task kind (docs/task-kinds.md): its division into cells, route points and regions as
properties over random pits, its conformance, and its design surface in a run's summary."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import TaskFileError
from executive.kinds import parse_task_text, task_kind
from executive.kinds.check import check_task_kind, plan_problems
from executive.kinds.pit import final_target_uv, pit_design, pit_height_uv, pit_levels
from executive.planner import plan_task
from skills.catalogue import get_machine

CAT_320 = get_machine("cat-320")


def pit_text(**over: object) -> str:
    fields = {
        "kind": "pit",
        "machine": "cat-320",
        "centre_m": [0.0, 0.0],
        "heading_deg": 0.0,
        "floor_length_m": 3.0,
        "floor_width_m": 2.0,
        "depth_m": 0.6,
        "wall_slope_h_per_v": 2.0,
        "tolerance_m": 0.1,
        "dump": {"mode": "fixed", "point_base_m": [3.5, 5.0, 1.2]},
    } | over
    import yaml

    return yaml.safe_dump(fields)


@st.composite
def pits(draw: st.DrawFn) -> str:
    """Pits a Cat 320 digs from its rim: at most 8.8 m wide at the ground, 1.2 m deep."""
    return pit_text(
        centre_m=[draw(st.floats(-50, 50)), draw(st.floats(-50, 50))],
        heading_deg=draw(st.floats(-180, 180)),
        floor_length_m=draw(st.floats(1.0, 12.0)),
        floor_width_m=draw(st.floats(1.6, 4.0)),
        depth_m=draw(st.floats(0.3, 1.2)),
        wall_slope_h_per_v=draw(st.floats(0.5, 2.0)),
        tolerance_m=draw(st.floats(0.05, 0.2)),
    )


def uv_samples(task, rng, n=600):
    z = task.zone
    u = np.concatenate([rng.uniform(0, z.length_m, n), [0, z.length_m, 0, z.length_m]])
    v = np.concatenate([rng.uniform(-z.width_m / 2, z.width_m / 2, n), [-1, -1, 1, 1]])
    v[-4:] *= z.width_m / 2
    return u, v


@settings(max_examples=15, deadline=None)
@given(pits(), st.integers(0, 2**31 - 1))
def test_levels_meet_the_design_within_half_a_step(text, seed):
    """The deepest level box holding a point (its final target) is within h/2 of the design
    there: the tolerance, with the default step of twice the tolerance. Boxes nest; the last
    is the floor at the floor height; every point of the pit is in the first box."""
    task = parse_task_text(text)
    o = task.options
    levels = pit_levels(task)
    h = o.depth_m / (len(levels) - 1)
    assert h <= o.step_height_m + 1e-9
    assert levels[-1].target_m == task.target_height_m
    u0, u1, _, _ = levels[-1].box(task.zone)
    assert u1 - u0 == pytest.approx(o.floor_length_m)
    for a, b in itertools.pairwise(levels):
        assert b.inset_m > a.inset_m and b.target_m < a.target_m
    u, v = uv_samples(task, np.random.default_rng(seed))
    final = final_target_uv(task, u, v)
    assert not np.isnan(final).any()
    dev = np.abs(pit_height_uv(task, u, v) - final)
    assert dev.max() <= h / 2 + 1e-9
    assert dev.max() <= o.tolerance_m + 1e-9


@settings(max_examples=15, deadline=None)
@given(pits(), st.integers(0, 2**31 - 1))
def test_regions_cover_the_pit_and_reach(text, seed):
    """Every point of the pit lies in a region of its own (final) level, but for slivers at
    most hypot(r_max, w/2) - r_max deep at the far ends of the boxes inside the far wall
    (where the arc keeps out of the ring above); regions stay within the pit but for the rim
    beyond the start edge; each lies in its route point's band and within the arm's reach."""
    task = parse_task_text(text)
    plan = plan_task(task, CAT_320)
    assert plan_problems(plan, CAT_320, ground_m=task.top_height_m) == []
    assert plan.parameters["contain_bucket"] == 1.0
    z = task.zone
    levels = pit_levels(task)
    u, v = uv_samples(task, np.random.default_rng(seed))
    pts = z.frame.to_map(np.column_stack([u, v]))
    final = final_target_uv(task, u, v)
    own = np.zeros(len(pts), dtype=bool)
    any_region = np.zeros(len(pts), dtype=bool)
    rim = math.hypot(CAT_320.r_max_m, z.width_m / 2) - CAT_320.r_max_m
    for sub in plan.subtasks:
        inside = sub.region.contains(pts, tol_m=1e-6)
        any_region |= inside
        own |= inside & (np.abs(final - sub.target_height_m) < 1e-6)
        local = z.frame.to_local(np.asarray(sub.region.polygon_map))
        assert local[:, 0].max() <= z.length_m + 1e-6
        assert np.abs(local[:, 1]).max() <= z.width_m / 2 + 1e-6
        assert local[:, 0].min() >= -rim - 0.1 - 1e-6
    assert any_region.all(), f"{(~any_region).sum()} points of the pit in no region"
    if (~own).any():
        inset = {round(lv.target_m, 6): lv.inset_m for lv in levels}
        depth_in = u[~own] - np.array([inset[round(f, 6)] for f in final[~own]])
        assert depth_in.min() >= -1e-6
        assert depth_in.max() <= rim + 1e-6, "a point far from a box's far end misses its level"
    for rp in plan.route_points:
        u_rp = float(z.frame.to_local(np.array([[rp.pose.x, rp.pose.y]]))[0, 0])
        for sub in rp.subtasks:
            local = z.frame.to_local(np.asarray(sub.region.polygon_map))
            assert u_rp - local[:, 0].max() >= CAT_320.r_min_m - 1e-6  # near end in the band
            assert sub.region.r_max_m <= math.hypot(CAT_320.r_max_m, z.width_m / 2) + 1e-6


def test_design_surface_in_the_map_frame():
    task = parse_task_text(pit_text(heading_deg=90.0, centre_m=[10.0, 5.0]))
    o = task.options
    x = np.array([10.0, 10.0, 10.0 + o.floor_width_m / 2 + o.wall_m / 2, 30.0])
    y = np.array([5.0, 5.0 + o.floor_length_m / 2 + o.wall_m, 5.0, 5.0])
    z = pit_design(task, x, y)
    assert z == pytest.approx([-0.6, 0.0, -0.3, 0.0])


def test_refusals_name_the_field():
    with pytest.raises(TaskFileError, match="floor_width_m"):
        plan_task(parse_task_text(pit_text(floor_width_m=1.2)), CAT_320)
    with pytest.raises(TaskFileError, match="floor_width_m"):
        plan_task(parse_task_text(pit_text(floor_width_m=7.0)), CAT_320)
    with pytest.raises(TaskFileError, match="benches dug from inside the pit"):
        plan_task(parse_task_text(pit_text(depth_m=6.0, wall_slope_h_per_v=0.2)), CAT_320)
    with pytest.raises(TaskFileError, match="wall_slope_h_per_v"):
        parse_task_text(pit_text(wall_slope_h_per_v=0.0))


def test_pit_conforms():
    assert check_task_kind(task_kind("pit")) == []


def test_pit_runs_a_dig_cycle():
    """The example in the simulator for 120 s: no error, a dig cycle done (the whole run to
    SUCCESS is ``digsite bench task_kinds``)."""
    assert check_task_kind(task_kind("pit"), simulate_s=120.0) == []
