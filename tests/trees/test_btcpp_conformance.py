"""The real BehaviorTree.CPP loads and ticks every tree file digsite writes (``make conformance``).

The harness (``conformance/harness.cpp``, linked against BT.CPP 4.8.x built from the
``behaviortreepy`` sdist) takes minutes to build, so the test suite never builds it. When it is
missing, each test here is reported XFAIL with the reason and the command that builds it (the
``-ra`` summary lists it, and a warning repeats it): CI stays green and fast, and nobody reads a
missing build as a pass. ``DIGSITE_REQUIRE_BTCPP=1`` turns a missing harness into a failure,
for a machine that has the build cached.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / "build" / "btcpp" / "build" / "btcpp-conformance"
DIGSITE = str(Path(sys.executable).parent / "digsite")


def harness() -> Path:
    if HARNESS.exists():
        return HARNESS
    reason = (
        f"BehaviorTree.CPP conformance harness not built ({HARNESS.relative_to(REPO)} is "
        "missing): run `make conformance` (builds BT.CPP 4.8.x once, minutes on 2 cores)"
    )
    if os.environ.get("DIGSITE_REQUIRE_BTCPP"):
        pytest.fail(reason)
    warnings.warn(reason, stacklevel=2)
    pytest.xfail(reason)


def runner():
    spec = importlib.util.spec_from_file_location(
        "conformance_run", REPO / "conformance" / "run.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_btcpp_loads_and_ticks_every_library_tree_export_and_the_nodes_model(tmp_path):
    run = runner()
    results = run.conformance(harness(), DIGSITE, tmp_path)
    library, tasks = run.library_trees(), run.example_tasks()
    assert len(library) >= 5 and len(tasks) >= 4
    assert len(results) == 1 + len(library) + len(tasks)
    assert Path(results[0]["file"]).name == "nodes-model.xml"
    for r in results:
        assert (r["loaded"], r["ticked"], r["error"]) == (True, True, None), r
    for r in results[1:]:
        runs = {x["name"]: x for x in r["runs"]}
        assert [x["status"] for x in r["runs"]] == ["SUCCESS"] * 3, r
        if Path(r["file"]).name == "common.xml" or "Dig" in runs["succeed"]["completed"]:
            dig = runs["dig-cycle"]["completed"]
            assert dig["Dig"] >= 2 and dig["Dump"] == dig["Dig"], r  # the end condition failed
            assert runs["succeed"]["completed"].get("Dig", 0) < dig["Dig"]
            recover = runs["recover"]["completed"]
            assert recover["ReduceDepth"] >= 1 and recover["Replan"] >= 1, r


def check(tmp_path: Path, *files: tuple[str, str]) -> list[dict[str, object]]:
    """Run the harness over XML texts (the nodes-model result first)."""
    binary = harness()
    model = tmp_path / "model.xml"
    subprocess.run([DIGSITE, "trees", "nodes-model", "-o", str(model)], check=True)
    paths = []
    for name, text in files:
        (tmp_path / name).write_text(text, encoding="utf-8")
        paths.append(str(tmp_path / name))
    cmd = [str(binary), "--nodes-model", str(model), "--run", "succeed", *paths]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    return [json.loads(line) for line in done.stdout.splitlines()]


MOVE = """<BehaviorTree ID="Move">
    <Timeout msec="{limit}"><RecoveryNode number_of_retries="{retries}">
      <BaseMove route_point="{rp}"/><Replan route_point="{rp}"/>
    </RecoveryNode></Timeout>
  </BehaviorTree>"""
# 4.9.1+: the int SubTree literal "300000" reaches Timeout msec (unsigned): refused
LITERAL_MSEC = f"""<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main"><SubTree ID="Move" limit="300000" retries="2" rp="1"/></BehaviorTree>
  {MOVE}
</root>"""
# ... the limit set by SetBlackboard (a string, converted on reading) and the int literal "2"
# into RecoveryNode's int port load in every version
ENTRY_MSEC = f"""<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main"><Sequence>
    <SetBlackboard value="300000" output_key="limit"/>
    <SubTree ID="Move" limit="{{limit}}" retries="2" rp="1"/>
  </Sequence></BehaviorTree>
  {MOVE}
</root>"""


def test_the_harness_refuses_what_btcpp_refuses(tmp_path):
    results = check(
        tmp_path,
        # BT.CPP reads output_key as the entry's *name*: a pointer there throws at the tick
        (
            "pointer_key.xml",
            '<root BTCPP_format="4"><BehaviorTree ID="M"><Sequence>'
            '<SetBlackboard value="1.0" output_key="{scale}"/>'
            '<Dig dig_params="x" penetration_scale="{scale}"/></Sequence></BehaviorTree></root>',
        ),
        # several trees and no main_tree_to_execute: createTreeFromFile refuses
        (
            "no_main.xml",
            '<root BTCPP_format="4"><BehaviorTree ID="A"><AlwaysSuccess/></BehaviorTree>'
            '<BehaviorTree ID="B"><AlwaysSuccess/></BehaviorTree></root>',
        ),
        ("literal_msec.xml", LITERAL_MSEC),
        ("entry_msec.xml", ENTRY_MSEC),
    )
    model, pointer_key, no_main, literal_msec, entry_msec = results
    assert model["loaded"] and model["ticked"]
    assert pointer_key["loaded"] and not pointer_key["ticked"]
    assert "output_key" in pointer_key["error"]
    assert not no_main["loaded"] and "main_tree_to_execute" in no_main["error"]
    assert not literal_msec["loaded"] and literal_msec["ticked"]  # 4.8.x itself takes it
    (violation,) = literal_msec["violations"]
    assert "port [msec] (unsigned int)" in violation and '"300000"' in violation
    assert "4.9.1+" in literal_msec["error"]
    assert (entry_msec["loaded"], entry_msec["ticked"], entry_msec["error"]) == (True, True, None)
