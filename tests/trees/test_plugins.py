"""Third-party nodes: the example plugin (tests/plugins/digsite_example_plugin, installed by
``make install``) registers a leaf, a condition, a control and a decorator through the
``digsite.nodes`` entry point; custom controls through the Python API."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest
from py_trees.common import Status

from base.errors import RegistryError
from tests.trees.helpers import Probe
from trees.conformance import dry_run
from trees.plugins import NODES_GROUP, load_entry_points
from trees.registry import REGISTRY, SkillRegistry
from trees.specs import ControlSpec, LeafSpec, PortSpec
from trees.xml import parse_tree_text
from trees.xml_parse import parse_xml

PLUGIN_NODES = {"CountTicks", "SoilIsDry", "CountTwice", "HoldFor"}


def _plugin_installed() -> None:
    names = {ep.name for ep in entry_points(group=NODES_GROUP)}
    assert "example" in names, (
        "the example plugin is not installed: `make install` installs "
        "tests/plugins/digsite_example_plugin (pip install -e it by hand otherwise)"
    )


def test_nodes_model_lists_the_plugins_nodes():
    _plugin_installed()
    out = subprocess.run(
        [sys.executable, "-m", "app.cli", "trees", "nodes-model"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    (model,) = parse_xml(out, "model.xml").children
    kinds = {e.attrs["ID"]: e.tag for e in model.children}
    assert {k: kinds.get(k) for k in PLUGIN_NODES} == {
        "CountTicks": "Action",
        "SoilIsDry": "Condition",
        "CountTwice": "Control",
        "HoldFor": "Decorator",
    }
    assert "Dig" in kinds  # digsite's own are still there


def test_plugin_nodes_run_in_a_tree():
    _plugin_installed()
    assert "digsite_example_plugin" in REGISTRY.origin("CountTicks")
    tree = parse_tree_text(
        """<root BTCPP_format="4"><BehaviorTree ID="T">
             <CountTwice>
               <SoilIsDry moisture="0.2"/>
               <HoldFor ticks="3"><CountTicks start="10" count="{n}"/></HoldFor>
             </CountTwice>
           </BehaviorTree></root>"""
    )
    result = dry_run(tree.root)
    assert result.status == Status.SUCCESS
    leaf = next(n for n in tree.root.iterate() if n.name == "CountTicks")
    assert leaf.ports.get("count") == 10 + 6  # held for 3 successes, twice


def test_a_broken_plugin_is_a_registry_error_naming_it(tmp_path: Path, monkeypatch):
    dist = tmp_path / "broken_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[digsite.test_broken]\nbad = no_such_module_xyz:nodes\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(RegistryError, match=r"plugin broken-plugin: entry point 'bad = "):
        load_entry_points("digsite.test_broken")
    reg = SkillRegistry(loader=lambda r: r.register_plugins("digsite.test_broken"))
    for _ in range(2):  # every use says so, none sees a half-loaded registry
        with pytest.raises(RegistryError, match="no_such_module_xyz"):
            reg.ids()


def test_register_object_refuses_what_it_cannot_register():
    reg = SkillRegistry()
    with pytest.raises(RegistryError, match="is not a leaf class with a SPEC"):
        reg.register_object(42, origin="test")
    with pytest.raises(RegistryError, match="has no SPEC"):
        reg.register_leaf(Probe)


def test_custom_control_and_decorator_through_the_python_api():
    from py_trees import composites, decorators

    reg = SkillRegistry([LeafSpec("Ok", "Action", Probe)])
    reg.register_control(
        ControlSpec(
            "FirstOf",
            "Control",
            lambda name, children: composites.Selector(name, memory=True, children=children),
            min_children=2,
        )
    )
    reg.register_control(
        ControlSpec(
            "Flip",
            "Decorator",
            lambda name, child, strict: decorators.Inverter(name=name, child=child),
            ports=(PortSpec("strict", "input", bool, default=False),),
        )
    )
    tree = parse_tree_text(
        '<root BTCPP_format="4"><BehaviorTree ID="T"><FirstOf><Flip strict="true"><Ok/></Flip>'
        "<Ok/></FirstOf></BehaviorTree></root>",
        reg,
    )
    assert dry_run(tree.root).status == Status.SUCCESS
    with pytest.raises(Exception, match="FirstOf takes at least 2 child"):
        parse_tree_text(
            '<root BTCPP_format="4"><BehaviorTree ID="T"><FirstOf><Ok/></FirstOf>'
            "</BehaviorTree></root>",
            reg,
        )
    with pytest.raises(Exception, match="'yes' is not a boolean"):
        parse_tree_text(
            '<root BTCPP_format="4"><BehaviorTree ID="T"><Flip strict="yes"><Ok/></Flip>'
            "</BehaviorTree></root>",
            reg,
        )
    with pytest.raises(ValueError, match=r"standard BehaviorTree\.CPP node"):
        reg.register_control(ControlSpec("Sequence", "Control", lambda **k: None))


def test_an_entry_point_may_be_a_register_function(tmp_path: Path, monkeypatch):
    """base.registry's convention (a function called with the registry) works for nodes too."""
    (tmp_path / "fn_nodes_plugin.py").write_text(
        "from trees.specs import LeafSpec\n"
        "def register(registry):\n"
        "    registry.register(LeafSpec('FnLeaf', 'Action', 'tests.trees.helpers:Probe'))\n"
    )
    dist = tmp_path / "fn_nodes_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fn-nodes-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[digsite.test_fn]\nfn = fn_nodes_plugin:register\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = SkillRegistry(loader=lambda r: r.register_plugins("digsite.test_fn"))
    assert reg.ids() == ("FnLeaf",)
