"""The standard nodes: BehaviorTree.CPP v4 IDs mapped to py_trees behaviours, both ways.

``STANDARD`` is the catalogue the XML loader builds from (ports, child counts, builder);
``describe`` is its inverse, naming any node of a tree in BT.CPP terms (ID, attributes), which
the exporter, ``tree_signature`` and the displays share.

=======================  ===============================================================
BT.CPP                   py_trees / digsite
=======================  ===============================================================
Sequence                 ``py_trees.composites.Sequence(memory=True)``
ReactiveSequence         ``Sequence(memory=False)``
Fallback                 ``py_trees.composites.Selector(memory=True)``
ReactiveFallback         ``Selector(memory=False)``
Parallel                 ``ThresholdParallel(success_count, failure_count)``
Inverter                 ``py_trees.decorators.Inverter``
ForceSuccess             ``py_trees.decorators.FailureIsSuccess``
ForceFailure             ``py_trees.decorators.SuccessIsFailure``
KeepRunningUntilFailure  ``py_trees.decorators.SuccessIsRunning``
RetryUntilSuccessful     ``RetryUntilSuccessful(num_attempts)``
Repeat                   ``Repeat(num_cycles)``
Timeout / Delay          ``Timeout(msec)`` / ``Delay(delay_msec)`` on the injected clock
AlwaysSuccess / -Failure ``py_trees.behaviours.Success`` / ``Failure``
Sleep                    ``Sleep(msec)``
RecoveryNode (Nav2)      ``RecoveryNode(number_of_retries)``
PauseUnless (digsite)    ``PauseUnless(max_pauses, max_pause_msec)``
RepeatUntil (digsite)    ``RepeatUntil(max_cycles)``
=======================  ===============================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import py_trees
from py_trees import behaviours as pb
from py_trees import composites as pc
from py_trees import decorators as pd

from trees._base import Behaviour
from trees.actions import ScriptCondition, ScriptNode, Sleep, UnsetBlackboard, WasEntryUpdated
from trees.controls import (
    BtFallback,
    BtReactive,
    BtSequence,
    IfThenElse,
    ParallelAll,
    PauseUnless,
    RecoveryNode,
    RepeatUntil,
    Switch,
    ThresholdParallel,
    TryCatch,
    WhileDoElse,
    resolve_threshold,
)
from trees.decorators import (
    Delay,
    EntryUpdated,
    Loop,
    Precondition,
    Repeat,
    RetryUntilSuccessful,
    RunOnce,
    Scripted,
    SubTreeNode,
    Timeout,
)
from trees.ports import Scope
from trees.script_env import BlackboardEnv, FromBlackboard
from trees.scripting import Script
from trees.specs import LeafSpec, PortSpec, format_literal

__all__ = [
    "BUILTIN_LEAVES",
    "STANDARD",
    "UNSUPPORTED",
    "Delay",
    "NodeDescription",
    "PauseUnless",
    "RecoveryNode",
    "Repeat",
    "RepeatUntil",
    "RetryUntilSuccessful",
    "Sleep",
    "StandardNode",
    "SubTreeNode",
    "ThresholdParallel",
    "Timeout",
    "describe",
]

NodeKind = Literal["Control", "Decorator", "Action", "Condition", "SubTree"]
Build = Callable[[str, list[Behaviour], dict[str, Any]], Behaviour]
Check = Callable[[dict[str, Any], int], str | None]


@dataclass
class BuildContext:
    """What a node that reads scripts or blackboard keys needs from the loader."""

    scope: Scope
    env: BlackboardEnv
    raw: dict[str, str]
    script: Callable[[str], Script]  # parse one attribute as a script (errors: file:line:col)

    def key(self, text: str) -> str:
        """The absolute key an ``entry``/``key`` text names (``{k}`` or ``k``)."""
        t = text.strip()
        name = t[1:-1].strip() if t.startswith("{") and t.endswith("}") else t
        binding = self.scope.resolve(name)
        if not hasattr(binding, "key"):
            raise ValueError(f"'{name}' is set to a literal by the enclosing <SubTree>")
        return str(binding.key)


BuildWithContext = Callable[[str, list[Behaviour], dict[str, Any], BuildContext], Behaviour]


@dataclass(frozen=True)
class StandardNode:
    """A node type the loader knows without the skill registry."""

    id: str
    kind: NodeKind
    build: Build
    ports: tuple[PortSpec, ...] = ()
    min_children: int = 1
    max_children: int | None = None
    builtin: bool = True  # part of BT.CPP (Groot2 knows it); False: ours, listed in the palette
    description: str = ""
    check: Check | None = None
    build_ctx: BuildWithContext | None = None  # used instead of build when set
    literal_ports: frozenset[str] = frozenset()  # scripts and names: never read at run time


def _int_port(name: str, default: int | None, description: str) -> PortSpec:
    return PortSpec(name, "input", int, default=default, description=description)


def _at_least(port: str, lo: int, *, or_minus_one: bool = False) -> Check:
    def check(params: dict[str, Any], _n: int) -> str | None:
        value = params.get(port)
        if (
            value is None
            or isinstance(value, FromBlackboard)
            or value >= lo
            or (or_minus_one and value == -1)
        ):
            return None
        return f"{port} must be >= {lo}" + (" or -1 (no limit)" if or_minus_one else "")

    return check


def _parallel_check(params: dict[str, Any], n: int) -> str | None:
    for port in ("success_count", "failure_count"):
        if isinstance(params.get(port), FromBlackboard):
            continue
        t = resolve_threshold(params.get(port, -1 if port == "success_count" else 1), n)
        if not 1 <= t <= n:
            return (
                f"{port}={params.get(port)} means {t} of {n} children; it must be between "
                f"1 and {n} (negative values count from the end: -1 is all)"
            )
    return None


def _ctrl(id_: str, build: Build, description: str, **kw: Any) -> StandardNode:
    return StandardNode(id_, "Control", build, description=description, **kw)


def _deco(
    id_: str,
    build: Callable[[str, Behaviour, dict[str, Any]], Behaviour],
    description: str,
    **kw: Any,
) -> StandardNode:
    return StandardNode(
        id_,
        "Decorator",
        lambda n, c, p: build(n, c[0], p),
        min_children=1,
        max_children=1,
        description=description,
        **kw,
    )


def _leaf(
    id_: str, build: Callable[[str, dict[str, Any]], Behaviour], description: str, **kw: Any
) -> StandardNode:
    return StandardNode(
        id_,
        "Action",
        lambda n, c, p: build(n, p),
        min_children=0,
        max_children=0,
        description=description,
        **kw,
    )


_NODES = [
    _ctrl(
        "Sequence",
        lambda n, c, p: pc.Sequence(n, memory=True, children=c),
        "tick children in order; resume at the running child",
    ),
    _ctrl(
        "ReactiveSequence",
        lambda n, c, p: pc.Sequence(n, memory=False, children=c),
        "tick children in order from the first, every tick",
    ),
    _ctrl(
        "Fallback",
        lambda n, c, p: pc.Selector(n, memory=True, children=c),
        "try children in order until one succeeds; resume at the running child",
    ),
    _ctrl(
        "ReactiveFallback",
        lambda n, c, p: pc.Selector(n, memory=False, children=c),
        "try children in order from the first, every tick",
    ),
    _ctrl(
        "Parallel",
        lambda n, c, p: ThresholdParallel(n, c, **p),
        "tick all unfinished children; succeed/fail on thresholds",
        ports=(
            _int_port("success_count", -1, "children that must succeed (-1: all)"),
            _int_port("failure_count", 1, "children whose failure fails the node"),
        ),
        check=_parallel_check,
    ),
    _ctrl(
        "RecoveryNode",
        lambda n, c, p: RecoveryNode(n, c, **p),
        "tick child 1; on failure tick child 2 (the recovery) and retry child 1",
        ports=(_int_port("number_of_retries", 1, "how many recoveries to try"),),
        min_children=2,
        max_children=2,
        builtin=False,
        check=_at_least("number_of_retries", 0),
    ),
    _ctrl(
        "PauseUnless",
        lambda n, c, p: PauseUnless(n, c, **p),
        "conditions..., work: pause the work (RUNNING, not ticked) while a condition fails",
        ports=(
            _int_port("max_pauses", -1, "pauses allowed before failing (-1: any)"),
            _int_port("max_pause_msec", 0, "longest single pause (0: no limit)"),
        ),
        min_children=2,
        builtin=False,
        check=lambda p, n: (
            _at_least("max_pauses", 0, or_minus_one=True)(p, n)
            or _at_least("max_pause_msec", 0)(p, n)
        ),
    ),
    _ctrl(
        "RepeatUntil",
        lambda n, c, p: RepeatUntil(n, c, **p),
        "condition, body: run the body until the condition holds",
        ports=(_int_port("max_cycles", -1, "bodies allowed before failing (-1: any)"),),
        min_children=2,
        max_children=2,
        builtin=False,
        check=_at_least("max_cycles", 0, or_minus_one=True),
    ),
    _deco("Inverter", lambda n, c, p: pd.Inverter(n, c), "swap SUCCESS and FAILURE"),
    _deco(
        "ForceSuccess", lambda n, c, p: pd.FailureIsSuccess(n, c), "SUCCESS once the child finishes"
    ),
    _deco(
        "ForceFailure", lambda n, c, p: pd.SuccessIsFailure(n, c), "FAILURE once the child finishes"
    ),
    _deco(
        "KeepRunningUntilFailure",
        lambda n, c, p: pd.SuccessIsRunning(n, c),
        "restart the child on SUCCESS; FAILURE when it fails",
    ),
    _deco(
        "RetryUntilSuccessful",
        lambda n, c, p: RetryUntilSuccessful(n, c, **p),
        "retry the failing child up to num_attempts times",
        ports=(_int_port("num_attempts", None, "attempts before failing (-1: forever)"),),
        check=_at_least("num_attempts", 1, or_minus_one=True),
    ),
    _deco(
        "Repeat",
        lambda n, c, p: Repeat(n, c, **p),
        "run the child num_cycles times",
        ports=(_int_port("num_cycles", None, "successes needed (-1: forever)"),),
        check=_at_least("num_cycles", 1, or_minus_one=True),
    ),
    _deco(
        "Timeout",
        lambda n, c, p: Timeout(n, c, **p),
        "halt the child and fail after msec (0: never)",
        ports=(_int_port("msec", None, "limit in milliseconds of clock time"),),
        check=_at_least("msec", 0),
    ),
    _deco(
        "Delay",
        lambda n, c, p: Delay(n, c, **p),
        "wait delay_msec, then tick the child",
        ports=(_int_port("delay_msec", None, "wait in milliseconds of clock time"),),
        check=_at_least("delay_msec", 0),
    ),
    _leaf("AlwaysSuccess", lambda n, p: pb.Success(name=n), "SUCCESS"),
    _leaf("AlwaysFailure", lambda n, p: pb.Failure(name=n), "FAILURE"),
    _leaf(
        "Sleep",
        lambda n, p: Sleep(n, **p),
        "RUNNING for msec, then SUCCESS",
        ports=(_int_port("msec", None, "milliseconds of clock time"),),
        check=_at_least("msec", 0),
    ),
]


_STATUS = ("SUCCESS", "FAILURE", "SKIPPED", "RUNNING")


def _context_only(name: str, children: list[Behaviour], params: dict[str, Any]) -> Behaviour:
    raise RuntimeError(f"'{name}' reads scripts or keys: build it with build_ctx")


def _str_port(name: str, description: str, *, required: bool = True, **kw: Any) -> PortSpec:
    return PortSpec(name, "input", str, required=required, description=description, **kw)


def _script_leaf(id_: str, kind: NodeKind, cls: Any, description: str) -> StandardNode:
    return StandardNode(
        id_,
        kind,
        _context_only,
        ports=(_str_port("code", "the script (BT.CPP's scripting language)"),),
        min_children=0,
        max_children=0,
        description=description,
        build_ctx=lambda n, c, p, ctx: cls(n, ctx.script("code"), ctx.env),
        literal_ports=frozenset({"code"}),
    )


def _entry_key(ctx: BuildContext) -> str:
    return ctx.key(ctx.raw["entry"])


def _switch(cases: int) -> StandardNode:
    # "any": BT.CPP reads them with getInput<std::string>, which prints numbers as text
    ports = (
        PortSpec("variable", "input", "any", required=False, description="the value to match"),
        *(
            PortSpec(f"case_{i}", "input", "any", required=False, description=f"case {i}")
            for i in range(1, cases + 1)
        ),
    )
    return StandardNode(
        f"Switch{cases}",
        "Control",
        lambda n, c, p: Switch(
            n,
            c,
            f"Switch{cases}",
            p.get("variable"),
            [p.get(f"case_{i}") for i in range(1, cases + 1)],
        ),
        ports=ports,
        min_children=cases + 1,
        max_children=cases + 1,
        description="tick the child of the case that matches 'variable'; the last is the default",
    )


def _loop(id_: str, item_type: type) -> StandardNode:
    return StandardNode(
        id_,
        "Decorator",
        _context_only,
        ports=(
            PortSpec("queue", "input", "any", description="items separated by ';', or {key}"),
            PortSpec(
                "if_empty", "input", _STATUS[:3], default="SUCCESS", description="status when empty"
            ),
            PortSpec("value", "output", item_type, required=False, description="the item popped"),
        ),
        min_children=1,
        max_children=1,
        description="pop an item of the queue into value and tick the child, until empty",
        build_ctx=lambda n, c, p, ctx: Loop(
            n,
            c[0],
            id_,
            item_type,
            p["queue"],
            p["value"].key if isinstance(p.get("value"), FromBlackboard) else None,
            p.get("if_empty", "SUCCESS"),
            ctx.raw.get("value"),
        ),
    )


def _entry_decorator(id_: str, description: str) -> StandardNode:
    return StandardNode(
        id_,
        "Decorator",
        _context_only,
        ports=(PortSpec("entry", "input", "any", description="the entry to watch ({key} or key)"),),
        min_children=1,
        max_children=1,
        description=description,
        build_ctx=lambda n, c, p, ctx: EntryUpdated(
            n, c[0], id_, ctx.raw["entry"], _entry_key(ctx)
        ),
    )


def _parallel_all_check(params: dict[str, Any], n: int) -> str | None:
    value = params.get("max_failures", 1)
    if isinstance(value, FromBlackboard):
        return None
    t = resolve_threshold(value, n)
    if n < t:
        return f"max_failures={value} is more than its {n} children (it could never fail)"
    return None


_NODES += [
    _script_leaf("Script", "Action", ScriptNode, "run a script on the blackboard; SUCCESS"),
    _script_leaf("ScriptCondition", "Condition", ScriptCondition, "SUCCESS if the script is true"),
    StandardNode(
        "UnsetBlackboard",
        "Action",
        _context_only,
        ports=(_str_port("key", "name of the entry to remove"),),
        min_children=0,
        max_children=0,
        description="remove a blackboard entry",
        build_ctx=lambda n, c, p, ctx: UnsetBlackboard(
            n, ctx.raw["key"], ctx.key(ctx.raw["key"]), ctx.env.declared
        ),
        literal_ports=frozenset({"key"}),
    ),
    StandardNode(
        "WasEntryUpdated",
        "Action",
        _context_only,
        ports=(PortSpec("entry", "input", "any", description="the entry to watch ({key} or key)"),),
        min_children=0,
        max_children=0,
        description="SUCCESS if the entry was written since the last tick of this node",
        build_ctx=lambda n, c, p, ctx: WasEntryUpdated(n, ctx.raw["entry"], _entry_key(ctx)),
    ),
    _entry_decorator(
        "SkipUnlessUpdated", "tick the child only if the entry was written, else skip"
    ),
    _entry_decorator("WaitValueUpdate", "RUNNING until the entry is written, then tick the child"),
    StandardNode(
        "Precondition",
        "Decorator",
        _context_only,
        ports=(
            _str_port("if", "the condition (a script)"),
            PortSpec("else", "input", _STATUS, default="FAILURE", description="status if false"),
        ),
        min_children=1,
        max_children=1,
        description="tick the child if the script is true, else return 'else'",
        build_ctx=lambda n, c, p, ctx: Precondition(
            n, c[0], ctx.script("if"), ctx.env, p.get("else", "FAILURE")
        ),
        literal_ports=frozenset({"if", "else"}),
    ),
    _ctrl(
        "IfThenElse",
        lambda n, c, p: IfThenElse(n, c),
        "if child 1 succeeds tick child 2, else child 3 (FAILURE with two children)",
        min_children=2,
        max_children=3,
    ),
    _ctrl(
        "WhileDoElse",
        lambda n, c, p: WhileDoElse(n, c),
        "every tick: child 1 decides between child 2 and child 3 (halting the other)",
        min_children=2,
        max_children=3,
    ),
    *(_switch(k) for k in range(2, 7)),
    _ctrl(
        "SequenceWithMemory",
        lambda n, c, p: BtSequence(n, c, "SequenceWithMemory"),
        "Sequence that resumes at a failed child instead of starting over",
    ),
    _ctrl(
        "AsyncSequence",
        lambda n, c, p: BtSequence(n, c, "AsyncSequence"),
        "Sequence that returns RUNNING after each child that succeeds at once",
    ),
    _ctrl(
        "AsyncFallback",
        lambda n, c, p: BtFallback(n, c, "AsyncFallback"),
        "Fallback that returns RUNNING after each child that fails at once",
    ),
    _ctrl(
        "ParallelAll",
        lambda n, c, p: ParallelAll(n, c, **p),
        "tick all children until all finish; FAILURE if max_failures of them failed",
        ports=(_int_port("max_failures", 1, "failures that fail the node (-1: all)"),),
        check=_parallel_all_check,
    ),
    _ctrl(
        "TryCatch",
        lambda n, c, p: TryCatch(n, c, **p),
        "children 1..n-1 as a Sequence; on failure run the last child, then FAILURE",
        ports=(
            PortSpec(
                "catch_on_halt", "input", bool, default=False, description="run the catch on halt"
            ),
        ),
        min_children=2,
    ),
    _deco(
        "RunOnce",
        lambda n, c, p: RunOnce(n, c, **p),
        "tick the child until it finishes once; then skip (or repeat its status)",
        ports=(PortSpec("then_skip", "input", bool, default=True, description="skip afterwards"),),
    ),
    _loop("LoopInt", int),
    _loop("LoopDouble", float),
    _loop("LoopString", str),
    _loop("LoopBool", bool),
]

STANDARD: dict[str, StandardNode] = {node.id: node for node in _NODES}

# Standard leaves that read or write the blackboard: bound like registered leaves.
BUILTIN_LEAVES: dict[str, LeafSpec] = {
    "SetBlackboard": LeafSpec(
        "SetBlackboard",
        "Action",
        "trees.actions:SetBlackboard",
        (
            PortSpec("value", "input", "any", description="text to write, or {entry} to copy"),
            PortSpec("output_key", "input", "any", description="name of the entry to write"),
        ),
        "write a value to the blackboard entry named output_key",
    ),
}

UNSUPPORTED: dict[str, str] = {
    name: "not a BT.CPP 4.10 builtin (an old or optional name); digsite does not provide it"
    for name in (
        "ReactiveParallel",
        "ManualSelector",
        "SubTreePlus",
        "SequenceStar",
        "FallbackStar",
    )
}

# Sequence-like and Fallback-like nodes whose BT.CPP-faithful class also steps over SKIPPED
# children; the loader uses them instead of py_trees' composites when a child can skip.
SKIP_AWARE: dict[str, Callable[[str, list[Behaviour]], Behaviour]] = {
    "Sequence": lambda n, c: BtSequence(n, c, "Sequence"),
    "Fallback": lambda n, c: BtFallback(n, c, "Fallback"),
    "ReactiveSequence": lambda n, c: BtReactive(n, c, "ReactiveSequence"),
    "ReactiveFallback": lambda n, c: BtReactive(n, c, "ReactiveFallback"),
}


def can_skip(node: Behaviour) -> bool:
    """Whether ``node`` may return BT.CPP's SKIPPED (py_trees INVALID) to its parent."""
    flag = getattr(node, "can_skip", None)
    if flag is not None:
        return bool(flag)
    if isinstance(node, py_trees.decorators.Decorator):
        return can_skip(node.decorated)
    if isinstance(node, py_trees.composites.Composite) and node.children:
        return all(can_skip(c) for c in node.children)
    return False


@dataclass
class NodeDescription:
    """A node in BT.CPP terms: ID, kind, name, attributes as written, children."""

    id: str
    kind: NodeKind
    name: str
    attrs: dict[str, str] = field(default_factory=dict)
    children: list[Behaviour] = field(default_factory=list)


def _params(node: Any) -> dict[str, str]:
    return {k: format_literal(v) for k, v in node.bt_params().items()}


def _stock(node: Behaviour) -> tuple[str, dict[str, str]] | None:
    """BT.CPP ID and attributes of a stock py_trees node, if it has an equivalent."""
    t = type(node)
    if t is pc.Sequence:
        return ("Sequence" if node.memory else "ReactiveSequence"), {}  # type: ignore[attr-defined]
    if t is pc.Selector:
        return ("Fallback" if node.memory else "ReactiveFallback"), {}  # type: ignore[attr-defined]
    simple = {
        pd.Inverter: "Inverter",
        pd.FailureIsSuccess: "ForceSuccess",
        pd.SuccessIsFailure: "ForceFailure",
        pd.SuccessIsRunning: "KeepRunningUntilFailure",
        pb.Success: "AlwaysSuccess",
        pb.Failure: "AlwaysFailure",
    }
    if t in simple:
        return simple[t], {}
    if t is pd.Retry:
        return "RetryUntilSuccessful", {"num_attempts": str(node.num_failures)}  # type: ignore[attr-defined]
    if t is pd.Repeat:
        return "Repeat", {"num_cycles": str(node.num_success)}  # type: ignore[attr-defined]
    if t is pc.Parallel:
        return _stock_parallel(node)  # type: ignore[arg-type]
    return None


def _stock_parallel(node: py_trees.composites.Parallel) -> tuple[str, dict[str, str]] | None:
    policy = node.policy
    if isinstance(policy, py_trees.common.ParallelPolicy.SuccessOnOne):
        return "Parallel", {"success_count": "1", "failure_count": "1"}
    if isinstance(policy, py_trees.common.ParallelPolicy.SuccessOnAll) and policy.synchronise:
        return "Parallel", {"success_count": "-1", "failure_count": "1"}
    return None


def describe(node: Behaviour) -> NodeDescription | None:
    """``node`` in BT.CPP terms, or None if BT.CPP has no equivalent."""
    if isinstance(node, Scripted):
        inner = describe(node.decorated)
        if inner is not None:
            inner.attrs.update(node.attributes)
        return inner
    ports = getattr(node, "ports", None)
    if ports is not None and hasattr(ports, "spec") and hasattr(ports, "raw"):
        return NodeDescription(ports.spec.id, ports.spec.kind, node.name, dict(ports.raw))
    if isinstance(node, SubTreeNode):
        attrs = dict(node.remapping)
        if node.autoremap:
            attrs["_autoremap"] = "true"
        return NodeDescription("SubTree", "SubTree", node.name, attrs, list(node.children))
    bt_id = getattr(node, "bt_id", "")
    if bt_id in STANDARD and hasattr(node, "bt_params"):
        return NodeDescription(
            bt_id, STANDARD[bt_id].kind, node.name, _params(node), list(node.children)
        )
    stock = _stock(node)
    if stock is None:
        return None
    bt_id, attrs = stock
    if bt_id == "Parallel" or bt_id in STANDARD:
        return NodeDescription(bt_id, STANDARD[bt_id].kind, node.name, attrs, list(node.children))
    return None
