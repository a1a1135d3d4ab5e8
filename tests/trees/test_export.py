"""Export to BT.CPP v4 XML loads back to the same tree (round trip), for the library and for
random trees built from every node type."""

from __future__ import annotations

import py_trees
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.errors import TreeExportError
from trees.library import library_files
from trees.nodes import STANDARD
from trees.registry import REGISTRY
from trees.xml import export_xml, load_tree, parse_tree_text, tree_signature
from trees.xml_parse import parse_xml


def reload(xml_text: str):
    return parse_tree_text(xml_text, instantiate=False).root


@pytest.mark.parametrize("path", library_files(), ids=lambda p: p.name)
def test_library_round_trip(path):
    tree = load_tree(path, instantiate=False)
    text = export_xml(tree.root, REGISTRY, tree_id=tree.tree_id + "Export")
    again = reload(text)
    assert tree_signature(again) == tree_signature(tree.root)
    assert export_xml(again, tree_id=tree.tree_id + "Export") == text  # stable


def test_export_is_groot2_shaped():
    tree = load_tree(library_files()[-1], instantiate=False)  # truck_loading.xml
    root = parse_xml(export_xml(tree.root, tree_id="Main"), "x.xml")
    assert root.attrs == {"BTCPP_format": "4", "main_tree_to_execute": "Main"}
    tags = [c.tag for c in root.children]
    assert tags[0] == "BehaviorTree" and tags[-1] == "TreeNodesModel"
    bt_ids = [c.attrs["ID"] for c in root.children if c.tag == "BehaviorTree"]
    assert bt_ids[0] == "Main" and len(bt_ids) == len(set(bt_ids))
    models = {m.attrs["ID"] for m in root.children[-1].children}
    assert {"Dig", "WaitForTruck", "RecoveryNode", "PauseUnless", "RepeatUntil"} <= models
    assert "SetBlackboard" not in models and "Sequence" not in models


def test_stock_py_trees_nodes_export_as_their_bt_cpp_equivalents():
    a = REGISTRY.build("EStopClear", instantiate=False)
    b = REGISTRY.build("Dig", instantiate=False, dig_params="{p}")
    par = py_trees.composites.Parallel(
        "both",
        policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True),
        children=[
            py_trees.decorators.Retry("retry", a, 3),
            py_trees.decorators.Repeat("again", b, 2),
        ],
    )
    text = export_xml(par)
    assert '<Parallel name="both" success_count="-1" failure_count="1">' in text
    assert '<RetryUntilSuccessful name="retry" num_attempts="3">' in text
    assert '<Repeat name="again" num_cycles="2">' in text
    assert tree_signature(reload(text)) == tree_signature(par)


def test_nodes_without_an_equivalent_are_refused():
    odd = py_trees.composites.Parallel(
        "p",
        policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=False),
        children=[py_trees.behaviours.Success("s")],
    )
    with pytest.raises(TreeExportError, match="no equivalent"):
        export_xml(odd)
    with pytest.raises(TreeExportError, match="Periodic"):
        export_xml(py_trees.behaviours.Periodic("tick", 2))


# -- property: random trees --------------------------------------------------------------

NAME_CHARS = "abcXYZ09 _-&<>\"'/."
names = st.one_of(st.none(), st.text(alphabet=NAME_CHARS, min_size=1, max_size=8))
keys = st.sampled_from(["{p}", "{=}", "{@shared}", "{scale}"])
floats = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False).map(repr)


def leaf_form():
    return st.one_of(
        st.tuples(st.just("EStopClear"), st.just({})),
        st.tuples(
            st.just("Dig"),
            st.fixed_dictionaries({"dig_params": keys}, optional={"penetration_scale": floats}),
        ),
        st.tuples(
            st.just("BaseMove"),
            st.fixed_dictionaries(
                {"route_point": st.integers(-5, 500).map(str)},
                optional={
                    "backend": st.text(alphabet=NAME_CHARS, max_size=6),
                    "path_length_m": st.just("{length}"),
                },
            ),
        ),
        st.tuples(st.just("AlwaysSuccess"), st.just({})),
        st.tuples(st.just("Sleep"), st.fixed_dictionaries({"msec": st.integers(0, 10**6)})),
    ).map(lambda t: ("leaf", t[0], t[1]))


def control_form(children):
    def params(node_id, kids):
        n = len(kids)
        if node_id == "Parallel":
            return st.fixed_dictionaries(
                {"success_count": st.integers(1, n), "failure_count": st.integers(1, n)}
            )
        if node_id == "RecoveryNode":
            return st.fixed_dictionaries({"number_of_retries": st.integers(0, 9)})
        if node_id == "PauseUnless":
            return st.fixed_dictionaries(
                {"max_pauses": st.integers(-1, 9), "max_pause_msec": st.integers(0, 10**5)}
            )
        if node_id == "RepeatUntil":
            return st.fixed_dictionaries({"max_cycles": st.integers(-1, 99)})
        return st.just({})

    def pick(kids):
        ids = [
            "Sequence",
            "ReactiveSequence",
            "Fallback",
            "ReactiveFallback",
            "Parallel",
            "PauseUnless",
        ] + (["RecoveryNode", "RepeatUntil"] if len(kids) == 2 else [])
        return st.sampled_from(ids).flatmap(
            lambda node_id: st.tuples(
                st.just("ctrl"), st.just(node_id), params(node_id, kids), st.just(kids), names
            )
        )

    return st.lists(children, min_size=2, max_size=3).flatmap(pick)


def decorator_form(children):
    param = {
        "RetryUntilSuccessful": ("num_attempts", st.integers(1, 9)),
        "Repeat": ("num_cycles", st.integers(1, 9)),
        "Timeout": ("msec", st.integers(0, 10**6)),
        "Delay": ("delay_msec", st.integers(0, 10**6)),
    }

    def params(node_id):
        if node_id in param:
            key, values = param[node_id]
            return st.fixed_dictionaries({key: values})
        return st.just({})

    ids = ["Inverter", "ForceSuccess", "ForceFailure", "KeepRunningUntilFailure", *param]
    return st.tuples(st.sampled_from(ids), children).flatmap(
        lambda t: st.tuples(st.just("deco"), st.just(t[0]), params(t[0]), st.just([t[1]]), names)
    )


trees_st = st.recursive(
    leaf_form(), lambda kids: st.one_of(control_form(kids), decorator_form(kids)), max_leaves=12
)


def materialise(form):
    if form[0] == "leaf":
        _, node_id, ports = form
        if node_id in STANDARD:
            values = {k: int(v) for k, v in ports.items()}
            return STANDARD[node_id].build(node_id, [], values)
        return REGISTRY.build(node_id, instantiate=False, **ports)
    _, node_id, params, kids, name = form
    spec = STANDARD[node_id]
    values = {p.name: p.default for p in spec.ports if p.default is not None} | params
    return spec.build(name or node_id, [materialise(k) for k in kids], values)


@given(trees_st)
def test_random_trees_round_trip(form):
    py_trees.blackboard.Blackboard.clear()
    root = materialise(form)
    text = export_xml(root)
    again = reload(text)
    assert tree_signature(again) == tree_signature(root)
    assert export_xml(again) == text
