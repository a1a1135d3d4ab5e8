"""Foreign nodes: trees written for another executive (Nav2) validate with its palette
(``--nodes-model``) and are refused by ``digsite run`` naming each node it cannot run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from base.errors import TreeFileError, TreeFileErrors
from tests.executive.run_helpers import tiny_pile
from trees.foreign import port_type, read_palette
from trees.palette import cannot_run, with_palettes
from trees.registry import REGISTRY
from trees.xml import load_tree, validate_file

NAV2 = Path(__file__).parent / "data" / "nav2"
PALETTE = NAV2 / "nav2_tree_nodes.xml"
TREES = sorted((NAV2 / "trees").glob("*.xml"))
DEFECTIVE = "application_example.xml"


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True)


def test_the_nav2_palette_declares_its_nodes_with_ports():
    palette = read_palette(PALETTE)
    leaves = {s.id: s for s in palette.leaves}
    controls = {c.id: c for c in palette.controls}
    assert len(palette) == len(leaves) + len(controls) > 60
    assert leaves["ComputePathToPose"].kind == "Action"
    assert leaves["GoalUpdated"].kind == "Condition"
    assert controls["PipelineSequence"].kind == "Control"
    assert controls["RateController"].kind == "Decorator"
    backup = leaves["BackUp"]
    assert backup.port("disable_collision_checks").type is bool
    assert backup.port("disable_collision_checks").default is False
    assert backup.port("error_code_id").direction == "output"
    assert not any(p.mandatory for s in palette.leaves for p in s.ports)  # BT.CPP's load rule
    # Nav2 writes BT.CPP 3's <bidirectional_port>: an inout port
    assert controls["PersistentSequence"].ports[0].direction == "inout"
    assert not any(s.runnable for s in (*palette.leaves, *palette.controls))


@pytest.mark.parametrize("tree", TREES, ids=[t.name for t in TREES])
def test_nav2_trees_validate_with_the_palette(tree: Path):
    registry = with_palettes([PALETTE])
    if tree.name == DEFECTIVE:
        with pytest.raises(TreeFileError) as exc:
            validate_file(tree, registry)
        assert exc.value.line == 22 and "unknown node 'inverter'" in str(exc.value)
        assert "did you mean 'Inverter'" in str(exc.value)
        return
    (loaded,) = validate_file(tree, registry)
    assert loaded.node_count > 3
    with pytest.raises((TreeFileError, TreeFileErrors)):
        validate_file(tree)  # without the palette: unknown nodes


def test_cli_validate_with_nodes_model_accepts_all_but_the_defective_tree():
    out = _cli("trees", "validate", "--nodes-model", str(PALETTE), *map(str, TREES))
    assert out.returncode == 2
    ok = {line.split()[1].rstrip(":") for line in out.stdout.splitlines() if line.startswith("ok")}
    assert {Path(f).name for f in ok} == {t.name for t in TREES} - {DEFECTIVE}
    assert f"{DEFECTIVE}:22: unknown node 'inverter'" in out.stderr
    assert "Traceback" not in out.stderr


def test_run_refuses_a_nav2_tree_naming_every_node_it_cannot_run(tmp_path: Path):
    tree = NAV2 / "trees" / "navigate_w_replanning_time.xml"
    loaded = load_tree(tree, with_palettes([PALETTE]), instantiate=False)
    names = sorted(str(e).split(":", 2)[2].split()[0] for e in cannot_run(loaded))
    assert names == ["ComputePathToPose", "FollowPath", "PipelineSequence", "RateController"]
    task = tiny_pile(tmp_path)
    out = _cli(
        "run", str(task), "--tree", str(tree), "--nodes-model", str(PALETTE),
        "--out", str(tmp_path / "run"), "--no-progress",
    )  # fmt: skip
    assert out.returncode == 2, out.stdout + out.stderr
    for node in names:
        assert f"{node} '" in out.stderr and "cannot run: it is a foreign node" in out.stderr
    assert "navigate_w_replanning_time.xml:8" in out.stderr
    assert "Traceback" not in out.stderr
    # instantiating through the loader refuses it as well, with the lines
    with pytest.raises(TreeFileErrors) as exc:
        load_tree(tree, with_palettes([PALETTE]))
    assert {e.line for e in exc.value.errors} == {7, 8, 9, 11}


def test_a_palette_keeps_digsites_own_nodes_and_reports_bad_entries(tmp_path: Path):
    registry = with_palettes([PALETTE])
    assert "RecoveryNode" not in {c.id for c in registry.control_specs()}  # ours stays
    assert registry.get("Dig") == REGISTRY.get("Dig")
    bad = tmp_path / "bad.xml"
    bad.write_text(
        '<root BTCPP_format="4"><TreeNodesModel>\n'
        '<Action ID="A"><input_port name="x" type="double" default="fast"/></Action>\n'
        '<Widget ID="B"/>\n</TreeNodesModel></root>'
    )
    with pytest.raises(TreeFileErrors) as exc:
        read_palette(bad)
    assert [e.line for e in exc.value.errors] == [2, 3]
    assert "'fast' is not a number" in str(exc.value.errors[0])
    out = _cli("trees", "validate", "--nodes-model", str(bad), str(TREES[0]))
    assert out.returncode == 2 and "bad.xml:2" in out.stderr and "Traceback" not in out.stderr


def test_port_types_from_cpp():
    assert port_type("double") is float and port_type("unsigned int") is int
    assert port_type("std::string") is str and port_type("bool") is bool
    assert port_type("geometry_msgs::msg::PoseStamped") == "any" and port_type(None) == "any"


BTCPP = Path(__file__).parent / "data" / "btcpp"
# BT.CPP's own example/test trees. Those BT.CPP 4.x refuses (by its sources): SequenceStar is
# only registered with USE_BTCPP3_OLD_NAMES (Check.xml, and subtree_test.xml that includes it);
# include cycles (tests/trees/include_*.xml: its cycle tests expect a throw). The value is the
# reason digsite gives (for subtree_test.xml: it names the subtrees compactly, <CheckStatus/>).
BTCPP_REFUSES = {
    "examples/test_files/Check.xml": "SequenceStar",
    "examples/test_files/subtree_test.xml": "'CheckStatus' is a BehaviorTree",
    "tests/trees/include_cycle_a.xml": "include cycle",
    "tests/trees/child/include_cycle_b.xml": "include cycle",
    "tests/trees/include_self.xml": "include cycle",
}
# What BT.CPP accepts and digsite refuses today, with the reason (see the report / docs).
DIGSITE_REFUSES: dict[str, str] = {}  # Talk.xml (SequenceWithMemory) loads since the script branch
BTCPP_FILES = sorted(
    p.relative_to(BTCPP).as_posix() for p in BTCPP.rglob("*.xml") if p.name != "dummy_nodes.xml"
)


@pytest.mark.parametrize("name", BTCPP_FILES)
def test_btcpp_example_trees(name: str):
    registry = with_palettes([BTCPP / "dummy_nodes.xml"])
    tree_dirs = [BTCPP / "examples" / "test_files", BTCPP / "tests" / "trees"]
    expected = BTCPP_REFUSES.get(name) or DIGSITE_REFUSES.get(name)
    if expected is None:
        assert validate_file(BTCPP / name, registry, tree_dirs=tree_dirs)
        return
    with pytest.raises((TreeFileError, TreeFileErrors)) as exc:
        validate_file(BTCPP / name, registry, tree_dirs=tree_dirs)
    assert expected in str(exc.value)


def test_btcpp_share_accepted():
    """Of the files BT.CPP accepts, digsite accepts all but DIGSITE_REFUSES."""
    accepted_by_btcpp = [n for n in BTCPP_FILES if n not in BTCPP_REFUSES]
    assert len(accepted_by_btcpp) == 12
    assert len([n for n in accepted_by_btcpp if n not in DIGSITE_REFUSES]) == 12
