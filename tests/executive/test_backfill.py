"""The backfill task kind (docs/task-kinds.md): the dug trench and its heap of equal volume, the
division into route points, lifts and regions as properties over random trenches, and the
example in the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import TaskFileError
from base.tasks import DumpMode
from executive.kinds import parse_task_text, task_kind
from executive.kinds.backfill import CLEAR_M, shape_dug_trench
from executive.kinds.check import check_task_kind, plan_problems
from executive.kinds.grade import CUT_ALLOWANCE_M
from executive.planner import plan_task
from sim.terrain import Terrain
from skills.catalogue import get_machine

CAT_320 = get_machine("cat-320")


def backfill_text(**over: object) -> str:
    fields = {
        "kind": "backfill",
        "machine": "cat-320",
        "start_m": [0.0, 0.0],
        "heading_deg": 0.0,
        "length_m": 4.0,
        "width_m": 1.2,
        "depth_m": 0.8,
        "spoil_side": "left",
        "spoil_gap_m": 0.4,
        "spoil_height_m": 0.7,
        "lift_thickness_m": 0.4,
        "dump": {"mode": "floating", "points_map_m": [[5.0, -4.5, 1.2]]},
    } | over
    return yaml.safe_dump(fields)


@st.composite
def trenches(draw: st.DrawFn) -> str:
    return backfill_text(
        start_m=[draw(st.floats(-50, 50)), draw(st.floats(-50, 50))],
        heading_deg=draw(st.floats(-180, 180)),
        length_m=draw(st.floats(2.3, 3.5)),
        width_m=draw(st.floats(0.8, 1.5)),
        depth_m=draw(st.floats(0.3, 1.0)),
        spoil_side=draw(st.sampled_from(["left", "right"])),
        spoil_gap_m=draw(st.floats(0.0, 0.6)),
        spoil_height_m=draw(st.floats(0.5, 0.8)),
        lift_thickness_m=draw(st.floats(0.2, 0.6)),
    )


@settings(max_examples=10, deadline=None)
@given(trenches())
def test_the_heap_holds_what_the_trench_lost(text):
    task = parse_task_text(text)
    plan = plan_task(task, CAT_320)
    z = np.asarray(plan.task.zone_polygon_map)
    lo, hi = z.min(axis=0) - 3.0, z.max(axis=0) + 3.0
    terrain = Terrain.flat(lo[0], lo[1], *(hi - lo), 0.1, height_m=task.target_height_m)
    before = terrain.total_volume_m3(-5.0)
    shape_dug_trench(terrain, task, plan)
    trench = task.options.depth_m * task.zone.length_m * task.options.trench_v[1]
    trench -= task.options.depth_m * task.zone.length_m * task.options.trench_v[0]
    assert terrain.total_volume_m3(-5.0) == pytest.approx(before, abs=1e-6 * trench)
    assert terrain.heights.min() == pytest.approx(task.target_height_m - task.options.depth_m)


@settings(max_examples=15, deadline=None)
@given(trenches(), st.integers(0, 2**31 - 1))
def test_lifts_regions_and_route_points(text, seed):
    """Per band: the heap's layers from its top down to the ground (plus the MRSP's cut
    allowance), each dumping at the trench's centre in the band, then the trench back to the
    ground; the route points stand beyond the open trench's end; the regions cover the trench
    and the heap and stay in the zone."""
    task = parse_task_text(text)
    o, z = task.options, task.zone
    plan = plan_task(task, CAT_320)
    assert plan_problems(plan, CAT_320, ground_m=task.target_height_m) == []
    ground = task.target_height_m
    k = math.ceil(o.depth_m / o.lift_thickness_m - 1e-9)
    for rp in plan.route_points:
        u_rp = z.frame.to_local(np.array([[rp.pose.x, rp.pose.y]]))[0, 0]
        assert u_rp >= z.length_m + CAT_320.track_length_m / 2 + CLEAR_M - 1e-9
        heap, trench = rp.subtasks[:-1], rp.subtasks[-1]
        assert len(heap) == k
        targets = [s.target_height_m for s in heap]
        assert targets == sorted(targets, reverse=True)
        assert targets[-1] == pytest.approx(ground + CUT_ALLOWANCE_M)
        assert trench.target_height_m == pytest.approx(ground + CUT_ALLOWANCE_M)
        for s in heap:
            assert s.dump.mode is DumpMode.FLOATING
            u, v = z.frame.to_local(np.array([s.dump.points_map_m[0][:2]]))[0]
            assert o.trench_v[0] < v < o.trench_v[1] and 0 <= u <= z.length_m
    rng = np.random.default_rng(seed)
    for band in (o.trench_v, o.heap_v):
        u = rng.uniform(0, z.length_m, 300)
        v = rng.uniform(*band, 300)
        pts = z.frame.to_map(np.column_stack([u, v]))
        covered = np.zeros(len(u), dtype=bool)
        for s in plan.subtasks:
            covered |= s.region.contains(pts, tol_m=1e-6)
        assert covered.all()


def test_refusals_name_the_field():
    with pytest.raises(TaskFileError, match="length_m"):
        plan_task(parse_task_text(backfill_text(length_m=9.0)), CAT_320)
    with pytest.raises(TaskFileError, match="spoil_height_m"):
        parse_task_text(backfill_text(length_m=1.0))
    with pytest.raises(TaskFileError, match="spoil_side"):
        parse_task_text(backfill_text(spoil_side="up"))


def test_backfill_runs_a_dig_cycle():
    """The example in the simulator for 120 s: no error, a dig cycle done (the whole run to
    SUCCESS is ``digsite bench task_kinds``)."""
    assert check_task_kind(task_kind("backfill"), simulate_s=120.0) == []
