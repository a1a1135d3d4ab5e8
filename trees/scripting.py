"""BehaviorTree.CPP's scripting language, parsed with ``lark`` and evaluated in Python.

The grammar is BT.CPP's ``BT::Grammar`` (``include/behaviortree_cpp/scripting/operators.hpp``
and ``any_types.hpp``, 4.8.2), lowest precedence first:

=================  =====================================  ======================
level              operators                              associativity
=================  =====================================  ======================
assignment         ``:=  =  +=  -=  *=  /=``              none (one per expr)
conditional        ``c ? a : b``                          none
logical            ``||  &&`` (one level, no priority)    left
comparison         ``==  !=  <  >  <=  >=``               chained (``a < b < c``)
math / bit / ..    ``+ -``, ``* /``, unary ``-``          left; the three groups
                   ``| ^``, ``&``, unary ``~ !``          do not mix without
                   ``..`` (concatenation, over math)      parentheses
=================  =====================================  ======================

Atoms: ``( expr )``, ``true`` / ``false``, names (blackboard entries or registered enums,
starting with a letter, ``_`` or ``@``), strings in single or double quotes (no escapes),
integers (decimal or ``0x`` hex), reals (``1.5``, ``2e3``). Statements are separated by ``;``
(no trailing ``;``). Evaluation follows ``BT::Ast``: arithmetic yields floats, comparisons
``1.0``/``0.0``, ``&&``/``||`` evaluate both sides, strings compare with numbers through
``true``/``false``/enums/number parsing, ``..`` prints numbers as C++'s ``std::to_string``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import lark

from base.errors import TreeFileError

__all__ = [
    "EMPTY",
    "Environment",
    "Script",
    "ScriptError",
    "ScriptRuntimeError",
    "SourceSpan",
    "as_bool",
    "parse_script",
]

GRAMMAR = r"""
?start: stmts
stmts: expr (";" expr)*

?expr: conditional
     | conditional ASSIGN conditional  -> assignment

?conditional: logical
            | logical "?" expr ":" logical  -> ternary

?logical: comparison
        | logical LOGIC comparison  -> binary

?comparison: group
           | group (CMP group)+  -> compare

?group: concat | bits

?concat: sum
       | concat ".." sum  -> concat_op
?sum: product
    | sum SUM_OP product  -> binary
?product: neg
        | product PROD_OP neg  -> binary
?neg: atom
    | "-" atom  -> negate

?bits: bit_or_chain | bit_and_chain | bit_unary
bit_or_chain: bit_and_operand (BIT_OR bit_and_operand)+
?bit_and_operand: bit_and_chain | bit_unary | atom
bit_and_chain: bit_operand ("&" bit_operand)+
?bit_operand: bit_unary | atom
bit_unary: BIT_UNARY atom

?atom: "(" expr ")"
     | TRUE  -> true
     | FALSE -> false
     | NAME  -> name
     | STRING -> string
     | HEX -> hex
     | REAL -> real
     | INT -> int

ASSIGN: ":=" | "+=" | "-=" | "*=" | "/=" | /=(?!=)/
LOGIC: "||" | "&&"
CMP: "==" | "!=" | "<=" | ">=" | "<" | ">"
SUM_OP: "+" | "-"
PROD_OP: "*" | "/"
BIT_OR: /\|(?!\|)/ | "^"
BIT_UNARY: "~" | /!(?!=)/
TRUE.2: /true(?![\w@])/
FALSE.2: /false(?![\w@])/
NAME: /(?:@|[^\W\d])\w*/
STRING: /'[^']*'/ | /"[^"]*"/
HEX.2: /0[xX][0-9a-fA-F]+/
REAL.2: /\d+(?:\.\d+(?:[eE][+-]?\d+)?|[eE][+-]?\d+)/
INT: /\d+/

%ignore /[ \t\r\n]+/
%ignore /\\\n/
"""

_PARSER = lark.Lark(GRAMMAR, parser="lalr", propagate_positions=True, maybe_placeholders=False)


class _Empty:
    """A blackboard entry that exists (a port points at it) but was never written."""

    def __repr__(self) -> str:
        return "EMPTY"


EMPTY: Any = _Empty()


@dataclass(frozen=True)
class SourceSpan:
    """Where a script lives: its file, and how a script offset maps to file line/column."""

    file: str | None = None
    line: int | None = None
    column: int = 1
    # For each character of the parsed script, its (line, column) in the file (entities and
    # newlines in the raw attribute make this more than an offset).
    positions: tuple[tuple[int, int], ...] = ()

    def at(self, offset: int) -> tuple[int | None, int | None]:
        if self.positions:
            index = min(max(offset, 0), len(self.positions) - 1)
            return self.positions[index]
        if self.line is None:
            return None, offset + 1
        return self.line, self.column + offset


class ScriptError(TreeFileError):
    """A script that does not parse (found when the tree is loaded)."""

    def __init__(
        self,
        message: str,
        *,
        span: SourceSpan | None,
        offset: int = 0,
        field: str | None = None,
        valid: str | None = None,
    ) -> None:
        span = span or SourceSpan()
        line, column = span.at(offset)
        self.column = column
        super().__init__(message, file=span.file, line=line, field=field, valid=valid)

    def __str__(self) -> str:
        where = self.file or "<script>"
        if self.line is not None:
            where += f":{self.line}" + (f":{self.column}" if self.column is not None else "")
        elif self.column is not None:
            where += f" column {self.column}"
        text = f"{where}: " + (f"{self.field}: " if self.field else "") + self.message
        return text + (f" (valid: {self.valid})" if self.valid else "")


class ScriptRuntimeError(ScriptError):
    """A script that fails while it runs (BT.CPP throws ``RuntimeError``; so do we)."""


class Environment(Protocol):
    """What a script reads and writes: blackboard entries by name, and the enums."""

    enums: Mapping[str, int]

    def exists(self, name: str) -> bool: ...

    def get(self, name: str) -> Any: ...  # EMPTY if it exists but was never written

    def set(self, name: str, value: Any) -> None: ...


class _Fail(Exception):
    """Raised inside evaluation; turned into a ScriptRuntimeError with the script's place."""

    def __init__(self, message: str, offset: int) -> None:
        super().__init__(message)
        self.offset = offset


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, str)


def to_std_string(v: Any) -> str:
    """Any::cast<std::string>: numbers as std::to_string prints them."""
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v)
    return f"{v:f}"


def _string_to_double(s: str, env: Environment, offset: int) -> float:
    """BT::Ast::StringToDouble: true/false, enums, then the number the string holds."""
    if s == "true":
        return 1.0
    if s == "false":
        return 0.0
    if s in env.enums:
        return float(env.enums[s])
    try:
        return float(s)
    except ValueError:
        raise _Fail(f"cannot convert the string '{s}' to a number", offset) from None


def as_bool(v: Any, offset: int = 0) -> bool:
    """Any::cast<bool> as BT.CPP does it (int must be 0/1; strings true/false/1/0)."""
    if v is EMPTY:
        raise _Fail("the value is not initialized", offset)
    if isinstance(v, bool):
        return v
    if isinstance(v, float):
        return v != 0.0
    if isinstance(v, int):
        if v in (0, 1):
            return bool(v)
        raise _Fail(f"implicit casting of {v} to bool is not allowed", offset)
    if isinstance(v, str):
        low = v.strip()
        if low in ("true", "TRUE", "True", "1"):
            return True
        if low in ("false", "FALSE", "False", "0"):
            return False
        raise _Fail(f"the string '{v}' is not a boolean", offset)
    raise _Fail(f"a {type(v).__name__} cannot be cast to bool", offset)


def _to_double(v: Any, env: Environment, offset: int) -> float:
    if isinstance(v, str):
        return _string_to_double(v, env, offset)
    if _is_number(v):
        return float(v)
    raise _Fail(f"a {type(v).__name__} is not a number", offset)


def _to_int(v: Any, offset: int) -> int:
    if isinstance(v, float):
        if not v.is_integer():
            raise _Fail(
                "Binary operators are not allowed if one of the operands is not an integer", offset
            )
        return int(v)
    return int(v)


def _divide(a: float, b: float) -> float:
    if b != 0.0:
        return a / b
    if a == 0.0 or math.isnan(a):
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


_EPS = 1.1920928955078125e-07  # std::numeric_limits<float>::epsilon(), BT::Ast::IsSame


# -- the AST ---------------------------------------------------------------------------------
class Expr:
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        raise NotImplementedError


@dataclass
class Literal(Expr):
    value: Any
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        return self.value


@dataclass
class Name(Expr):
    name: str
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        if self.name in env.enums:
            return float(env.enums[self.name])
        if not env.exists(self.name):
            raise _Fail(f"Variable not found: {self.name}", self.offset)
        return env.get(self.name)


@dataclass
class Unary(Expr):
    op: str
    rhs: Expr
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        v = self.rhs.evaluate(env)
        if _is_number(v):
            if self.op == "-":
                return -float(v)
            if self.op == "~":
                if not -(2.0**63) <= float(v) < 2.0**63:
                    raise _Fail("Number out of range for bitwise operation", self.offset)
                return float(~int(v))
            return float(not bool(v))
        if isinstance(v, str):
            raise _Fail("Invalid operator for std::string", self.offset)
        raise _Fail(f"operator [{self.op}] needs a number", self.offset)


_ARITH: dict[str, Callable[[float, float], float]] = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "/": _divide,
}
_BITS: dict[str, Callable[[int, int], int]] = {
    "&": lambda a, b: a & b,
    "|": lambda a, b: a | b,
    "^": lambda a, b: a ^ b,
}


@dataclass
class Binary(Expr):
    lhs: Expr
    op: str
    rhs: Expr
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        lv, rv = self.lhs.evaluate(env), self.rhs.evaluate(env)
        for side, v in (("left", lv), ("right", rv)):
            if v is EMPTY:
                raise _Fail(
                    f"The {side} operand of the operator [{self.op}] is not initialized",
                    self.offset,
                )
        if _is_number(lv) and _is_number(rv):
            if self.op in _ARITH:
                return _ARITH[self.op](float(lv), float(rv))
            if self.op in _BITS:
                return float(_BITS[self.op](_to_int(lv, self.offset), _to_int(rv, self.offset)))
            try:
                lb, rb = as_bool(lv, self.offset), as_bool(rv, self.offset)
            except _Fail:
                raise _Fail(
                    "Logic operators are not allowed if one of the operands is not castable "
                    "to bool",
                    self.offset,
                ) from None
            return float(lb or rb) if self.op == "||" else float(lb and rb)
        if isinstance(lv, str) and isinstance(rv, str) and self.op in ("+", ".."):
            return lv + rv
        printable = all(_is_number(v) or isinstance(v, str) for v in (lv, rv))
        if self.op == ".." and printable and (isinstance(lv, str) or isinstance(rv, str)):
            return to_std_string(lv) + to_std_string(rv)
        raise _Fail(
            f"Operation not permitted: {type(lv).__name__} {self.op} {type(rv).__name__}",
            self.offset,
        )


def _compare(op: str, lv: Any, rv: Any) -> bool:
    same = abs(lv - rv) <= _EPS if isinstance(lv, float) and isinstance(rv, float) else lv == rv
    if op == "==":
        return bool(same)
    if op == "!=":
        return not same
    return bool({"<": lv < rv, ">": lv > rv, "<=": lv <= rv, ">=": lv >= rv}[op])


@dataclass
class Compare(Expr):
    operands: list[Expr]
    ops: list[str]
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        lv = self.operands[0].evaluate(env)
        for op, operand in zip(self.ops, self.operands[1:], strict=True):
            rv = operand.evaluate(env)
            for side, v in (("left", lv), ("right", rv)):
                if v is EMPTY:
                    raise _Fail(
                        f"The {side} operand of the operator [{op}] is not initialized",
                        self.offset,
                    )
            if _is_number(lv) and _is_number(rv):
                pair: tuple[Any, Any] = (float(lv), float(rv))
            elif isinstance(lv, str) and isinstance(rv, str):
                pair = (lv, rv)
            elif isinstance(lv, str) and _is_number(rv):
                pair = (_string_to_double(lv, env, self.offset), float(rv))
            elif _is_number(lv) and isinstance(rv, str):
                pair = (float(lv), _string_to_double(rv, env, self.offset))
            else:
                raise _Fail(
                    "Can't mix different types in Comparison. Left operand "
                    f"[{type(lv).__name__}] right operand [{type(rv).__name__}]",
                    self.offset,
                )
            if not _compare(op, *pair):
                return 0.0
            lv = rv
        return 1.0


@dataclass
class Ternary(Expr):
    condition: Expr
    then: Expr
    otherwise: Expr
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        v = self.condition.evaluate(env)
        valid = (isinstance(v, str) and len(v) > 0) or (
            not isinstance(v, str) and _to_double(v, env, self.offset) != 0.0
        )
        return (self.then if valid else self.otherwise).evaluate(env)


def _convert_into(dst: Any, value: Any, env: Environment, key: str, offset: int) -> Any:
    """The value an assignment stores in an entry that already holds ``dst``."""
    if dst is EMPTY or dst is None:
        return value
    if isinstance(value, str) and not isinstance(dst, str):
        if _is_number(dst):
            number = _string_to_double(value, env, offset)
            return _convert_into(dst, number, env, key, offset)
        raise _Fail(
            f"Error assigning a value to entry [{key}] with type [{type(dst).__name__}]: the "
            "right operand is a string, which cannot be converted",
            offset,
        )
    if type(dst) is type(value) or (isinstance(dst, str) and isinstance(value, str)):
        return value
    if _is_number(dst) and _is_number(value):
        if isinstance(dst, bool):
            return as_bool(value, offset)
        if isinstance(dst, int):
            if isinstance(value, float) and not value.is_integer():
                raise _Fail(
                    f"Error assigning a value to entry [{key}] with type [int]: {value} would be "
                    "truncated",
                    offset,
                )
            return int(value)
        return float(value)
    raise _Fail(
        f"Error assigning a value to entry [{key}] with type [{type(dst).__name__}]: the right "
        f"operand has type [{type(value).__name__}] and can't be converted",
        offset,
    )


@dataclass
class Assignment(Expr):
    lhs: Expr
    op: str
    rhs: Expr
    offset: int = 0

    def evaluate(self, env: Environment) -> Any:
        if not isinstance(self.lhs, Name):
            raise _Fail("Assignment left operand not a blackboard entry", self.offset)
        key = self.lhs.name
        if not env.exists(key) and self.op != ":=":
            raise _Fail(
                f"The blackboard entry [{key}] doesn't exist, yet. If you want to create a new "
                "one, use the operator [:=] instead of [=]",
                self.offset,
            )
        value = self.rhs.evaluate(env)
        if value is EMPTY:
            raise _Fail(
                f"The right operand of the operator [{self.op}] is not initialized", self.offset
            )
        dst = env.get(key) if env.exists(key) else EMPTY
        if self.op in (":=", "="):
            stored = _convert_into(dst, value, env, key, self.offset)
        else:
            stored = self._compound(dst, value, key)
        env.set(key, stored)
        return stored

    def _compound(self, dst: Any, value: Any, key: str) -> Any:
        if dst is EMPTY:
            raise _Fail(
                f"The left operand of the operator [{self.op}] is not initialized", self.offset
            )
        if _is_number(value):
            if not _is_number(dst):
                raise _Fail(
                    "This Assignment operator can't be used with a non-numeric type", self.offset
                )
            result = _ARITH[self.op[0]](float(dst), float(value))
            return _convert_into(dst, result, _NO_ENUMS, key, self.offset)
        if isinstance(value, str):
            if self.op == "+=":
                return to_std_string(dst) + value
            raise _Fail("Operator not supported for strings", self.offset)
        raise _Fail(f"operator [{self.op}] needs a number or a string", self.offset)


class _NoEnums:
    enums: Mapping[str, int] = {}

    def exists(self, name: str) -> bool:
        return False

    def get(self, name: str) -> Any:
        return EMPTY

    def set(self, name: str, value: Any) -> None:
        raise AssertionError("unused")


_NO_ENUMS = _NoEnums()


# -- parse tree -> AST -----------------------------------------------------------------------
def _off(meta: Any) -> int:
    return int(getattr(meta, "start_pos", 0) or 0)


@lark.v_args(meta=True)
class _ToAst(lark.Transformer):
    def stmts(self, meta: Any, items: list[Expr]) -> list[Expr]:
        return list(items)

    def assignment(self, meta: Any, items: list[Any]) -> Expr:
        lhs, op, rhs = items
        return Assignment(lhs, str(op), rhs, offset=op.start_pos)

    def ternary(self, meta: Any, items: list[Any]) -> Expr:
        return Ternary(items[0], items[1], items[2], offset=_off(meta))

    def binary(self, meta: Any, items: list[Any]) -> Expr:
        lhs, op, rhs = items
        return Binary(lhs, str(op), rhs, offset=op.start_pos)

    def concat_op(self, meta: Any, items: list[Any]) -> Expr:
        return Binary(items[0], "..", items[1], offset=_off(meta))

    def compare(self, meta: Any, items: list[Any]) -> Expr:
        return Compare(items[0::2], [str(op) for op in items[1::2]], offset=items[1].start_pos)

    def negate(self, meta: Any, items: list[Any]) -> Expr:
        return Unary("-", items[0], offset=_off(meta))

    def bit_unary(self, meta: Any, items: list[Any]) -> Expr:
        op, rhs = items
        return Unary(str(op), rhs, offset=op.start_pos)

    def bit_or_chain(self, meta: Any, items: list[Any]) -> Expr:
        expr = items[0]
        for op, rhs in zip(items[1::2], items[2::2], strict=True):
            expr = Binary(expr, str(op), rhs, offset=op.start_pos)
        return expr

    def bit_and_chain(self, meta: Any, items: list[Any]) -> Expr:
        expr = items[0]
        for rhs in items[1:]:
            expr = Binary(expr, "&", rhs, offset=_off(meta))
        return expr

    def true(self, meta: Any, items: list[Any]) -> Expr:
        return Literal(True, offset=_off(meta))

    def false(self, meta: Any, items: list[Any]) -> Expr:
        return Literal(False, offset=_off(meta))

    def name(self, meta: Any, items: list[Any]) -> Expr:
        return Name(str(items[0]), offset=_off(meta))

    def string(self, meta: Any, items: list[Any]) -> Expr:
        return Literal(str(items[0])[1:-1], offset=_off(meta))

    def hex(self, meta: Any, items: list[Any]) -> Expr:
        return Literal(int(str(items[0]), 16), offset=_off(meta))

    def real(self, meta: Any, items: list[Any]) -> Expr:
        return Literal(float(str(items[0])), offset=_off(meta))

    def int(self, meta: Any, items: list[Any]) -> Expr:
        return Literal(int(str(items[0])), offset=_off(meta))


_TO_AST = _ToAst()

_TOKEN_NAMES = {
    "ASSIGN": "an assignment (:= = += -= *= /=)",
    "LOGIC": "&& or ||",
    "CMP": "a comparison",
    "SUM_OP": "+ or -",
    "PROD_OP": "* or /",
    "BIT_OR": "| or ^",
    "BIT_UNARY": "~ or !",
    "NAME": "a name",
    "STRING": "a string",
    "INT": "a number",
    "REAL": "a number",
    "HEX": "a number",
    "TRUE": "true",
    "FALSE": "false",
    "SEMICOLON": ";",
    "LPAR": "(",
    "RPAR": ")",
    "QMARK": "?",
    "COLON": ":",
    "MINUS": "-",
    "AMPERSAND": "&",
    "__ANON_0": "..",
}


def _expected(tokens: set[str]) -> str:
    names = sorted({_TOKEN_NAMES.get(t, "end of script" if t == "$END" else t) for t in tokens})
    return ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")


@dataclass
class Script:
    """A parsed script: ``run(env)`` evaluates each statement and returns the last value."""

    code: str
    statements: list[Expr]
    span: SourceSpan = field(default_factory=SourceSpan)
    field_name: str | None = None

    def run(self, env: Environment) -> Any:
        try:
            result: Any = None
            for statement in self.statements:
                result = statement.evaluate(env)
            return result
        except _Fail as exc:
            raise ScriptRuntimeError(
                f"error in script [{self.code}]: {exc}",
                span=self.span,
                offset=exc.offset,
                field=self.field_name,
            ) from None

    def run_bool(self, env: Environment) -> bool:
        """The script's result cast to bool (pre-conditions, ScriptCondition, Precondition)."""
        value = self.run(env)
        try:
            return as_bool(value)
        except _Fail as exc:
            raise ScriptRuntimeError(
                f"script [{self.code}] must give true or false: {exc}",
                span=self.span,
                field=self.field_name,
            ) from None


def parse_script(code: str, *, span: SourceSpan | None = None, field: str | None = None) -> Script:
    """Parse ``code``; a syntax error is a ``ScriptError`` at the script's file:line:column."""
    span = span or SourceSpan()
    if not code.strip():
        raise ScriptError("Empty Script", span=span, field=field, valid="e.g. x := 1")
    try:
        tree = _PARSER.parse(code)
    except lark.exceptions.UnexpectedCharacters as exc:
        raise ScriptError(
            f"unexpected character {code[exc.pos_in_stream]!r} in script [{code}]",
            span=span,
            offset=exc.pos_in_stream,
            field=field,
            valid=_expected(set(exc.allowed or ())),
        ) from None
    except lark.exceptions.UnexpectedToken as exc:
        token: Any = getattr(exc, "token", None)
        at_end = token is None or token.type == "$END"
        at = len(code) if at_end else token.start_pos
        what = "end of script" if at_end else f"'{token}'"
        raise ScriptError(
            f"unexpected {what} in script [{code}]",
            span=span,
            offset=at or 0,
            field=field,
            valid=_expected(set(exc.expected or ())),
        ) from None
    except lark.exceptions.UnexpectedEOF as exc:
        raise ScriptError(
            f"unexpected end of script [{code}]",
            span=span,
            offset=len(code),
            field=field,
            valid=_expected(set(exc.expected or ())),
        ) from None
    statements = _TO_AST.transform(tree)
    if isinstance(statements, Expr):
        statements = [statements]
    return Script(code, list(statements), span, field)


@dataclass
class DictEnvironment:
    """An environment over a plain dict (tests, and evaluating scripts outside a tree)."""

    values: dict[str, Any] = field(default_factory=dict)
    enums: Mapping[str, int] = field(default_factory=dict)

    def exists(self, name: str) -> bool:
        return name in self.values

    def get(self, name: str) -> Any:
        return self.values.get(name, EMPTY)

    def set(self, name: str, value: Any) -> None:
        self.values[name] = value
