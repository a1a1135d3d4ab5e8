"""``SetBlackboard`` in BehaviorTree.CPP's form: ``output_key`` is the entry's *name* (resolved in
the node's tree, through SubTree remaps), ``value`` a text or an ``{entry}`` to copy; the
exporter writes that form back (the real BT.CPP throws at the tick on ``output_key="{x}"``)."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from trees.xml import export_xml, parse_tree_text

TREE = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence>
      <SetBlackboard value="2.5" output_key="scale"/>
      <SubTree ID="Copy" src="{scale}" dst="{copied}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Copy">
    <SetBlackboard name="copy" value="{src}" output_key="dst"/>
  </BehaviorTree>
</root>"""


def test_output_key_names_the_entry_and_value_may_copy_another():
    py_trees.blackboard.Blackboard.clear()
    root = parse_tree_text(TREE, namespace="/exc1/", instantiate=False).root
    tree = py_trees.trees.BehaviourTree(root)
    tree.tick()
    assert root.status == Status.SUCCESS
    bb = py_trees.blackboard.Blackboard
    assert bb.get("/exc1/scale") == "2.5"  # text, as BT.CPP stores it; typed readers convert
    assert bb.get("/exc1/copied") == "2.5"  # written through the SubTree's remap of dst


def test_export_writes_the_entry_name():
    root = parse_tree_text(TREE, instantiate=False).root
    text = export_xml(root, tree_id="Main")
    assert '<SetBlackboard value="2.5" output_key="scale"/>' in text
    assert '<SetBlackboard name="copy" value="{src}" output_key="dst"/>' in text
    assert 'output_key="{' not in text
