"""digsite's control nodes: BT.CPP's threshold Parallel, and the recovery, pause and loop
controls compiled mission trees need (Nav2's RecoveryNode, PauseUnless, RepeatUntil)."""

from __future__ import annotations

import re
from typing import Any

from py_trees.common import Status

from trees._base import Behaviour, Decide, DigsiteControl, stop_running
from trees.clock import Timed, reached
from trees.ports import PortValueError
from trees.reasons import fail, failure_reason
from trees.script_env import ENUMS, int_param, resolve
from trees.scripting import to_std_string

RUNNING, SUCCESS, FAILURE = Status.RUNNING, Status.SUCCESS, Status.FAILURE
INVALID = Status.INVALID  # a child's BT.CPP SKIPPED (it was not run)


def resolve_threshold(count: int, n_children: int) -> int:
    """BT.CPP's reading of a Parallel threshold: negative counts from the end (-1: all)."""
    return max(n_children + count + 1, 0) if count < 0 else count


class ThresholdParallel(DigsiteControl):
    """BT.CPP v4 ``Parallel``: tick every unfinished child each tick.

    SUCCESS once ``success_count`` children have succeeded; FAILURE once ``failure_count``
    have failed, or once so many failed that ``success_count`` can no longer be reached.
    Finished children are not ticked again; RUNNING ones are halted when the node finishes.
    Negative counts mean "all but |n|-1" (-1: all children).
    """

    bt_id = "Parallel"

    def __init__(
        self, name: str, children: list[Behaviour], success_count: int = -1, failure_count: int = 1
    ) -> None:
        super().__init__(name=name, children=children)
        self.success_count = int_param(success_count)  # int, or FromBlackboard (every tick)
        self.failure_count = int_param(failure_count)
        self._done: set[int] = set()
        self._successes = 0
        self._failures = 0

    def initialise(self) -> None:
        self._done, self._successes, self._failures = set(), 0, 0

    def thresholds(self) -> tuple[int, int]:
        n = len(self.children)
        return (
            resolve_threshold(int(resolve(self.success_count)), n),
            resolve_threshold(int(resolve(self.failure_count)), n),
        )

    def decide(self) -> Decide:
        need_s, need_f = self.thresholds()
        n = len(self.children)
        skipped = 0  # BT.CPP (parallel_node.cpp): SKIPPED children count towards "all" (-1)
        counts_skips = int(resolve(self.success_count)) < 0
        for i, child in enumerate(self.children):
            if i in self._done:
                continue
            status = yield from self.tick_child(child)
            if status == SUCCESS:
                self._done.add(i)
                self._successes += 1
            elif status == FAILURE:
                self._done.add(i)
                self._failures += 1
            elif status == INVALID:
                skipped += 1
            if self._successes >= need_s or (counts_skips and self._successes + skipped >= need_s):
                stop_running(self.children)
                return SUCCESS
            if n - self._failures < need_s or self._failures >= need_f:
                stop_running(self.children)
                return self._fail(need_s)
        return INVALID if skipped == n else RUNNING

    def _fail(self, need_s: int) -> Status:
        failed = [c for c in self.children if c.status == FAILURE]
        self.current_child = failed[-1] if failed else None
        details = "; ".join(f"{c.name}: {failure_reason(c)}" for c in failed)
        return fail(
            self,
            f"{self.name}: {len(failed)} of {len(self.children)} children failed "
            f"(success needs {need_s}): {details}",
        )

    def bt_params(self) -> dict[str, Any]:
        return {"success_count": self.success_count, "failure_count": self.failure_count}


class RecoveryNode(DigsiteControl):
    """Nav2's RecoveryNode: tick the main child; when it fails, tick the recovery child and,
    if that succeeds, retry the main child, at most ``number_of_retries`` times.

    Fails when the recovery fails or the retries are used up, saying how often it tried and
    why the main child failed last. Like Nav2, a failure and its recovery run in the same tick.
    """

    bt_id = "RecoveryNode"

    def __init__(self, name: str, children: list[Behaviour], number_of_retries: int = 1) -> None:
        super().__init__(name=name, children=children)
        self.number_of_retries = int(number_of_retries)
        self.retries = 0
        self._in_recovery = False
        self._main_reason: str | None = None

    def initialise(self) -> None:
        self.retries, self._in_recovery, self._main_reason = 0, False, None

    def decide(self) -> Decide:
        main, recovery = self.children
        while True:
            if not self._in_recovery:
                status = yield from self.tick_child(main)
                if status != FAILURE:
                    return status
                self._main_reason = failure_reason(main)
                if self.retries >= self.number_of_retries:
                    return self._exhausted(main, recovery)
                self._in_recovery = True
            status = yield from self.tick_child(recovery)
            if status == RUNNING:
                return RUNNING
            if status == FAILURE:
                return fail(
                    self,
                    f"{self.name}: recovery '{recovery.name}' failed: "
                    f"{failure_reason(recovery)} (after '{main.name}' failed: "
                    f"{self._main_reason})",
                )
            self.retries += 1
            self._in_recovery = False

    def _exhausted(self, main: Behaviour, recovery: Behaviour) -> Status:
        self.current_child = main
        if self.number_of_retries == 0:
            return fail(self, f"{self.name}: {self._main_reason}")
        return fail(
            self,
            f"{self.name}: failed {self.retries + 1} times ({self.retries} "
            f"recoveries by '{recovery.name}'): {self._main_reason}",
        )

    def bt_params(self) -> dict[str, Any]:
        return {"number_of_retries": self.number_of_retries}


class PauseUnless(Timed, DigsiteControl):
    """An eternal guard that pauses instead of aborting.

    Children: one or more conditions, then the work. Every tick the conditions are checked;
    while all hold the work is ticked. When one fails the work is *paused*: not ticked, left
    RUNNING, and the node returns RUNNING; it resumes where it was once the conditions hold
    again. Running descendants of the work that define ``on_pause()`` / ``on_resume()`` are
    told (a base move can stop its tracks). Bounded: FAILURE after more than ``max_pauses``
    pauses (-1: any number) or one pause longer than ``max_pause_msec`` (0: no limit), naming
    the condition that failed and its reason.
    """

    bt_id = "PauseUnless"

    def __init__(
        self, name: str, children: list[Behaviour], max_pauses: int = -1, max_pause_msec: int = 0
    ) -> None:
        super().__init__(name=name, children=children)
        self.max_pauses = int(max_pauses)
        self.max_pause_msec = int(max_pause_msec)
        self.pauses = 0
        self.paused = False
        self._pause_start_s = 0.0
        self._told: list[Behaviour] = []

    def initialise(self) -> None:
        self.pauses, self.paused, self._told = 0, False, []

    def decide(self) -> Decide:
        *conditions, work = self.children
        blocked = None
        for condition in conditions:
            status = yield from self.tick_child(condition)
            if status != SUCCESS:
                blocked = condition
                break
        if blocked is None:
            if self.paused:
                self._resume()
            return (yield from self.tick_child(work))
        return self._hold(blocked, work)

    def _hold(self, blocked: Behaviour, work: Behaviour) -> Status:
        why = failure_reason(blocked) or f"'{blocked.name}' is {blocked.status.value}"
        if not self.paused:
            self.paused = True
            self.pauses += 1
            self._pause_start_s = self.now_s() if self.max_pause_msec > 0 else 0.0
            self._pause(work)
            if 0 <= self.max_pauses < self.pauses:
                stop_running([work])
                return fail(
                    self,
                    f"{self.name}: '{blocked.name}' failed {self.pauses} times, "
                    f"more than max_pauses={self.max_pauses}: {why}",
                )
        if self.max_pause_msec > 0:
            paused_s = self.now_s() - self._pause_start_s
            if reached(paused_s, self.max_pause_msec / 1000.0):
                stop_running([work])
                return fail(
                    self,
                    f"{self.name}: paused {paused_s:.1f} s waiting for "
                    f"'{blocked.name}' (max_pause_msec={self.max_pause_msec}): "
                    f"{why}",
                )
        return RUNNING

    def _pause(self, work: Behaviour) -> None:
        self._told = [n for n in work.iterate() if n.status == RUNNING and hasattr(n, "on_pause")]
        for node in self._told:
            node.on_pause()  # type: ignore[attr-defined]

    def _resume(self) -> None:
        self.paused = False
        for node in self._told:
            if hasattr(node, "on_resume"):
                node.on_resume()
        self._told = []

    def bt_params(self) -> dict[str, Any]:
        return {"max_pauses": self.max_pauses, "max_pause_msec": self.max_pause_msec}


class RepeatUntil(DigsiteControl):
    """Loop: if the condition (child 1) holds, SUCCESS; else run the body (child 2) and check
    again, at most ``max_cycles`` bodies (-1: no limit). The paper's Algorithm 1 loop.

    A failing body fails the loop (its reason propagates). After a body succeeds the
    condition is checked in the same tick; the next body starts on the next tick.
    """

    bt_id = "RepeatUntil"

    def __init__(self, name: str, children: list[Behaviour], max_cycles: int = -1) -> None:
        super().__init__(name=name, children=children)
        self.max_cycles = int(max_cycles)
        self.cycles = 0
        self._in_body = False

    def initialise(self) -> None:
        self.cycles, self._in_body = 0, False

    def decide(self) -> Decide:
        condition, body = self.children
        if not self._in_body:
            status = yield from self.tick_child(condition)
            if status != FAILURE:
                return status
            if self._out_of_cycles():
                return self._give_up(condition)
            self._in_body = True
        status = yield from self.tick_child(body)
        if status != SUCCESS:
            return status
        self.cycles += 1
        self._in_body = False
        status = yield from self.tick_child(condition)
        if status != FAILURE:
            return status
        if self._out_of_cycles():
            return self._give_up(condition)
        self._in_body = True  # the next body starts on the next tick
        return RUNNING

    def _out_of_cycles(self) -> bool:
        return 0 <= self.max_cycles <= self.cycles

    def _give_up(self, condition: Behaviour) -> Status:
        self.current_child = None
        return fail(
            self,
            f"{self.name}: '{condition.name}' still not met after {self.cycles} "
            f"cycles (max_cycles={self.max_cycles})",
        )

    def bt_params(self) -> dict[str, Any]:
        return {"max_cycles": self.max_cycles}


def halt(child: Behaviour) -> None:
    """BT.CPP's ``haltChild``: halt it if it runs, and make it idle."""
    if child.status != INVALID:
        child.stop(INVALID)


class BtSequence(DigsiteControl):
    """BT.CPP's ``Sequence``, ``SequenceWithMemory`` and ``AsyncSequence``
    (``src/controls/sequence_node.cpp``, ``sequence_with_memory_node.cpp``), SKIPPED included.

    Tick children in order from the current one; a SKIPPED (INVALID) child is stepped over;
    SUCCESS when all are done, SKIPPED if all were skipped. On FAILURE, ``Sequence`` and
    ``AsyncSequence`` start again from the first child next time; ``SequenceWithMemory``
    halts the failed child and those after it and resumes at the failed child (a halt does not
    reset it either). ``AsyncSequence`` and ``SequenceWithMemory`` return RUNNING after a child
    that started and succeeded in the same tick (BT.CPP's wake-up: one such child per tick).
    The loader uses this class for ``Sequence`` only when a child can be SKIPPED; otherwise
    py_trees' ``Sequence(memory=True)``, which behaves the same.
    """

    def __init__(self, name: str, children: list[Behaviour], bt_id: str = "Sequence") -> None:
        super().__init__(name=name, children=children)
        self.bt_id = bt_id
        self.memory = bt_id == "SequenceWithMemory"
        self.yields = bt_id in ("AsyncSequence", "SequenceWithMemory")
        self.index = 0
        self.skipped = 0

    def initialise(self) -> None:
        self.skipped = 0

    def decide(self) -> Decide:
        n = len(self.children)
        while self.index < n:
            child = self.children[self.index]
            before = child.status
            status = yield from self.tick_child(child)
            if status == RUNNING:
                return RUNNING
            if status == FAILURE:
                if self.memory:
                    for later in self.children[self.index :]:
                        halt(later)
                else:
                    self.index = 0
                return FAILURE
            self.index += 1
            if status == INVALID:
                self.skipped += 1
            elif self.yields and before != RUNNING and self.index < n:
                return RUNNING
        all_skipped = self.skipped == n
        self.index, self.skipped = 0, 0
        return INVALID if all_skipped else SUCCESS

    def stop(self, new_status: Status = INVALID) -> None:
        if new_status == INVALID and not self.memory:
            self.index, self.skipped = 0, 0
        super().stop(new_status)


class BtFallback(DigsiteControl):
    """BT.CPP's ``Fallback`` and ``AsyncFallback`` (``src/controls/fallback_node.cpp``), SKIPPED
    included: try children in order until one succeeds; SKIPPED children are stepped over;
    FAILURE when all failed, SKIPPED if all were skipped. ``AsyncFallback`` returns RUNNING
    after a child that started and failed in the same tick."""

    def __init__(self, name: str, children: list[Behaviour], bt_id: str = "Fallback") -> None:
        super().__init__(name=name, children=children)
        self.bt_id = bt_id
        self.yields = bt_id == "AsyncFallback"
        self.index = 0
        self.skipped = 0

    def initialise(self) -> None:
        self.skipped = 0

    def decide(self) -> Decide:
        n = len(self.children)
        while self.index < n:
            child = self.children[self.index]
            before = child.status
            status = yield from self.tick_child(child)
            if status == RUNNING:
                return RUNNING
            if status == SUCCESS:
                self.index = 0
                return SUCCESS
            self.index += 1
            if status == INVALID:
                self.skipped += 1
            elif self.yields and before != RUNNING and self.index < n:
                return RUNNING
        all_skipped = self.skipped == n
        self.index, self.skipped = 0, 0
        if all_skipped:
            return INVALID
        self.current_child = self.children[-1] if self.children else None
        return FAILURE

    def stop(self, new_status: Status = INVALID) -> None:
        if new_status == INVALID:
            self.index, self.skipped = 0, 0
        super().stop(new_status)


class BtReactive(DigsiteControl):
    """BT.CPP's ``ReactiveSequence`` / ``ReactiveFallback`` (``src/controls/
    reactive_sequence.cpp``, ``reactive_fallback.cpp``) with SKIPPED children: every tick from
    the first child; a RUNNING child halts all the others; SKIPPED if every child skipped.
    Used by the loader only when a child can be SKIPPED (else py_trees' memoryless
    Sequence/Selector)."""

    def __init__(self, name: str, children: list[Behaviour], bt_id: str) -> None:
        super().__init__(name=name, children=children)
        self.bt_id = bt_id
        self.stop_on = FAILURE if bt_id == "ReactiveSequence" else SUCCESS

    def decide(self) -> Decide:
        all_skipped = True
        for child in self.children:
            status = yield from self.tick_child(child)
            all_skipped &= status == INVALID
            if status == RUNNING:
                for other in self.children:
                    if other is not child:
                        halt(other)
                return RUNNING
            if status == self.stop_on:
                return status
        if all_skipped:
            return INVALID
        return SUCCESS if self.stop_on == FAILURE else FAILURE


class IfThenElse(DigsiteControl):
    """BT.CPP ``IfThenElse`` (``src/controls/if_then_else_node.cpp``): tick the condition
    (child 1) until it finishes; on SUCCESS tick child 2, on FAILURE child 3 (or FAIL with two
    children), until that one finishes. The condition is not re-checked while a branch runs."""

    bt_id = "IfThenElse"

    def __init__(self, name: str, children: list[Behaviour]) -> None:
        super().__init__(name=name, children=children)
        self.branch = 0

    def decide(self) -> Decide:
        if self.branch == 0:
            status = yield from self.tick_child(self.children[0])
            if status == RUNNING:
                return RUNNING
            if status == SUCCESS:
                self.branch = 1
            elif status == FAILURE and len(self.children) == 3:
                self.branch = 2
            elif status == FAILURE:
                return fail(self, f"{self.name}: {failure_reason(self.children[0])}")
            else:
                raise RuntimeError(
                    f"IfThenElse '{self.name}': its condition was skipped (BT.CPP throws "
                    "'Something unexpected happened in IfThenElseNode')"
                )
        status = yield from self.tick_child(self.children[self.branch])
        if status != RUNNING:
            self.branch = 0
        return status

    def stop(self, new_status: Status = INVALID) -> None:
        if new_status == INVALID:
            self.branch = 0
        super().stop(new_status)


class WhileDoElse(DigsiteControl):
    """BT.CPP ``WhileDoElse`` (``src/controls/while_do_else_node.cpp``): every tick the
    condition (child 1) decides: SUCCESS ticks child 2 (halting child 3), FAILURE ticks child 3
    (halting child 2; FAILURE with two children). A reactive IfThenElse."""

    bt_id = "WhileDoElse"

    def decide(self) -> Decide:
        condition, *branches = self.children
        status = yield from self.tick_child(condition)
        if status == RUNNING:
            return RUNNING
        if status == SUCCESS:
            if len(branches) == 2:
                halt(branches[1])
            return (yield from self.tick_child(branches[0]))
        if status == FAILURE:
            if len(branches) == 2:
                halt(branches[0])
                return (yield from self.tick_child(branches[1]))
            return fail(self, f"{self.name}: {failure_reason(condition)}")
        raise RuntimeError(
            f"WhileDoElse '{self.name}': its condition was skipped (BT.CPP returns IDLE, "
            "which its parent refuses)"
        )


def _leading_int(text: str, enums: dict[str, int]) -> int | None:
    if text in enums:
        return enums[text]
    m = re.match(r"-?\d+", text)
    return int(m.group(0)) if m else None


def _leading_real(text: str) -> float | None:
    m = re.match(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:inf|nan)", text)
    return float(m.group(0)) if m else None


def switch_matches(variable: str, case: str, enums: dict[str, int]) -> bool:
    """BT.CPP ``details::CheckStringEquality``: equal strings, or equal as integers (enums
    included, leading digits as ``std::from_chars`` reads them), or as reals within float eps."""
    if variable == case:
        return True
    a, b = _leading_int(variable, enums), _leading_int(case, enums)
    if a is not None and b is not None and a == b:
        return True
    x, y = _leading_real(variable), _leading_real(case)
    return x is not None and y is not None and abs(x - y) <= 1.1920928955078125e-07


def _as_text(value: Any) -> str:
    return to_std_string(value) if isinstance(value, int | float | str) else str(value)


class Switch(DigsiteControl):
    """BT.CPP ``Switch2`` .. ``Switch6`` (``controls/switch_node.h``): tick the child whose
    ``case_i`` equals ``variable`` (compared as BT.CPP does), else the last (default) child;
    a running child is halted when another case is selected."""

    def __init__(
        self, name: str, children: list[Behaviour], bt_id: str, variable: Any, cases: list[Any]
    ) -> None:
        super().__init__(name=name, children=children)
        self.bt_id, self.variable, self.cases = bt_id, variable, cases
        self.running = -1

    def _match(self) -> int:
        try:
            variable = _as_text(resolve(self.variable)) if self.variable is not None else None
        except PortValueError:
            variable = None  # no variable: the default child
        if variable is None:
            return len(self.cases)
        for i, case in enumerate(self.cases):
            try:
                text = _as_text(resolve(case)) if case is not None else None
            except PortValueError:
                text = None
            if text is not None and switch_matches(variable, text, ENUMS):
                return i
        return len(self.cases)

    def decide(self) -> Decide:
        match = self._match()
        if self.running not in (-1, match):
            halt(self.children[self.running])
        status = yield from self.tick_child(self.children[match])
        self.running = match if status == RUNNING else -1
        return status

    def stop(self, new_status: Status = INVALID) -> None:
        if new_status == INVALID:
            self.running = -1
        super().stop(new_status)

    def bt_params(self) -> dict[str, Any]:
        params = {} if self.variable is None else {"variable": self.variable}
        for i, case in enumerate(self.cases, start=1):
            if case is not None:
                params[f"case_{i}"] = case
        return params


class ParallelAll(DigsiteControl):
    """BT.CPP ``ParallelAll`` (``src/controls/parallel_all_node.cpp``): tick every unfinished
    child each tick until all have finished; then FAILURE if ``max_failures`` or more failed
    (negative: n + max_failures + 1), else SUCCESS. SKIPPED if every child skipped."""

    bt_id = "ParallelAll"

    def __init__(self, name: str, children: list[Behaviour], max_failures: Any = 1) -> None:
        super().__init__(name=name, children=children)
        self.max_failures = max_failures
        self.completed: set[int] = set()
        self.failures = 0

    def initialise(self) -> None:
        self.completed, self.failures = set(), 0

    def decide(self) -> Decide:
        n = len(self.children)
        threshold = resolve_threshold(int(resolve(self.max_failures)), n)
        if n < threshold:
            raise RuntimeError(
                f"ParallelAll '{self.name}': max_failures={threshold} is more than its {n} "
                "children (BT.CPP: 'Can never fail')"
            )
        skipped = 0
        for i, child in enumerate(self.children):
            if i in self.completed:
                continue
            status = yield from self.tick_child(child)
            if status in (SUCCESS, FAILURE):
                self.completed.add(i)
                self.failures += status == FAILURE
            elif status == INVALID:
                skipped += 1
        if skipped == n:
            return INVALID
        if skipped + len(self.completed) < n:
            return RUNNING
        stop_running(self.children)
        failed = self.failures >= threshold
        self.completed, self.failures = set(), 0
        if failed:
            bad = [c for c in self.children if c.status == FAILURE]
            return fail(
                self,
                f"{self.name}: {len(bad)} of {n} children failed (max_failures {threshold}): "
                + "; ".join(f"{c.name}: {failure_reason(c)}" for c in bad),
            )
        return SUCCESS

    def bt_params(self) -> dict[str, Any]:
        return {"max_failures": self.max_failures}


class TryCatch(DigsiteControl):
    """BT.CPP 4.10 ``TryCatch`` (``src/controls/try_catch_node.cpp``): children 1..n-1 are a
    Sequence (the try block); when one fails, the try block is halted and the last child (the
    catch) runs to its end, then the node FAILS whatever the catch returned. With
    ``catch_on_halt``, halting the node during the try block ticks the catch once (halting it
    if it runs)."""

    bt_id = "TryCatch"

    def __init__(self, name: str, children: list[Behaviour], catch_on_halt: Any = False) -> None:
        super().__init__(name=name, children=children)
        self.catch_on_halt = catch_on_halt
        self.index = 0
        self.skipped = 0
        self.in_catch = False
        self._try_reason: str | None = None

    def initialise(self) -> None:
        self.skipped, self.in_catch = 0, False

    def decide(self) -> Decide:
        *tries, catch = self.children
        if not self.in_catch:
            while self.index < len(tries):
                child = tries[self.index]
                status = yield from self.tick_child(child)
                if status == RUNNING:
                    return RUNNING
                if status == FAILURE:
                    self._try_reason = f"'{child.name}' failed: {failure_reason(child)}"
                    stop_running(tries)
                    self.index, self.in_catch = 0, True
                    break
                self.index += 1
                self.skipped += status == INVALID
            else:
                all_skipped = self.skipped == len(tries)
                self.index, self.skipped = 0, 0
                return INVALID if all_skipped else SUCCESS
        status = yield from self.tick_child(catch)
        if status == RUNNING:
            return RUNNING
        self.index, self.in_catch = 0, False
        self.current_child = None
        return fail(self, f"{self.name}: {self._try_reason} (caught by '{catch.name}')")

    def stop(self, new_status: Status = INVALID) -> None:
        if (
            new_status == INVALID
            and self.status == RUNNING
            and not self.in_catch
            and resolve(self.catch_on_halt)
        ):
            *tries, catch = self.children
            stop_running(tries)
            for _ in catch.tick():
                pass
            if catch.status == RUNNING:
                catch.stop(INVALID)
        if new_status == INVALID:
            self.index, self.skipped, self.in_catch = 0, 0, False
        super().stop(new_status)

    def bt_params(self) -> dict[str, Any]:
        return {"catch_on_halt": self.catch_on_halt}
