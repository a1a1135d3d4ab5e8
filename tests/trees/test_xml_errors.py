"""Every kind of tree-file error names file:line and says what would be valid."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest

from base.errors import TreeFileError, TreeFileErrors
from trees.xml import load_tree, parse_tree_text


def errors_of(text: str, **kw) -> list[TreeFileError]:
    with pytest.raises(TreeFileError) as info:
        parse_tree_text(textwrap.dedent(text), file="bad.xml", instantiate=False, **kw)
    exc = info.value
    return exc.errors if isinstance(exc, TreeFileErrors) else [exc]


def one_error(text: str, **kw) -> TreeFileError:
    found = errors_of(text, **kw)
    assert len(found) == 1, [str(e) for e in found]
    return found[0]


def tree(body: str) -> str:
    return f'<root BTCPP_format="4">\n<BehaviorTree ID="T">\n{body}\n</BehaviorTree>\n</root>\n'


CASES = {
    "unknown node": (
        tree("<Sequence>\n<Dgi dig_params='{p}'/>\n</Sequence>"),
        4,
        "unknown node 'Dgi'; did you mean 'Dig'?",
        "registered leaves:",
    ),
    "unknown explicit id": (
        tree('<Action ID="FindAtackPoint"/>'),
        3,
        "did you mean 'FindAttackPoint'?",
        "standard nodes:",
    ),
    "misspelled port": (
        tree('<Dig dig_param="{p}"/>'),
        3,
        "Dig has no port 'dig_param'; did you mean 'dig_params'?",
        "dig_params (input any)",
    ),
    "missing port": (
        tree('<BaseMove backend="x"/>'),
        3,
        "BaseMove is missing its required port 'route_point'",
        "route_point=",
    ),
    "wrong type": (
        tree('<BaseMove route_point="two"/>'),
        3,
        "'two' is not an integer",
        "an integer",
    ),
    "wrong type standard": (
        tree('<Timeout msec="1.5s"><AlwaysSuccess/></Timeout>'),
        3,
        "'1.5s' is not an integer",
        "an integer",
    ),
    "literal for output": (
        tree('<FindAttackPoint subtask="a" dig_params="p"/>'),
        3,
        "output port and needs a blackboard pointer",
        "{dig_params}",
    ),
    "bad key": (tree('<Dig dig_params="{a.b}"/>'), 3, "'.' and '/' are not allowed", "{key}"),
    "pointer for a script": (
        tree('<Script code="{code}"/>'),
        3,
        "must be written in the tree file",
        "code=",
    ),
    "script syntax": (
        tree('<AlwaysSuccess _skipIf="x =="/>'),
        3,
        "unexpected end of script",
        "a name",
    ),
    "unsupported node": (
        tree("<ManualSelector><AlwaysSuccess/></ManualSelector>"),
        3,
        "not a BT.CPP 4.10 builtin",
        "standard nodes:",
    ),
    "ID in compact syntax": (
        tree('<Dig ID="Dig" dig_params="{p}"/>'),
        3,
        "must not have an ID attribute",
        "<Dig .../>",
    ),
    "kind mismatch": (
        tree('<Condition ID="Dig" dig_params="{p}"/>'),
        3,
        "Dig is an Action, not a Condition",
        '<Action ID="Dig"/>',
    ),
    "explicit without ID": (tree("<Action/>"), 3, "<Action> needs an ID", 'ID="..."'),
    "leaf with children": (
        tree("<EStopClear><AlwaysSuccess/></EStopClear>"),
        3,
        "takes no child nodes",
        None,
    ),
    "decorator child count": (
        tree("<Inverter><AlwaysSuccess/><AlwaysSuccess/></Inverter>"),
        3,
        "Inverter takes exactly 1 child node(s), it has 2",
        "swap",
    ),
    "recovery child count": (
        tree("<RecoveryNode><AlwaysSuccess/></RecoveryNode>"),
        3,
        "RecoveryNode takes exactly 2 child node(s), it has 1",
        "recovery",
    ),
    "bad retry count": (
        tree('<RetryUntilSuccessful num_attempts="0"><AlwaysSuccess/></RetryUntilSuccessful>'),
        3,
        "num_attempts must be >= 1 or -1",
        None,
    ),
    "parallel threshold": (
        tree('<Parallel success_count="3"><AlwaysSuccess/><AlwaysSuccess/></Parallel>'),
        3,
        "must be between 1 and 2",
        None,
    ),
    "tree with two roots": (
        '<root BTCPP_format="4">\n<BehaviorTree ID="T">\n<AlwaysSuccess/>'
        "<AlwaysSuccess/>\n</BehaviorTree>\n</root>",
        2,
        "must have exactly one child, it has 2",
        "one root node",
    ),
    "tree used as a node": (
        tree("<Sub/>").replace(
            "</root>", '<BehaviorTree ID="Sub"><AlwaysSuccess/></BehaviorTree></root>'
        ),
        3,
        "'Sub' is a BehaviorTree",
        '<SubTree ID="Sub"/>',
    ),
    "unknown subtree": (
        tree('<SubTree ID="Mian"/>').replace(
            "</root>", '<BehaviorTree ID="Main"><AlwaysSuccess/></BehaviorTree></root>'
        ),
        3,
        "no BehaviorTree 'Mian'; did you mean 'Main'?",
        "T, Main",
    ),
    "subtree with children": (
        tree('<SubTree ID="U"><AlwaysSuccess/></SubTree>').replace(
            "</root>", '<BehaviorTree ID="U"><AlwaysSuccess/></BehaviorTree></root>'
        ),
        3,
        "must not have child nodes",
        None,
    ),
    "subtree includes itself": (
        tree('<Sequence>\n<SubTree ID="T"/>\n</Sequence>'),
        4,
        "SubTree 'T' includes itself: T -> T",
        "may not contain itself",
    ),
    "format 3": (
        '<root BTCPP_format="3"><BehaviorTree ID="T"><AlwaysSuccess/></BehaviorTree></root>',
        1,
        'BTCPP_format="3" is not supported',
        'BTCPP_format="4"',
    ),
    "wrong document element": (
        "<tree><AlwaysSuccess/></tree>",
        1,
        "document element is <tree>",
        "<root",
    ),
    "unknown top level": (
        '<root BTCPP_format="4">\n<BehaviourTree ID="T"/>\n</root>',
        2,
        "unexpected <BehaviourTree> at the top level; did you mean 'BehaviorTree'?",
        "<BehaviorTree>",
    ),
    "duplicate tree": (
        '<root BTCPP_format="4">\n<BehaviorTree ID="T"><AlwaysSuccess/>'
        '</BehaviorTree>\n<BehaviorTree ID="T"><AlwaysSuccess/></BehaviorTree>'
        "\n</root>",
        3,
        "defined twice (first at bad.xml:2)",
        None,
    ),
    "tree named like a node": (
        '<root BTCPP_format="4"><BehaviorTree ID="Dig"><AlwaysSuccess/></BehaviorTree></root>',
        1,
        "is the name of a node type",
        None,
    ),
    "not well formed": (
        '<root BTCPP_format="4">\n<BehaviorTree ID="T">\n<Sequence>\n</BehaviorTree>\n</root>',
        4,
        "not well-formed XML: mismatched tag",
        None,
    ),
    "no trees": ('<root BTCPP_format="4"/>', None, "no <BehaviorTree>", "<BehaviorTree"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_error_names_file_line_and_valid(case):
    text, line, message, valid = CASES[case]
    error = one_error(text)
    assert error.file == "bad.xml"
    assert error.line == line, str(error)
    assert message in error.message, str(error)
    if valid is not None:
        assert error.valid and valid in error.valid, str(error)
    assert str(error).startswith("bad.xml" + (f":{line}" if line else ""))


def test_all_problems_are_reported_together():
    found = errors_of(
        tree(
            "<Sequence>\n<Dgi/>\n<Dig dig_param='{p}'/>\n"
            "<Timeout msec='x'><AlwaysSuccess/></Timeout>\n</Sequence>"
        )
    )
    assert [e.line for e in found] == [4, 5, 6]
    assert "\n" in str(TreeFileErrors(found))


def test_main_tree_id_must_exist():
    error = one_error(tree("<AlwaysSuccess/>"), main_tree_id="Mian")
    assert "no BehaviorTree 'Mian'" in error.message and error.valid == "T"


def test_subtree_model_mandatory_port_must_be_remapped():
    error = one_error("""\
        <root BTCPP_format="4">
          <BehaviorTree ID="Main"><SubTree ID="S"/></BehaviorTree>
          <BehaviorTree ID="S"><Dump subtask="{subtask}"/></BehaviorTree>
          <TreeNodesModel><SubTree ID="S"><input_port name="subtask"/></SubTree></TreeNodesModel>
        </root>""")
    assert error.line == 2 and "declares the port 'subtask'" in error.message
    assert error.valid == 'subtask="{subtask}"'


def test_output_remapped_to_a_literal_is_refused():
    error = one_error("""\
        <root BTCPP_format="4">
          <BehaviorTree ID="Main"><SubTree ID="S" out="fixed"/></BehaviorTree>
          <BehaviorTree ID="S">
            <FindAttackPoint subtask="a" dig_params="{out}"/>
          </BehaviorTree>
        </root>""")
    assert error.line == 4 and "sets to the literal 'fixed'" in error.message


def test_one_key_one_type():
    error = one_error(
        tree("<Sequence>\n<NextRoutePoint route_point='{x}'/>\n<Dump subtask='{x}'/>\n</Sequence>")
    )
    assert error.line == 5
    assert "/x is int for NextRoutePoint.route_point (bad.xml:4) but str" in error.message


def test_indirect_subtree_cycle():
    error = one_error("""\
        <root BTCPP_format="4">
          <BehaviorTree ID="A"><SubTree ID="B"/></BehaviorTree>
          <BehaviorTree ID="B"><SubTree ID="C"/></BehaviorTree>
          <BehaviorTree ID="C"><SubTree ID="A"/></BehaviorTree>
        </root>""")
    assert "includes itself: A -> B -> C -> A" in error.message and error.line == 4


# -- hostile input -----------------------------------------------------------------------

BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
]>
<root BTCPP_format="4"><BehaviorTree ID="T"><Dump subtask="&lol3;"/></BehaviorTree></root>
"""

XXE = """<?xml version="1.0"?>
<!DOCTYPE root [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
<root BTCPP_format="4"><BehaviorTree ID="T"><Dump subtask="&xxe;"/></BehaviorTree></root>
"""


@pytest.mark.parametrize("text", [BILLION_LAUGHS, XXE], ids=["billion-laughs", "xxe"])
def test_entity_expansion_and_external_entities_are_refused(text):
    error = one_error(text)
    assert "refused" in error.message and "DTDs" in error.message
    assert error.line is not None


def test_deep_nesting_is_refused():
    depth = 300
    text = tree("<Inverter>" * depth + "<AlwaysSuccess/>" + "</Inverter>" * depth)
    assert "nest deeper than" in one_error(text).message


def test_subtree_fan_out_is_bounded():
    # each level calls the next ten times: 10^6 leaves if expanded
    levels = [
        "<BehaviorTree ID='L{}'><Sequence>{}</Sequence></BehaviorTree>".format(
            i, "".join(f"<SubTree ID='L{i + 1}'/>" for _ in range(10))
        )
        for i in range(6)
    ]
    text = (
        '<root BTCPP_format="4">'
        + "".join(levels)
        + "<BehaviorTree ID='L6'><AlwaysSuccess/></BehaviorTree></root>"
    )
    assert "expands to more than" in one_error(text).message


# -- includes ----------------------------------------------------------------------------


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def load_error(path: Path, **kw) -> TreeFileError:
    with pytest.raises(TreeFileError) as info:
        load_tree(path, instantiate=False, **kw)
    return info.value


def test_include_outside_the_tree_directories_is_refused(tmp_path):
    write(tmp_path / "secret" / "x.xml", '<root BTCPP_format="4"/>')
    main = write(
        tmp_path / "trees" / "main.xml",
        """\
        <root BTCPP_format="4">
          <include path="../secret/x.xml"/>
          <BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree>
        </root>""",
    )
    error = load_error(main)
    assert error.line == 2 and "outside the allowed tree directories" in error.message
    assert str(tmp_path / "trees") in error.valid
    assert load_tree(main, tree_dirs=[tmp_path], instantiate=False).tree_id == "M"


def test_a_symlink_cannot_escape(tmp_path):
    write(tmp_path / "secret" / "x.xml", '<root BTCPP_format="4"/>')
    (tmp_path / "trees").mkdir()
    os.symlink(tmp_path / "secret" / "x.xml", tmp_path / "trees" / "link.xml")
    main = write(
        tmp_path / "trees" / "main.xml",
        """\
        <root BTCPP_format="4"><include path="link.xml"/>
        <BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree></root>""",
    )
    assert "outside the allowed tree directories" in load_error(main).message


def test_include_cycle_and_missing_file(tmp_path):
    write(tmp_path / "a.xml", '<root BTCPP_format="4">\n<include path="b.xml"/>\n</root>')
    write(tmp_path / "b.xml", '<root BTCPP_format="4">\n\n<include path="a.xml"/>\n</root>')
    error = load_error(tmp_path / "a.xml")
    assert "include cycle: a.xml -> b.xml -> a.xml" in error.message
    assert error.file == str((tmp_path / "b.xml").resolve()) and error.line == 3
    missing = write(
        tmp_path / "m.xml",
        """\
        <root BTCPP_format="4"><include path="nope.xml"/>
        <BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree></root>""",
    )
    error = load_error(missing)
    assert "include 'nope.xml'" in error.message and "no such file" in error.message
    assert load_error(tmp_path / "absent.xml").message == "no such file"


def test_include_without_path(tmp_path):
    main = write(
        tmp_path / "m.xml",
        """\
        <root BTCPP_format="4"><include/>
        <BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree></root>""",
    )
    error = load_error(main)
    assert "<include> needs a path" in error.message and "relative to this file" in error.valid
