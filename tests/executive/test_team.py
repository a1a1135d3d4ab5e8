"""One task divided between excavators (executive/team.py): shares cover the plan with no gap
and no overlap, are contiguous, balanced by volume, and each compiles into a tree."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from base.errors import DigsiteError, InputError
from base.plan import Plan
from executive.compiler import compile_plan
from executive.kinds import load_task
from executive.planner import plan_task
from executive.team import divide_plan, subtask_volumes
from skills.catalogue import get_machine
from tests.executive.planner_strategies import machines, pile_tasks

EXAMPLES = "examples"


def _plan(name: str) -> Plan:
    task = load_task(f"{EXAMPLES}/{name}.yaml")
    return plan_task(task, get_machine(task.machine))


def check_shares(plan: Plan, team: list[str]) -> None:
    shares = divide_plan(plan, team)
    assert [s.excavator for s in shares] == team
    # every sub-task in exactly one share, every route point in one share, in order
    ids = [sid for s in shares for sid in s.subtask_ids]
    assert sorted(ids) == sorted(s.id for s in plan.subtasks) and len(set(ids)) == len(ids)
    indices = [i for s in shares for i in s.route_points]
    assert indices == list(range(len(plan.route_points)))
    for s in shares:
        assert s.plan.subtasks, f"{s.excavator} has nothing to do"
        assert [rp.index for rp in s.plan.route_points] == list(range(len(s.route_points)))
        assert Plan.from_json(s.plan.to_json()) == s.plan
    # the min-max contiguous partition: no share above the mean by more than one unit's volume
    volumes = subtask_volumes(plan)
    per_rp = [sum(volumes[x.id] for x in rp.subtasks) for rp in plan.route_points]
    total = sum(per_rp)
    assert sum(s.volume_m3 for s in shares) == pytest.approx(total)
    assert max(s.volume_m3 for s in shares) <= total / len(team) + max(per_rp) + 1e-9


@pytest.mark.parametrize("team", [["exc1", "exc2"], ["exc1", "exc2", "exc3"]])
def test_the_large_pile_divides_within_15_percent(team: list[str]) -> None:
    # the paper's 36 x 22.5 m pile for the 365C L: 31 route points, fine enough to balance
    plan = _plan("paper_large_pile")
    check_shares(plan, team)
    vols = [s.volume_m3 for s in divide_plan(plan, team)]
    mean = sum(vols) / len(vols)
    assert (max(vols) - min(vols)) / mean <= 0.15, vols


@pytest.mark.parametrize("name", ["paper_trench", "paper_pile", "paper_large_pile"])
def test_the_paper_tasks_divide_between_two(name: str) -> None:
    check_shares(_plan(name), ["exc1", "exc2"])


def test_each_share_compiles_into_its_own_tree() -> None:
    for share in divide_plan(_plan("paper_large_pile_sim"), ["exc1", "exc2"]):
        tree = compile_plan(share.plan, namespace=f"/{share.excavator}/")
        assert tree.name == "mission"


def test_a_team_larger_than_the_plan_is_refused() -> None:
    with pytest.raises(InputError, match="fewer than the team"):
        divide_plan(_plan("paper_pile"), [f"exc{i}" for i in range(20)])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), k=st.integers(2, 4))
def test_random_piles_divide_without_gap_or_overlap(data: st.DataObject, k: int) -> None:
    model = data.draw(machines())
    task = data.draw(pile_tasks(model, large=data.draw(st.booleans())))
    try:
        plan = plan_task(task, model)
    except DigsiteError:
        return  # a zone this machine cannot work: the planner's own tests cover the refusal
    if sum(1 for rp in plan.route_points if rp.subtasks) < k:
        return
    check_shares(plan, [f"exc{i}" for i in range(k)])
