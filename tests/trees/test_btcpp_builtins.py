"""BT.CPP's builtin nodes, tick by tick, against what BehaviorTree.CPP does for the same tree.

Each test loads a tree from XML (as an author writes it), ticks it and compares, per tick, the
root's status and what the leaves did (``a:R`` ticked and returned RUNNING, ``a:halt`` halted)
with a transcript derived by hand from BT.CPP's source (4.8.2, the version the conformance
harness builds; TryCatch from 4.10): the file and function are named in each docstring. A
digsite tick is ``Tree::tickExactlyOnce()``: a node that calls ``emitWakeUpSignal()`` returns
RUNNING and the next child runs on the next tick. SKIPPED (py_trees INVALID) shows as ``K``.
"""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from trees import entries
from trees.clock import ManualClock, setup_tree
from trees.leaf import Leaf
from trees.registry import SkillRegistry
from trees.scripting import ScriptRuntimeError
from trees.specs import LeafSpec, PortSpec
from trees.xml import parse_tree_text

LOG: list[str] = []
CODE = {"S": Status.SUCCESS, "F": Status.FAILURE, "R": Status.RUNNING}
LETTER = {Status.SUCCESS: "S", Status.FAILURE: "F", Status.RUNNING: "R", Status.INVALID: "K"}


class Step(Leaf):
    """Returns the statuses of its ``script`` port in turn (the last one repeats)."""

    count = 0

    def update(self) -> Status:
        script = self.ports.get("script")
        letter = script[min(self.count, len(script) - 1)]
        self.count += 1
        LOG.append(f"{self.name}:{letter}")
        return CODE[letter]

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            LOG.append(f"{self.name}:halt")


REG = SkillRegistry([LeafSpec("Step", "Action", Step, (PortSpec("script", "input", str),))])


def load(body: str):
    LOG.clear()
    py_trees.blackboard.Blackboard.clear()
    text = f'<root BTCPP_format="4">\n<BehaviorTree ID="T">\n{body}\n</BehaviorTree>\n</root>\n'
    tree = parse_tree_text(text, REG, file="t.xml")
    setup_tree(tree.root, clock=ManualClock())
    return tree


def transcript(body: str, ticks: int, before=None) -> list[tuple[str, list[str]]]:
    tree = load(body)
    if before is not None:
        before()
    out = []
    for _ in range(ticks):
        LOG.clear()
        tree.root.tick_once()
        out.append((LETTER[tree.root.status], list(LOG)))
    return out


def bb(name: str):
    return entries.read("/" + name)


# -- controls --------------------------------------------------------------------------------


def test_if_then_else():
    """controls/if_then_else_node.cpp IfThenElseNode::tick: the condition runs to its end, then
    the branch runs to its end without the condition being ticked again."""
    body = """<IfThenElse><Step name="c" script="RS"/><Step name="a" script="RS"/>
              <Step name="b" script="S"/></IfThenElse>"""
    assert transcript(body, 4) == [
        ("R", ["c:R"]),
        ("R", ["c:S", "a:R"]),
        ("S", ["a:S"]),
        ("S", ["c:S", "a:S"]),
    ]
    two = '<IfThenElse><Step name="c" script="F"/><Step name="a" script="S"/></IfThenElse>'
    assert transcript(two, 1) == [("F", ["c:F"])]
    three = """<IfThenElse><Step name="c" script="F"/><Step name="a" script="S"/>
               <Step name="b" script="RF"/></IfThenElse>"""
    assert transcript(three, 2) == [("R", ["c:F", "b:R"]), ("F", ["b:F"])]


def test_while_do_else():
    """controls/while_do_else_node.cpp WhileDoElseNode::tick: the condition every tick; the
    branch it picks runs, the other is halted (haltChild)."""
    body = """<WhileDoElse><Step name="c" script="SSF"/><Step name="d" script="R"/>
              <Step name="e" script="S"/></WhileDoElse>"""
    assert transcript(body, 3) == [
        ("R", ["c:S", "d:R"]),
        ("R", ["c:S", "d:R"]),
        ("S", ["c:F", "d:halt", "e:S"]),
    ]
    two = '<WhileDoElse><Step name="c" script="F"/><Step name="d" script="S"/></WhileDoElse>'
    assert transcript(two, 1) == [("F", ["c:F"])]


def test_switch_matches_as_bt_cpp_compares_strings():
    """controls/switch_node.h SwitchNode::tick and switch_node.cpp CheckStringEquality: the
    variable 2.0 (a script's double, printed "2.000000") equals case "2" as integers; no match
    ticks the default (last) child."""
    body = """<Sequence><Script code="v := 1 + 1"/>
              <Switch3 variable="{v}" case_1="1" case_2="2" case_3="x">
                <Step name="one" script="S"/><Step name="two" script="S"/>
                <Step name="x" script="S"/><Step name="default" script="S"/>
              </Switch3></Sequence>"""
    assert transcript(body, 1) == [("S", ["two:S"])]
    nothing = body.replace('code="v := 1 + 1"', "code=\"v := 'y'\"")
    assert transcript(nothing, 1) == [("S", ["default:S"])]


def test_switch_halts_the_running_case_when_another_matches():
    """SwitchNode::tick: ``if(running_child_ != -1 && running_child_ != match_index)
    haltChild(running_child_)``; the variable is read every tick."""
    body = """<Sequence><Script code="n := 0"/>
              <ReactiveSequence><Script code="n += 1; v := n &gt; 1 ? 'b' : 'a'"/>
                <Switch2 variable="{v}" case_1="a" case_2="b">
                  <Step name="a" script="R"/><Step name="b" script="S"/>
                  <Step name="default" script="S"/>
                </Switch2></ReactiveSequence></Sequence>"""
    assert transcript(body, 2) == [("R", ["a:R"]), ("S", ["a:halt", "b:S"])]


def test_sequence_with_memory_resumes_at_the_failed_child():
    """controls/sequence_with_memory_node.cpp SequenceWithMemory::tick: a FAILURE halts the
    failed child and those after it but keeps current_child_idx_; after a child that succeeded
    from IDLE it emits a wake-up and returns RUNNING."""
    body = """<SequenceWithMemory><Step name="a" script="S"/><Step name="b" script="FS"/>
              <Step name="c" script="S"/></SequenceWithMemory>"""
    assert transcript(body, 4) == [
        ("R", ["a:S"]),
        ("F", ["b:F"]),
        ("R", ["b:S"]),
        ("S", ["c:S"]),
    ]
    plain = body.replace("SequenceWithMemory", "Sequence")
    assert transcript(plain, 2) == [("F", ["a:S", "b:F"]), ("S", ["a:S", "b:S", "c:S"])]


def test_async_sequence_and_async_fallback_yield_after_each_instant_child():
    """controls/sequence_node.cpp and fallback_node.cpp with asynch_: a child that finishes from
    IDLE (SUCCESS, resp. FAILURE) is followed by emitWakeUpSignal() and RUNNING."""
    seq = '<AsyncSequence><Step name="a" script="S"/><Step name="b" script="S"/></AsyncSequence>'
    assert transcript(seq, 2) == [("R", ["a:S"]), ("S", ["b:S"])]
    fb = '<AsyncFallback><Step name="a" script="F"/><Step name="b" script="S"/></AsyncFallback>'
    assert transcript(fb, 2) == [("R", ["a:F"]), ("S", ["b:S"])]
    failing = (
        '<AsyncSequence><Step name="a" script="S"/><Step name="b" script="F"/></AsyncSequence>'
    )
    assert transcript(failing, 3) == [("R", ["a:S"]), ("F", ["b:F"]), ("R", ["a:S"])]


@pytest.mark.parametrize("max_failures, last", [(1, "F"), (2, "S")])
def test_parallel_all_waits_for_every_child(max_failures, last):
    """controls/parallel_all_node.cpp ParallelAllNode::tick: finished children are not ticked
    again; when all are done, FAILURE if failure_count_ >= max_failures."""
    body = f"""<ParallelAll max_failures="{max_failures}"><Step name="a" script="S"/>
               <Step name="b" script="RF"/><Step name="c" script="RRS"/></ParallelAll>"""
    assert transcript(body, 3) == [
        ("R", ["a:S", "b:R", "c:R"]),
        ("R", ["b:F", "c:R"]),
        (last, ["c:S"]),
    ]


def test_parallel_all_threshold_above_children_is_refused_at_load():
    from base.errors import TreeFileError

    with pytest.raises(TreeFileError, match="could never fail"):
        load('<ParallelAll max_failures="3"><Step name="a" script="S"/></ParallelAll>')


def test_try_catch_runs_the_catch_then_fails():
    """controls/try_catch_node.cpp (4.10) TryCatchNode::tick: a failing try child enters catch
    mode; the catch runs to its end and the node returns FAILURE whatever it returned."""
    body = """<TryCatch><Step name="a" script="S"/><Step name="b" script="FS"/>
              <Step name="catch" script="RS"/></TryCatch>"""
    assert transcript(body, 3) == [
        ("R", ["a:S", "b:F", "catch:R"]),
        ("F", ["catch:S"]),
        ("S", ["a:S", "b:S"]),
    ]


def test_try_catch_on_halt_runs_the_catch_once():
    """TryCatchNode::halt with catch_on_halt=true: halt the try block, tick the catch child."""
    body = """<ReactiveSequence><Step name="guard" script="SF"/>
              <TryCatch catch_on_halt="true"><Step name="a" script="R"/>
              <Step name="catch" script="S"/></TryCatch></ReactiveSequence>"""
    assert transcript(body, 2) == [
        ("R", ["guard:S", "a:R"]),
        ("F", ["guard:F", "a:halt", "catch:S"]),
    ]


# -- decorators ------------------------------------------------------------------------------


@pytest.mark.parametrize("then_skip, third", [("true", ["b:S"]), ("false", ["b:S"])])
def test_run_once(then_skip, third):
    """decorators/run_once_node.h RunOnceNode::tick: after the child finished once, SKIPPED
    (then_skip) or the stored status; the Sequence steps over a SKIPPED child."""
    body = f"""<Sequence><RunOnce then_skip="{then_skip}"><Step name="a" script="RS"/></RunOnce>
               <Step name="b" script="S"/></Sequence>"""
    assert transcript(body, 3) == [("R", ["a:R"]), ("S", ["a:S", "b:S"]), ("S", third)]
    failing = f"""<Sequence><RunOnce then_skip="{then_skip}"><Step name="a" script="F"/></RunOnce>
                  <Step name="b" script="S"/></Sequence>"""
    expected = ("S", ["b:S"]) if then_skip == "true" else ("F", [])
    assert transcript(failing, 2) == [("F", ["a:F"]), expected]


def test_loop_int_pops_one_item_per_tick():
    """decorators/loop_node.h LoopNode<int>::tick: pop the front into value, tick the child,
    RUNNING after each child success; if_empty once the queue is empty."""
    body = """<Sequence><Script code="sum := 0"/>
              <LoopInt queue="1;2;3" value="{x}"><Script code="sum += x"/></LoopInt>
              <ScriptCondition code="sum == 6"/></Sequence>"""
    tree = load(body)
    statuses = []
    for _ in range(4):
        tree.root.tick_once()
        statuses.append(LETTER[tree.root.status])
    assert statuses == ["R", "R", "R", "S"]
    assert bb("x") == 3 and bb("sum") == 6


def test_loop_over_a_blackboard_queue_and_failure():
    """LoopNode with queue="{q}": the shared queue is consumed in place; a failing child fails
    the loop at once (the rest stays queued); if_empty="FAILURE" when it is empty."""
    body = """<Sequence><SetBlackboard value="a;b;c" output_key="q"/>
              <LoopString queue="{q}" value="{s}" if_empty="FAILURE">
                <ScriptCondition code="s != 'b'"/></LoopString></Sequence>"""
    assert [st for st, _ in transcript(body, 2)] == ["R", "F"]
    assert list(bb("q")) == ["c"]
    empty = '<LoopDouble queue="" if_empty="FAILURE"><AlwaysSuccess/></LoopDouble>'
    assert transcript(empty, 1) == [("F", [])]


def test_precondition():
    """decorators/script_precondition.h PreconditionNode::tick: a false ``if`` returns ``else``
    without ticking; once the child runs it is ticked to its end without checking again."""
    running = """<ReactiveSequence><RunOnce><Script code="n := 0"/></RunOnce>
                 <Script code="n += 1"/>
                 <Precondition if="n == 1" else="FAILURE">
                   <Step name="a" script="RS"/></Precondition>
                 </ReactiveSequence>"""
    assert transcript(running, 3) == [("R", ["a:R"]), ("S", ["a:S"]), ("F", [])]
    skipped = """<Sequence><Precondition if="false" else="SKIPPED"><Step name="a" script="S"/>
                 </Precondition><Step name="b" script="S"/></Sequence>"""
    assert transcript(skipped, 1) == [("S", ["b:S"])]


def test_entry_updated_nodes():
    """actions/updated_action.cpp EntryUpdatedAction::tick and decorators/updated_decorator.cpp
    EntryUpdatedDecorator::tick: compare the entry's sequence id with the one seen last."""

    def write_x():
        entries.write("/x", 1)

    was = """<ReactiveFallback><WasEntryUpdated entry="x"/>
             <Step name="not" script="F"/></ReactiveFallback>"""
    assert transcript(was, 2, before=write_x) == [("S", []), ("F", ["not:F"])]
    skip = """<Sequence><SkipUnlessUpdated entry="{x}"><Step name="a" script="S"/>
              </SkipUnlessUpdated><Step name="b" script="S"/></Sequence>"""
    assert transcript(skip, 2, before=write_x) == [("S", ["a:S", "b:S"]), ("S", ["b:S"])]
    wait = '<WaitValueUpdate entry="x"><Step name="a" script="S"/></WaitValueUpdate>'
    assert transcript(wait, 1) == [("R", [])]
    assert transcript(wait, 1, before=write_x) == [("S", ["a:S"])]


# -- actions ---------------------------------------------------------------------------------


def test_script_and_script_condition():
    """actions/script_node.h ScriptNode::tick (always SUCCESS) and script_condition.h."""
    body = """<Sequence><Script code="a := 2; b := a * 3 + 1; s := 'n=' .. b"/>
              <ScriptCondition code="b == 7 &amp;&amp; s == 'n=7.000000'"/></Sequence>"""
    assert transcript(body, 1) == [("S", [])]
    assert bb("a") == 2 and bb("b") == 7.0


def test_set_blackboard_in_bt_cpp_form_and_unset():
    """actions/set_blackboard_node.h: output_key is the entry's name; value="{other}" copies
    the other entry; unset_blackboard_node.h removes the entry (it no longer exists)."""
    body = """<Sequence><SetBlackboard value="hello" output_key="greeting"/>
              <SetBlackboard value="{greeting}" output_key="copy"/>
              <UnsetBlackboard key="greeting"/>
              <Fallback><WasEntryUpdated entry="greeting"/><Step name="gone" script="S"/></Fallback>
              </Sequence>"""
    assert transcript(body, 1) == [("S", ["gone:S"])]
    assert bb("copy") == "hello" and not entries.exists("/greeting")


def test_unset_entry_is_not_found_by_scripts():
    """After UnsetBlackboard the entry is gone: a script reading it throws 'Variable not found'
    (operators.hpp ExprName::evaluate)."""
    tree = load(
        '<Sequence><Script code="x := 1"/><UnsetBlackboard key="x"/>'
        '<Script code="y := x"/></Sequence>'
    )
    with pytest.raises(ScriptRuntimeError, match="Variable not found: x"):
        tree.root.tick_once()


# -- pre/post conditions (tree_node.cpp executeTick, checkPreConditions, checkPostConditions) --


def test_skip_if_and_all_children_skipped():
    """checkPreConditions: _skipIf true while IDLE -> SKIPPED; sequence_node.cpp: a Sequence
    whose children were all skipped is SKIPPED itself."""
    body = (
        '<Sequence><Step name="a" script="S" _skipIf="true"/><Step name="b" script="S"/></Sequence>'
    )
    assert transcript(body, 1) == [("S", ["b:S"])]
    alone = '<Sequence><Step name="a" script="S" _skipIf="1 &lt; 2"/></Sequence>'
    assert transcript(alone, 1) == [("K", [])]


def test_success_and_failure_if_skip_the_tick_and_run_post_conditions():
    """checkPreConditions returns SUCCESS/FAILURE without tick(); executeTick then runs
    checkPostConditions: _onSuccess / _onFailure, then _post."""
    body = """<Sequence><Step name="a" script="F" _successIf="true" _onSuccess="ok := 1"
              _post="p := 1"/><ScriptCondition code="ok == 1 &amp;&amp; p == 1"/></Sequence>"""
    assert transcript(body, 1) == [("S", [])]
    failing = """<Fallback><Step name="a" script="S" _failureIf="true" _onFailure="why := 'f'"/>
                 <ScriptCondition code="why == 'f'"/></Fallback>"""
    assert transcript(failing, 1) == [("S", [])]


def test_while_halts_a_running_node_and_on_halted_runs():
    """checkPreConditions: _while false while RUNNING -> haltNode() (which runs _onHalted) and
    SKIPPED; a ReactiveSequence steps over the skipped child."""
    body = """<Sequence><Script code="n := 0; h := 0"/>
              <ReactiveSequence><Script code="n += 1; go := n &lt; 3"/>
                <Step name="a" script="R" _while="go" _onHalted="h := 1"/>
              </ReactiveSequence><ScriptCondition code="h == 1"/></Sequence>"""
    assert transcript(body, 3) == [("R", ["a:R"]), ("R", ["a:R"]), ("S", ["a:halt"])]


def test_while_false_from_idle_skips():
    body = (
        '<Fallback><Step name="a" script="S" _while="false"/><Step name="b" script="F"/></Fallback>'
    )
    assert transcript(body, 1) == [("F", ["b:F"])]


# -- standard-node parameters read from the blackboard ----------------------------------------


def test_repeat_and_retry_read_their_counts_from_the_blackboard():
    """decorators/repeat_node.cpp RepeatNode::tick reads num_cycles with getInput every tick
    (read_parameter_from_ports_), and returns RUNNING after a child that succeeded from IDLE
    (wake-up); retry_node.cpp the same for num_attempts."""
    body = """<Sequence><Script code="n := 3"/>
              <Repeat num_cycles="{n}"><Step name="a" script="S"/></Repeat></Sequence>"""
    assert transcript(body, 3) == [("R", ["a:S"]), ("R", ["a:S"]), ("S", ["a:S"])]
    retry = """<Sequence><Script code="k := 2"/>
               <RetryUntilSuccessful num_attempts="{k}"><Step name="a" script="F"/>
               </RetryUntilSuccessful></Sequence>"""
    assert transcript(retry, 2) == [("R", ["a:F"]), ("F", ["a:F"])]


def test_timeout_reads_msec_when_it_starts():
    """decorators/timeout_node.cpp TimeoutNode::tick reads msec when the timer starts."""
    tree = load(
        """<Sequence><Script code="t := 200"/>
           <Timeout msec="{t}"><Step name="a" script="R"/></Timeout></Sequence>"""
    )
    clock = ManualClock()
    setup_tree(tree.root, clock=clock)
    statuses = []
    for _ in range(3):
        tree.root.tick_once()
        statuses.append(LETTER[tree.root.status])
        clock.advance(0.1)
    assert statuses == ["R", "R", "F"]


def test_a_parameter_nobody_wrote_is_a_clear_error():
    from trees.ports import PortValueError

    tree = load('<Repeat num_cycles="{n}"><Step name="a" script="S"/></Repeat>')
    with pytest.raises(PortValueError, match="has not been written"):
        tree.root.tick_once()


def test_every_new_node_exports_back_to_the_same_tree():
    """describe() names each node in BT.CPP terms: load -> export -> load keeps the tree."""
    from trees.xml_export import export_xml, tree_signature

    body = """<Sequence>
      <Switch2 variable="{v}" case_1="a" case_2="b">
        <AlwaysSuccess/><AlwaysSuccess/><AlwaysFailure/></Switch2>
      <LoopInt queue="1;2" value="{x}"><AlwaysSuccess _skipIf="x == 2"/></LoopInt>
      <TryCatch><AlwaysSuccess/><AlwaysFailure/></TryCatch>
      <ParallelAll max_failures="{m}"><AlwaysSuccess/></ParallelAll>
      <Repeat num_cycles="{n}"><AlwaysSuccess/></Repeat>
      <Precondition if="a" else="SKIPPED"><AlwaysSuccess/></Precondition>
      <IfThenElse><ScriptCondition code="x &gt; 1"/><Script code="y := 2"/></IfThenElse>
      <WhileDoElse><AlwaysSuccess/><AlwaysSuccess/><AlwaysFailure/></WhileDoElse>
      <SequenceWithMemory><AlwaysSuccess/></SequenceWithMemory>
      <AsyncSequence><AlwaysSuccess/></AsyncSequence><AsyncFallback><AlwaysFailure/></AsyncFallback>
      <WasEntryUpdated entry="x"/>
      <SkipUnlessUpdated entry="{x}"><AlwaysSuccess/></SkipUnlessUpdated>
      <WaitValueUpdate entry="x"><AlwaysSuccess/></WaitValueUpdate>
      <UnsetBlackboard key="x"/><RunOnce then_skip="false"><AlwaysSuccess/></RunOnce>
      <SetBlackboard value="1" output_key="k" _post="z := 1"/>
    </Sequence>"""
    tree = load(body)
    text = export_xml(tree.root)
    again = parse_tree_text(text, REG, file="exported.xml")
    assert tree_signature(again.root) == tree_signature(tree.root)
    assert '<AlwaysSuccess _skipIf="x == 2"/>' in text and 'output_key="k"' in text


def test_parallel_counts_skipped_children_towards_all():
    """controls/parallel_node.cpp ParallelNode::tick: with a negative success_count a SKIPPED
    child counts as done (even a lone skipped child gives SUCCESS); with a positive one, every
    child skipped makes the Parallel SKIPPED."""
    body = """<Parallel success_count="-1" failure_count="1">
              <Step name="a" script="RS"/><Step name="b" script="S" _skipIf="true"/></Parallel>"""
    assert transcript(body, 2) == [("R", ["a:R"]), ("S", ["a:S"])]
    alone = '<Parallel><Step name="a" script="S" _skipIf="true"/></Parallel>'
    assert transcript(alone, 1) == [("S", [])]
    counted = alone.replace("<Parallel>", '<Parallel success_count="1">')
    assert transcript(counted, 1) == [("K", [])]
