"""The high-level task planner's geometry convention (docs/planner-geometry.md), as properties."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.geometry import points_in_polygon
from base.plan import Plan, RouteKind, SegmentKind
from executive.kinds import load_task
from executive.planner import plan_task
from tests.executive.planner_strategies import machines, pile_tasks, trench_tasks

TOL = 1e-6


def zone_samples(task, rng, n=1500):
    """Random points of the zone plus its corners and edge midpoints (map frame)."""
    z = task.zone
    u = np.concatenate(
        [
            rng.uniform(0, z.length_m, n),
            [0, 0, z.length_m, z.length_m, z.length_m / 2, z.length_m / 2, 0, z.length_m],
        ]
    )
    v = np.concatenate(
        [
            rng.uniform(-z.width_m / 2, z.width_m / 2, n),
            [
                -z.width_m / 2,
                z.width_m / 2,
                -z.width_m / 2,
                z.width_m / 2,
                -z.width_m / 2,
                z.width_m / 2,
                0,
                0,
            ],
        ]
    )
    return z.frame.to_map(np.stack([u, v], axis=1))


def covered(plan, pts):
    hit = np.zeros(len(pts), dtype=bool)
    for s in plan.subtasks:
        hit |= s.region.contains(pts, tol_m=TOL)
    return hit


def check_common(plan: Plan, task, model, seed=0):
    rng = np.random.default_rng(seed)
    pts = zone_samples(task, rng)
    hit = covered(plan, pts)
    assert hit.all(), f"{(~hit).sum()} zone points uncovered, e.g. {pts[~hit][:3]}"
    zone = task.zone.polygon_map()
    for s in plan.subtasks:
        r = s.region
        # inside the machine's digging band
        assert r.r_min_m >= model.r_min_m - TOL and r.r_max_m <= model.r_max_m + TOL
        assert r.r_min_m < r.r_max_m
        # never beyond the zone (the convention is stricter than "by more than r_o")
        assert points_in_polygon(np.asarray(r.polygon_map), zone, tol_m=1e-6).all()
    # the nominal base path is continuous and its arcs respect the soft-ground turning radius
    for prev, rp in itertools.pairwise(plan.route_points):
        segs = rp.move.path
        assert segs, f"route point {rp.index} has no nominal path"
        assert math.dist((segs[0].start.x, segs[0].start.y), (prev.pose.x, prev.pose.y)) < 1e-6
        assert math.dist((segs[-1].end.x, segs[-1].end.y), (rp.pose.x, rp.pose.y)) < 1e-6
        for a, b in itertools.pairwise(segs):
            assert math.dist((a.end.x, a.end.y), (b.start.x, b.start.y)) < 1e-6
        for seg in segs:
            if seg.kind is SegmentKind.ARC:
                assert seg.radius_m >= model.min_turning_radius_soft_m - 1e-9
    assert Plan.from_json(plan.to_json()) == plan


def along(rp_pose, region_pose_heading, p):
    return (p[0] - rp_pose.x) * math.cos(region_pose_heading) + (p[1] - rp_pose.y) * math.sin(
        region_pose_heading
    )


@given(st.data())
def test_trench_geometry(data):
    model = data.draw(machines())
    task = data.draw(trench_tasks(model))
    plan = plan_task(task, model)
    d = model.d_m
    assert len(plan.route_points) == math.ceil(task.zone.length_m / d - 1e-9)
    check_common(plan, task, model)
    # consecutive rectangles overlap by exactly r_o along the trench
    z = task.zone
    for a, b in itertools.pairwise(plan.route_points):
        ra, rb = a.subtasks[0].region, b.subtasks[0].region
        ua = z.frame.to_local(np.array([[a.pose.x, a.pose.y]]))[0, 0]
        ub = z.frame.to_local(np.array([[b.pose.x, b.pose.y]]))[0, 0]
        far_a, near_b = ua - ra.r_min_m, ub - rb.r_max_m  # u of a's near end, b's remote end
        assert ub - ua == pytest.approx(d, abs=1e-9)
        assert far_a - near_b == pytest.approx(model.r_o_m, abs=1e-9)
        assert b.move.path[0].reverse  # backward movement


@given(st.data())
def test_pile_geometry(data):
    model = data.draw(machines())
    task = data.draw(pile_tasks(model, large=False))
    plan = plan_task(task, model)
    assert plan.task.kind == "pile"
    check_common(plan, task, model)
    check_columns(plan, task, model)


@given(st.data())
def test_large_pile_geometry(data):
    model = data.draw(machines())
    task = data.draw(pile_tasks(model, large=True))
    plan = plan_task(task, model)
    assert plan.task.kind == "large_pile" and plan.task.columns >= 2
    check_common(plan, task, model)
    check_columns(plan, task, model)
    transit = [rp for rp in plan.route_points if rp.kind is RouteKind.TRANSIT]
    assert len(transit) == plan.task.columns - 1 and all(not rp.subtasks for rp in transit)


def check_columns(plan, task, model):
    """Per column: spacing d, r_o overlap on the centreline, and n = ceil(l/d) unless the far
    corners need more, in which case one route point fewer would leave them uncovered."""
    d, length = model.d_m, task.zone.length_m
    n_paper = max(1, math.ceil(length / d - 1e-9))
    columns, current = [], []
    for rp in plan.route_points:
        if rp.kind is RouteKind.TRANSIT:
            columns.append(current)
            current = []
        else:
            current.append(rp)
    columns.append(current)
    assert len(columns) == plan.task.columns
    for col in columns:
        for a, b in itertools.pairwise(col):
            assert math.dist((a.pose.x, a.pose.y), (b.pose.x, b.pose.y)) == pytest.approx(
                d, abs=1e-9
            )
            ra, rb = a.subtasks[0].region, b.subtasks[0].region
            assert (ra.r_max_m - (d + rb.r_min_m)) == pytest.approx(
                model.r_o_m, abs=1e-9
            ) or b is col[-1]
        assert len(col) >= n_paper
        if len(col) > n_paper:
            last = col[-1]
            trimmed = [s for rp in col[:-1] for s in rp.subtasks]
            far = [
                p for p in task.zone.polygon_map() if along(last.pose, last.pose.heading_rad, p) > 0
            ]  # the corners ahead
            assert not all(
                any(s.region.contains(np.array([p]), tol_m=TOL)[0] for s in trimmed) for p in far
            ), "an extra route point was added that was not needed"


def test_paper_route_point_counts():
    """The paper's experiments: 5 trench route points, 4 pile route points (section 5)."""
    from skills.catalogue import get_machine

    trench = load_task("examples/paper_trench.yaml")
    pile = load_task("examples/paper_pile.yaml")
    assert len(plan_task(trench, get_machine(trench.machine)).route_points) == 5
    assert len(plan_task(pile, get_machine(pile.machine)).route_points) == 4


@pytest.mark.parametrize(
    "name", ["paper_trench", "paper_pile", "paper_large_pile", "paper_large_pile_sim"]
)
def test_examples_cover_their_zones(name):
    from skills.catalogue import get_machine

    task = load_task(f"examples/{name}.yaml")
    model = get_machine(task.machine)
    check_common(plan_task(task, model), task, model)


def test_large_pile_uturn_is_semicircle_or_omega():
    from skills.catalogue import get_machine

    for name, arcs in (("paper_large_pile", 1), ("paper_large_pile_sim", 3)):
        task = load_task(f"examples/{name}.yaml")
        plan = plan_task(task, get_machine(task.machine))
        turn = [
            rp
            for rp in plan.route_points
            if rp.move.path and rp.move.path[0].kind is SegmentKind.ARC
        ]
        assert len(turn) == 1 and len(turn[0].move.path) == arcs
        total = sum(s.sweep_rad for s in turn[0].move.path)
        assert abs(abs(total) - math.pi) < 1e-9
