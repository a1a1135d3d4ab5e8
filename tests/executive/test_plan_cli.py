"""`digsite plan` and the plan JSON."""

from __future__ import annotations

import json
import subprocess
import sys

from hypothesis import given
from hypothesis import strategies as st

from base.plan import Plan
from executive.planner import plan_task
from tests.executive.planner_strategies import machines, pile_tasks, trench_tasks


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True)


def test_plan_json_has_the_documented_fields(tmp_path):
    res = _cli(
        "plan",
        "examples/paper_large_pile.yaml",
        "--json",
        "-o",
        str(tmp_path / "p.json"),
        "--plot",
        str(tmp_path / "p.png"),
    )
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)  # stdout is only the JSON
    assert data["machine"] == "cat-365cl"
    assert len(data["task"]["zone_polygon_map"]) == 4
    rp = data["route_points"][0]
    for key in ("x", "y", "heading_rad", "subtasks", "kind", "move"):
        assert key in rp
    sub = rp["subtasks"][0]
    for key in (
        "shape",
        "alpha_rad",
        "beta",
        "r_min_m",
        "r_max_m",
        "target_height_m",
        "layer",
        "polygon_map",
    ):
        assert key in sub
    assert any(r["kind"] == "transit" and not r["subtasks"] for r in data["route_points"])
    assert json.loads((tmp_path / "p.json").read_text()) == data
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_plan_table_and_machine_override():
    res = _cli("plan", "examples/paper_pile.yaml", "--machine", "cat-365cl")
    assert res.returncode == 0, res.stderr
    assert "cat-365cl" in res.stdout and "route" in res.stdout


def test_machines_json():
    res = _cli("machines", "--json")
    names = {m["name"] for m in json.loads(res.stdout)}
    assert {"xcmg-xe490dk", "cat-365cl", "cat-320"} <= names


@given(st.data())
def test_plan_json_round_trip_is_lossless(data):
    model = data.draw(machines())
    task = data.draw(
        st.one_of(
            trench_tasks(model), pile_tasks(model, large=False), pile_tasks(model, large=True)
        )
    )
    plan = plan_task(task, model)
    text = plan.to_json()
    again = Plan.from_json(text)
    assert again == plan and again.to_json() == text
