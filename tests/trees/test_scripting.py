"""BT.CPP's scripting language (``include/behaviortree_cpp/scripting/operators.hpp``,
``any_types.hpp``): grammar, precedence, evaluation rules and errors with file:line:column."""

from __future__ import annotations

import math

import pytest

from base.errors import TreeFileError
from trees.scripting import (
    EMPTY,
    DictEnvironment,
    ScriptError,
    ScriptRuntimeError,
    parse_script,
)
from trees.xml import parse_tree_text


def run(code: str, **values):
    env = DictEnvironment(dict(values), {"RED": 1, "BLUE": 2})
    return parse_script(code).run(env), env.values


@pytest.mark.parametrize(
    "code, expected",
    [
        ("1 + 2 * 3", 7.0),  # math_product binds tighter than math_sum
        ("(1 + 2) * 3", 9.0),
        ("10 - 4 - 3", 3.0),  # left associative
        ("-2 * 3", -6.0),
        ("7 / 2", 3.5),  # arithmetic is in double
        ("0x1F", 31),  # hex integer literal
        ("2.5e2", 250.0),
        ("'ab' + 'cd'", "abcd"),  # + concatenates two strings
        ("'n=' .. 3", "n=3"),  # .. prints an integer literal as an integer
        ("'x' .. 1.5", "x1.500000"),  # and a double as std::to_string does
        ("1 < 2 < 3", 1.0),  # comparisons chain
        ("3 > 2 > 2", 0.0),
        ("1 == 1.0000001", 1.0),  # doubles compare within float epsilon
        ("'abc' == 'abc'", 1.0),
        ("'1' == 1", 1.0),  # a string compared with a number is converted
        ("'true' == 1", 1.0),
        ("true || false && false", 0.0),  # || and && share one level, left to right
        ("!false", 1.0),
        ("~0 & 0xF", 15.0),
        ("5 | 2 ^ 1", 6.0),
        ("1 > 2 ? 'yes' : 'no'", "no"),
        ("RED == 1", 1.0),  # registered enums
        ("BLUE + 1", 3.0),
        ("1 / 0", math.inf),
    ],
)
def test_expressions(code, expected):
    assert run(code)[0] == expected


def test_statements_assignments_and_compound_operators():
    value, bb = run("a := 1; b := a + 1; a += 4; s := 'x'; s += 'y'; c := a > 3")
    assert bb == {"a": 5, "b": 2.0, "s": "xy", "c": 1.0}
    assert value == 1.0
    assert isinstance(bb["a"], int)  # an int entry stays int when the double result fits


def test_assignment_rules():
    with pytest.raises(ScriptRuntimeError, match=r"doesn't exist, yet.*\[:=\]"):
        run("x = 1")
    with pytest.raises(ScriptRuntimeError, match="Variable not found: y"):
        run("x := y")
    with pytest.raises(ScriptRuntimeError, match="not initialized"):
        run("x := e + 1", e=EMPTY)
    with pytest.raises(ScriptRuntimeError, match="would be truncated"):
        run("n = 1.5", n=3)
    assert run("n = '4'", n=3)[1]["n"] == 4  # a string into a number entry is converted
    with pytest.raises(ScriptRuntimeError, match="not a blackboard entry"):
        run("1 := 2")


@pytest.mark.parametrize(
    "code, message",
    [
        ("'a' - 1", "Operation not permitted"),
        ("'a' < 1", "cannot convert the string 'a'"),
        ("-'a'", "Invalid operator for std::string"),
        ("1.5 & 1", "not an integer"),
        ("2 && 1", "not castable to bool"),
    ],
)
def test_runtime_errors(code, message):
    with pytest.raises(ScriptRuntimeError, match=message):
        run(code)


@pytest.mark.parametrize(
    "code, column",
    [
        ("x :=", 5),  # nothing after the operator
        ("a & b + c", 7),  # bit and math operators do not mix without parentheses
        ("a ? b : c ? d : e", 11),  # the conditional does not chain
        ("x := 1;", 8),  # no trailing separator
        ("x $ 2", 3),
        ("a = b = c", 7),  # one assignment per expression
    ],
)
def test_syntax_errors_say_where(code, column):
    with pytest.raises(ScriptError) as info:
        parse_script(code)
    assert info.value.column == column, str(info.value)


def test_empty_script_is_an_error():
    with pytest.raises(ScriptError, match="Empty Script"):
        parse_script("   ")


def test_errors_in_a_tree_file_carry_file_line_and_column(tmp_path):
    path = tmp_path / "bad.xml"
    path.write_text(
        '<root BTCPP_format="4">\n<BehaviorTree ID="T">\n  <Sequence>\n'
        '    <Script name="s"\n            code="a := 1;\n      b := a &amp;&amp; )"/>\n'
        "  </Sequence>\n</BehaviorTree>\n</root>\n"
    )
    from trees.xml import load_tree

    with pytest.raises(TreeFileError) as info:
        load_tree(path)
    text = str(info.value)
    # ")" is on line 6, column 25 of the file: 6 spaces, "b := a " (7), two &amp; (10), a space
    assert text.startswith(f"{path}:6:25: code: unexpected ')'"), text


def test_runtime_error_in_a_tree_names_the_attribute():
    tree = parse_tree_text(
        '<root BTCPP_format="4"><BehaviorTree ID="T">'
        '<AlwaysSuccess _skipIf="missing == 1"/></BehaviorTree></root>',
        file="inline.xml",
    )
    with pytest.raises(ScriptRuntimeError) as info:
        tree.root.tick_once()
    assert str(info.value).startswith("inline.xml:1:") and "_skipIf" in str(info.value)
    assert "Variable not found: missing" in str(info.value)


def test_several_script_errors_are_reported_together_with_columns():
    text = (
        '<root BTCPP_format="4">\n<BehaviorTree ID="T">\n<Sequence>\n<Script code="a :="/>\n'
        '<AlwaysSuccess _skipIf="x $"/>\n</Sequence>\n</BehaviorTree>\n</root>\n'
    )
    with pytest.raises(TreeFileError) as info:
        parse_tree_text(text, file="two.xml")
    lines = str(info.value).splitlines()
    assert lines[0].startswith("two.xml:4:19: code: unexpected end of script"), lines
    assert lines[1].startswith("two.xml:5:27: _skipIf: unexpected character '$'"), lines
