"""The grade task kind (docs/task-kinds.md): its division into cells and route points, the
borrow plan from its survey, as properties over random pads; the example in the simulator."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import TaskFileError
from base.tasks import DumpMode
from executive.kinds import parse_task_text, task_kind
from executive.kinds.check import check_task_kind, plan_problems
from executive.kinds.grade import CUT_ALLOWANCE_M, design_uv, existing_uv, grade_cells
from executive.planner import plan_task
from skills.catalogue import get_machine

CAT_320 = get_machine("cat-320")


def grade_text(**over: object) -> str:
    fields = {
        "kind": "grade",
        "machine": "cat-320",
        "centre_m": [0.0, 0.0],
        "heading_deg": 0.0,
        "length_m": 6.0,
        "width_m": 4.0,
        "long_slope_percent": 2.0,
        "cross_slope_percent": -2.0,
        "existing": {"relief_m": 0.3, "bias_m": 0.03, "seed": 7},
        "tolerance_m": 0.05,
        "dump": {"mode": "floating", "points_map_m": [[3.0, -6.0, 1.2]]},
    } | over
    return yaml.safe_dump(fields)


@st.composite
def pads(draw: st.DrawFn) -> str:
    return grade_text(
        centre_m=[draw(st.floats(-50, 50)), draw(st.floats(-50, 50))],
        heading_deg=draw(st.floats(-180, 180)),
        length_m=draw(st.floats(1.0, 14.0)),
        width_m=draw(st.floats(1.0, 8.0)),
        long_slope_percent=draw(st.floats(-2.0, 2.0)),
        cross_slope_percent=draw(st.floats(-2.0, 2.0)),
        existing={
            "relief_m": draw(st.floats(0.0, 0.4)),
            "bias_m": draw(st.floats(-0.1, 0.1)),
            "seed": draw(st.integers(0, 1000)),
        },
    )


@settings(max_examples=15, deadline=None)
@given(pads(), st.integers(0, 2**31 - 1))
def test_cells_cover_the_pad_once_and_their_targets_meet_the_tolerance(text, seed):
    """The cells tile the pad; at slopes up to 2 % each cell's constant target is within its
    stated deviation of the design at any point of it, and that within the 0.05 m tolerance."""
    task = parse_task_text(text)
    z = task.zone
    cells = [c for row in grade_cells(task, CAT_320) for c in row]
    assert sum((c.u1 - c.u0) * (c.v1 - c.v0) for c in cells) == pytest.approx(
        z.length_m * z.width_m
    )
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, z.length_m, 500)
    v = rng.uniform(-z.width_m / 2, z.width_m / 2, 500)
    owners = np.zeros(len(u), dtype=int)
    for c in cells:
        inside = (u >= c.u0) & (u < c.u1) & (v >= c.v0) & (v < c.v1)
        owners += inside
        dev = np.abs(design_uv(task, u[inside], v[inside]) - c.target_m)
        assert dev.size == 0 or dev.max() <= c.max_deviation_m + 1e-6
        assert c.max_deviation_m <= task.options.tolerance_m
    assert (owners == 1).all()


@settings(max_examples=15, deadline=None)
@given(pads())
def test_the_plan_borrows_from_cuts_and_grades_every_cell(text):
    """Every cell gets a back-to-grade sub-task at its target (plus the MRSP's cut allowance);
    a cut dumping into the pad dumps at the deepest point of another cell of its band that has
    room; what the plan borrows is at most what the survey has to cut and room to fill; the
    regions are in reach."""
    task = parse_task_text(text)
    plan = plan_task(task, CAT_320)
    assert plan_problems(plan, CAT_320, ground_m=task.options.design_height_m) == []
    rows = grade_cells(task, CAT_320)
    cells = [c for row in rows for c in row]
    back = [s for s in plan.subtasks if s.layer == 2]
    assert sorted(round(s.target_height_m, 6) for s in back) == sorted(
        round(c.target_m + CUT_ALLOWANCE_M, 6) for c in cells
    )
    z = task.zone
    for rp, row in zip(plan.route_points, rows, strict=True):
        for sub in rp.subtasks:
            if sub.layer != 1 or sub.dump.mode is not DumpMode.FLOATING:
                continue
            x, y, _ = sub.dump.points_map_m[0]
            if [x, y] == list(task.dump.points_map_m[0][:2]):
                continue  # to the spoil
            u, v = z.frame.to_local(np.array([[x, y]]))[0]
            into = [c for c in row if c.u0 <= u <= c.u1 and c.v0 <= v <= c.v1]
            assert into and into[0].deficit_m3 > 0
            assert existing_uv(task, u, v) < into[0].target_m
    p = plan.parameters
    assert p["planned_borrow_m3"] <= min(p["survey_cut_m3"], p["survey_fill_m3"]) + 1e-9


def test_refusals_name_the_field():
    with pytest.raises(TaskFileError, match="width_m"):
        plan_task(parse_task_text(grade_text(width_m=9.5)), CAT_320)
    with pytest.raises(TaskFileError, match="dump"):
        plan_task(
            parse_task_text(grade_text(dump={"mode": "fixed", "point_base_m": [3, 5, 1]})),
            CAT_320,
        )
    with pytest.raises(TaskFileError, match="long_slope_percent"):
        parse_task_text(grade_text(long_slope_percent=20.0))


def test_grade_runs_a_dig_cycle():
    """The example in the simulator for 120 s: no error, a dig cycle done (the whole run to
    SUCCESS is ``digsite bench task_kinds``)."""
    assert check_task_kind(task_kind("grade"), simulate_s=120.0) == []
