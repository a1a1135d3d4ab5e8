"""The skill registry, Groot2's palette and the leaf conformance check."""

from __future__ import annotations

import pytest

from base.errors import RegistryError
from tests.trees.helpers import DryWorld, Probe, dry_registry
from trees.conformance import check_leaf
from trees.registry import REGISTRY, SkillRegistry, nodes_model_xml
from trees.specs import LeafSpec, PortSpec
from trees.xml_parse import parse_xml

EXPECTED_LEAVES = {
    "EStopClear",
    "NotPaused",
    "LocalisationHealthy",
    "LidarAlive",
    "NextRoutePoint",
    "NextSubtask",
    "BaseMove",
    "SubtaskDone",
    "FindAttackPoint",
    "Dig",
    "WaitForTruck",
    "Dump",
    "ReduceDepth",
    "Replan",
    "WaitForLidar",
}


def test_registry_holds_digsite_leaves_with_lazy_factories():
    own = {s.id for s in REGISTRY if s.origin == "digsite"}
    assert own == EXPECTED_LEAVES
    for spec in REGISTRY:
        if spec.origin == "digsite":
            assert spec.factory == f"trees.behaviours:{spec.id}"
    assert "Dig" in REGISTRY and "Dug" not in REGISTRY
    dig = REGISTRY.get("Dig")
    assert dig.port("penetration_scale").default == 1.0
    assert REGISTRY.get("ReduceDepth").port("penetration_scale").direction == "inout"


def test_register_and_get_errors():
    reg = SkillRegistry([LeafSpec("A", "Action", Probe)])
    with pytest.raises(ValueError, match="already registered"):
        reg.register(LeafSpec("A", "Action", Probe))
    reg.register(LeafSpec("A", "Condition", Probe), replace=True)
    assert reg.get("A").kind == "Condition"
    with pytest.raises(ValueError, match="standard"):
        reg.register(LeafSpec("Sequence", "Action", Probe))
    with pytest.raises(KeyError, match="did you mean 'Dig'"):
        REGISTRY.get("Dgi")


def test_missing_factory_module_is_a_registry_error():
    spec = LeafSpec("Ghost", "Action", "trees.no_such_module:Ghost")
    with pytest.raises(RegistryError, match="cannot import its factory"):
        spec.load_factory()


def test_nodes_model_lists_every_leaf_and_custom_control_with_typed_ports():
    root = parse_xml(nodes_model_xml(REGISTRY), "model.xml")
    assert root.tag == "root" and root.attrs["BTCPP_format"] == "4"
    (model,) = root.children
    by_id = {e.attrs["ID"]: e for e in model.children}
    plugins = {s.id for s in REGISTRY if s.origin != "digsite"}
    plugins |= {c.id for c in REGISTRY.control_specs()}
    assert EXPECTED_LEAVES | {"RecoveryNode", "PauseUnless", "RepeatUntil"} | plugins == set(by_id)
    assert "Sequence" not in by_id  # Groot2 knows the builtins
    assert by_id["LidarAlive"].tag == "Condition" and by_id["Dig"].tag == "Action"
    assert by_id["RecoveryNode"].tag == "Control"
    ports = {p.attrs["name"]: p for p in by_id["BaseMove"].children if p.tag.endswith("_port")}
    assert ports["route_point"].attrs["type"] == "int"
    assert ports["backend"].attrs == {
        "name": "backend",
        "type": "std::string",
        "default": "hybrid_astar",
    }
    assert ports["path_length_m"].tag == "output_port"
    assert by_id["ReduceDepth"].children[0].tag == "inout_port"


def test_the_palette_marks_required_exactly_the_ports_a_tree_must_write():
    # BT.CPP's TreeNodesModel has no "optional" marker: a port without a default reads as
    # required (the XSD BT.CPP writes says use="required"), so optional ports carry a default.
    root = parse_xml(nodes_model_xml(REGISTRY), "model.xml")
    written = {
        (e.attrs["ID"], p.attrs["name"]): "default" not in p.attrs
        for e in root.children[0].children
        for p in e.children
        if p.tag.endswith("_port")
    }
    declared = {(s.id, p.name): p.mandatory for s in REGISTRY for p in s.ports}
    assert declared.items() <= written.items()
    assert written[("Dump", "truck")] is False and written[("Dig", "dig_params")] is True


def test_with_factories_keeps_specs():
    dry = dry_registry(DryWorld())
    assert dry.ids() == REGISTRY.ids()
    assert dry.get("Dig").ports == REGISTRY.get("Dig").ports


def test_check_leaf_over_the_whole_registry():
    """Every registered leaf, digsite's and the installed plugins', builds and conforms."""
    assert len(REGISTRY) >= len(EXPECTED_LEAVES)
    for spec in REGISTRY:
        assert check_leaf(spec) == [], spec.id


def test_every_leaf_class_carries_its_spec():
    import trees.behaviours as behaviours
    from trees.leaves import leaf_classes
    from trees.registry import spec_of

    classes = leaf_classes(behaviours)
    assert {c.__name__ for c in classes} == EXPECTED_LEAVES
    for cls in classes:
        assert spec_of(cls) == REGISTRY.get(cls.__name__)
    with pytest.raises(RegistryError, match="no SPEC"):
        spec_of(behaviours.MotionLeaf)


def test_check_leaf_accepts_conforming_leaves_and_names_problems():
    dry = dry_registry(DryWorld())
    for spec in dry:
        assert check_leaf(spec) == [], spec.id

    class NoKwargs(Probe):
        def setup(self) -> None:  # type: ignore[override]
            pass

    bad = LeafSpec("Bad", "Action", NoKwargs, (PortSpec("x"),))
    assert any("setup() must accept **kwargs" in p for p in check_leaf(bad))
