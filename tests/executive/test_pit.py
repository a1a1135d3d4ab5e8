"""The pit task kind (docs/task-kinds.md): its division into cells, route points and regions as
properties over random pits, its conformance, and its design surface in a run's summary."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import TaskFileError
from executive.kinds import parse_task_text, task_kind
from executive.kinds.check import check_task_kind, plan_problems
from executive.kinds.pit import END_SHRINK_M, final_target_uv, pit_design, pit_height_uv, pit_levels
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
def test_regions_and_what_their_digs_reach_cover_the_pit(text, seed):
    """Each level's regions lie inside its box, shrunk by what a dig takes beyond the highest
    point it aims at (half a bucket across, the 0.5 m attack offset along); grown back by that,
    the regions of a point's own (final) level hold every point of the pit. Each region lies in
    its route point's band, r_min..r_max ahead of it, within the arm's reach at its target."""
    task = parse_task_text(text)
    plan = plan_task(task, CAT_320)
    assert plan_problems(plan, CAT_320, ground_m=task.top_height_m) == []
    assert plan.parameters["contain_bucket"] == 0.0
    z = task.zone
    levels = {round(lv.target_m, 6): lv for lv in pit_levels(task)}
    u, v = uv_samples(task, np.random.default_rng(seed))
    final = final_target_uv(task, u, v)
    reached = np.zeros(len(u), dtype=bool)
    side, along = CAT_320.bucket_width_m / 2 + 1e-6, END_SHRINK_M + 1e-6
    for rp in plan.route_points:
        u_rp = float(z.frame.to_local(np.array([[rp.pose.x, rp.pose.y]]))[0, 0])
        for sub in rp.subtasks:
            local = z.frame.to_local(np.asarray(sub.region.polygon_map))
            lo, hi = local.min(axis=0), local.max(axis=0)
            b_u0, b_u1, b_v0, b_v1 = levels[round(sub.target_height_m, 6)].box(z)
            assert b_u0 - 1e-6 <= lo[0] and hi[0] <= b_u1 + 1e-6
            assert b_v0 - 1e-6 <= lo[1] and hi[1] <= b_v1 + 1e-6
            assert u_rp - hi[0] >= CAT_320.r_min_m - 1e-6
            assert u_rp - lo[0] <= CAT_320.r_max_m + 1e-6
            reached |= (
                (np.abs(final - sub.target_height_m) < 1e-6)
                & (u >= lo[0] - along)
                & (u <= hi[0] + along)
                & (v >= lo[1] - side)
                & (v <= hi[1] + side)
            )
    assert reached.all(), f"{(~reached).sum()} points of the pit beyond their level's digs"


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


def test_pit_runs_a_dig_cycle():
    """The example in the simulator for 120 s: no error, a dig cycle done (the whole run to
    SUCCESS is ``digsite bench task_kinds``)."""
    assert check_task_kind(task_kind("pit"), simulate_s=120.0) == []
