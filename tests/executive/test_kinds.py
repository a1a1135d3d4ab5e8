"""The task-kind registry: every registered kind passes the conformance check, and the engine
finds kinds only through the registry."""

from __future__ import annotations

from dataclasses import replace

import pytest

from base.errors import InputError, RegistryError
from executive.kinds import TASK_KINDS, parse_task_text, register_task_kind, task_kind
from executive.kinds.check import check_task_kind
from executive.planner import plan_task
from skills.catalogue import get_machine

PILE = """\
kind: pile
machine: xcmg-xe490dk
zone: {corner_m: [0.0, -2.8], heading_deg: 0.0, length_m: 8.0, width_m: 5.6}
material_top_m: 0.5
dump: {mode: fixed, point_base_m: [0.0, -7.0, 1.0]}
"""


@pytest.mark.parametrize("name", TASK_KINDS.names())
def test_every_registered_kind_conforms(name: str) -> None:
    assert check_task_kind(task_kind(name)) == []


def test_a_kind_runs_in_the_simulator() -> None:
    # the check's last step: 60 simulated seconds of the paper pile, at least one dig cycle
    assert check_task_kind(task_kind("pile"), simulate_s=60.0) == []


def test_unknown_kind_lists_the_registered_ones() -> None:
    with pytest.raises(
        InputError, match=r"kind.*valid: backfill, grade, large_pile, pile, pit, trench"
    ):
        parse_task_text(PILE.replace("kind: pile", "kind: heap"), "t.yaml")


def test_a_kind_cannot_be_registered_twice() -> None:
    with pytest.raises(RegistryError, match="'pile' is already registered"):
        register_task_kind(task_kind("pile"))


def test_a_kind_registered_at_run_time_is_parsed_and_planned() -> None:
    spec = replace(task_kind("pile"), name="heap", summary="a pile by another name")
    register_task_kind(spec)
    try:
        task = parse_task_text(PILE.replace("kind: pile", "kind: heap"), "t.yaml")
        plan = plan_task(task, get_machine(task.machine))
        assert task.kind == "heap" and plan.task.requested_kind == "heap" and plan.subtasks
    finally:
        TASK_KINDS.unregister("heap")


def test_a_pile_parsed_from_a_file_is_planned_as_a_pile() -> None:
    # kinds are compared by value: a name parsed from YAML is another str object than the
    # module's constant (an `is` there planned piles with a large pile's sector parts)
    task = parse_task_text(PILE, "t.yaml")
    plan = plan_task(task, get_machine(task.machine))
    assert plan.task.kind == "pile"
    assert plan.parameters["sectors_per_route_point"] == 1.0
