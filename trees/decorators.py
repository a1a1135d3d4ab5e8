"""digsite's decorators with BehaviorTree.CPP v4 semantics (time from the injected clock).

Where BT.CPP loops inside one tick (RetryUntilSuccessful, Repeat), these retry on the *next*
tick, returning RUNNING in between, as py_trees' own Retry/Repeat do: a child that fails
instantly N times takes N ticks (0.1 s each at 10 Hz) and a tick is always bounded.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from py_trees.common import Status

from trees import entries
from trees._base import Behaviour, Decide, DigsiteDecorator
from trees.clock import Timed, reached
from trees.reasons import fail, failure_reason
from trees.script_env import int_now, int_param, resolve
from trees.specs import convert_literal

RUNNING, SUCCESS, FAILURE = Status.RUNNING, Status.SUCCESS, Status.FAILURE


class Timeout(Timed, DigsiteDecorator):
    """Halt the child and fail if it is still RUNNING ``msec`` after it started (0: never)."""

    bt_id = "Timeout"

    def __init__(self, name: str, child: Behaviour, msec: Any) -> None:
        super().__init__(name=name, child=child)
        self.msec_param = int_param(msec)  # an int, or FromBlackboard (read when the child starts)
        self.msec = int_now(msec, 0)
        self._start_s: float | None = None

    def initialise(self) -> None:
        self.msec = int(resolve(self.msec_param))
        self._start_s = self.now_s() if self.msec > 0 else None
        self._paused_at: float | None = None

    def on_pause(self) -> None:
        """A ``PauseUnless`` above holds the work: the time paused does not count."""
        if self._start_s is not None:
            self._paused_at = self.now_s()

    def on_resume(self) -> None:
        if self._start_s is not None and self._paused_at is not None:
            self._start_s += self.now_s() - self._paused_at
        self._paused_at = None

    def decide(self) -> Decide:
        if self._start_s is not None and self.decorated.status == RUNNING:
            elapsed_s = self.now_s() - self._start_s
            if reached(elapsed_s, self.msec / 1000.0):
                tip = self.decorated.tip()
                self.decorated.stop(Status.INVALID)
                return fail(
                    self,
                    f"{self.name}: timed out after {elapsed_s:.1f} s (limit "
                    f"{self.msec / 1000.0:g} s) while '{tip.name if tip else '?'}' "
                    "was running",
                )
        yield from self.decorated.tick()
        return self.decorated.status

    def bt_params(self) -> dict[str, Any]:
        return {"msec": self.msec_param}


class Delay(Timed, DigsiteDecorator):
    """Wait ``delay_msec`` (RUNNING), then tick the child and return its status."""

    bt_id = "Delay"

    def __init__(self, name: str, child: Behaviour, delay_msec: Any) -> None:
        super().__init__(name=name, child=child)
        self.delay_param = int_param(
            delay_msec
        )  # an int, or FromBlackboard (read when the wait starts)
        self.delay_msec = int_now(delay_msec, 0)
        self._start_s = 0.0
        self._waited = False

    def initialise(self) -> None:
        self.delay_msec = int(resolve(self.delay_param))
        self._start_s = self.now_s()
        self._waited = self.delay_msec <= 0

    def decide(self) -> Decide:
        if not self._waited:
            if not reached(self.now_s() - self._start_s, self.delay_msec / 1000.0):
                return RUNNING
            self._waited = True
        yield from self.decorated.tick()
        return self.decorated.status

    def bt_params(self) -> dict[str, Any]:
        return {"delay_msec": self.delay_param}


class RetryUntilSuccessful(DigsiteDecorator):
    """Tick the child until it succeeds; fail after ``num_attempts`` failures (-1: never)."""

    bt_id = "RetryUntilSuccessful"

    def __init__(self, name: str, child: Behaviour, num_attempts: Any) -> None:
        super().__init__(name=name, child=child)
        self.attempts_param = int_param(num_attempts)  # an int, or FromBlackboard (read every tick)
        self.num_attempts = int_now(num_attempts, -1)
        self.attempts = 0

    def initialise(self) -> None:
        self.attempts = 0

    def decide(self) -> Decide:
        self.num_attempts = int(resolve(self.attempts_param))
        yield from self.decorated.tick()
        status = self.decorated.status
        if status != FAILURE:
            return status
        self.attempts += 1
        if 0 <= self.num_attempts <= self.attempts:
            return fail(
                self,
                f"{self.name}: failed {self.attempts} attempt(s): {failure_reason(self.decorated)}",
            )
        return RUNNING  # the child re-initialises on the next tick

    def bt_params(self) -> dict[str, Any]:
        return {"num_attempts": self.attempts_param}


class Repeat(DigsiteDecorator):
    """Tick the child ``num_cycles`` times while it succeeds (-1: forever); fail when it fails."""

    bt_id = "Repeat"

    def __init__(self, name: str, child: Behaviour, num_cycles: Any) -> None:
        super().__init__(name=name, child=child)
        self.cycles_param = int_param(num_cycles)  # an int, or FromBlackboard (read every tick)
        self.num_cycles = int_now(num_cycles, -1)
        self.cycles = 0

    def initialise(self) -> None:
        self.cycles = 0

    def decide(self) -> Decide:
        self.num_cycles = int(resolve(self.cycles_param))
        yield from self.decorated.tick()
        status = self.decorated.status
        if status != SUCCESS:
            return status
        self.cycles += 1
        if 0 <= self.num_cycles <= self.cycles:
            return SUCCESS
        return RUNNING

    def bt_params(self) -> dict[str, Any]:
        return {"num_cycles": self.cycles_param}


class SubTreeNode(DigsiteDecorator):
    """One ``<SubTree ID=...>`` instance: passes its child's status through.

    Keeps what the tree file wrote (``subtree_id``, the remapping texts, ``_autoremap``) so the
    tree exports back to the same XML; the child's leaves already resolve their keys in the
    subtree's own blackboard namespace (``namespace``).
    """

    bt_id = "SubTree"

    def __init__(
        self,
        name: str,
        child: Behaviour,
        subtree_id: str,
        remapping: dict[str, str] | None = None,
        autoremap: bool = False,
        namespace: str = "",
    ) -> None:
        super().__init__(name=name, child=child)
        self.subtree_id = subtree_id
        self.remapping = dict(remapping or {})
        self.autoremap = autoremap
        self.namespace = namespace

    def decide(self) -> Decide:
        yield from self.decorated.tick()
        return self.decorated.status


INVALID = Status.INVALID  # BT.CPP's SKIPPED, as a node's tick result (the node stays IDLE)


def skipped_or(status_text: str) -> Status:
    """A BT.CPP NodeStatus name as a py_trees status (SKIPPED is INVALID: "not run")."""
    return {"SUCCESS": SUCCESS, "FAILURE": FAILURE, "RUNNING": RUNNING, "SKIPPED": INVALID}[
        status_text
    ]


class Precondition(DigsiteDecorator):
    """BT.CPP ``Precondition`` (``decorators/script_precondition.h``): tick the child if the
    script ``if`` is true, else return ``else`` (default FAILURE; SKIPPED is INVALID here).

    As in BT.CPP, once the child runs it is ticked without checking ``if`` again until it
    finishes, and a halt does not forget that it was running.
    """

    bt_id = "Precondition"
    can_skip = True

    def __init__(
        self, name: str, child: Behaviour, script: Any, env: Any, else_status: str = "FAILURE"
    ) -> None:
        super().__init__(name=name, child=child)
        self.script, self.env, self.else_status = script, env, else_status
        self.children_running = False

    def decide(self) -> Decide:
        if not self.children_running:
            self.children_running = self.script.run_bool(self.env)
        if not self.children_running:
            status = skipped_or(self.else_status)
            if status == FAILURE:
                return fail(self, f"{self.name}: [{self.script.code}] is false")
            return status
        yield from self.decorated.tick()
        status = self.decorated.status
        if status in (SUCCESS, FAILURE):
            self.children_running = False
        return status

    def bt_params(self) -> dict[str, Any]:
        return {"if": self.script.code, "else": self.else_status}


class RunOnce(DigsiteDecorator):
    """BT.CPP ``RunOnce`` (``decorators/run_once_node.h``): tick the child until it finishes
    once; afterwards SKIPPED (``then_skip``, the default) or the status it finished with."""

    bt_id = "RunOnce"
    can_skip = True

    def __init__(self, name: str, child: Behaviour, then_skip: Any = True) -> None:
        super().__init__(name=name, child=child)
        self.then_skip = then_skip
        self.already_ticked = False
        self.returned: Status = INVALID

    def decide(self) -> Decide:
        if self.already_ticked:
            return INVALID if resolve(self.then_skip) else self.returned
        yield from self.decorated.tick()
        status = self.decorated.status
        if status in (SUCCESS, FAILURE):
            self.already_ticked, self.returned = True, status
        return status

    def bt_params(self) -> dict[str, Any]:
        return {"then_skip": self.then_skip}


class EntryUpdated(DigsiteDecorator):
    """BT.CPP ``SkipUnlessUpdated`` / ``WaitValueUpdate`` (``src/decorators/
    updated_decorator.cpp``): tick the child only if ``entry`` was written since the node last
    looked, else SKIPPED (SkipUnlessUpdated) or RUNNING (WaitValueUpdate); a running child is
    ticked to its end without looking again."""

    can_skip = True

    def __init__(self, name: str, child: Behaviour, bt_id: str, entry: str, entry_key: str) -> None:
        super().__init__(name=name, child=child)
        self.bt_id = bt_id
        self.entry, self.entry_key = entry, entry_key
        self.if_not_updated = INVALID if bt_id == "SkipUnlessUpdated" else RUNNING
        self.seen = 0
        self.still_executing = False

    def decide(self) -> Decide:
        if not self.still_executing:
            current = entries.sequence_id(self.entry_key)
            if current is None:
                return self.if_not_updated
            previous, self.seen = self.seen, current
            if previous == current:
                return self.if_not_updated
        yield from self.decorated.tick()
        self.still_executing = self.decorated.status == RUNNING
        return self.decorated.status

    def stop(self, new_status: Status = INVALID) -> None:
        if new_status == INVALID:
            self.still_executing = False
        super().stop(new_status)

    def bt_params(self) -> dict[str, Any]:
        return {"entry": self.entry}


def parse_queue(text: str, item_type: type) -> list[Any]:
    """BT.CPP's ``convertFromString<SharedQueue<T>>``: items separated by ``;``."""
    parts = [p for p in text.split(";") if p != ""]
    return [convert_literal(p, item_type) for p in parts]


class Loop(DigsiteDecorator):
    """BT.CPP ``LoopInt`` / ``LoopDouble`` / ``LoopString`` / ``LoopBool``
    (``decorators/loop_node.h``): pop the next item of ``queue`` into ``value`` and tick the
    child with it, one item per tick (RUNNING in between); FAILURE as soon as the child fails;
    ``if_empty`` (SUCCESS, FAILURE or SKIPPED) once the queue is empty.

    ``queue`` is a literal (``"1;2;3"``, restarted whenever the node starts) or a blackboard
    entry holding a list or deque, which is consumed in place as BT.CPP's shared queue is.
    """

    can_skip = True

    def __init__(
        self,
        name: str,
        child: Behaviour,
        bt_id: str,
        item_type: type,
        queue: Any,
        value_key: str | None,
        if_empty: str = "SUCCESS",
        value_text: str | None = None,
    ) -> None:
        super().__init__(name=name, child=child)
        self.value_text = value_text
        self.bt_id, self.item_type, self.queue = bt_id, item_type, queue
        self.value_key, self.if_empty = value_key, if_empty
        self.static = None if hasattr(queue, "key") else parse_queue(str(queue), item_type)
        self.current: Any = None
        self.child_running = False

    def _shared_queue(self) -> Any:
        key = self.queue.key
        if not entries.exists(key):
            return None
        value = entries.read(key)
        if isinstance(value, str):  # text written by SetBlackboard: parse it once, then share
            value = deque(parse_queue(value, self.item_type))
            entries.write(key, value)
        return value

    def decide(self) -> Decide:
        popped = False
        if self.status != RUNNING:
            self.child_running = False
            if self.static is not None:
                self.current = deque(self.static)
        if not self.child_running:
            if self.static is None:
                self.current = self._shared_queue()
            if self.current:
                item = (
                    self.current.popleft()
                    if hasattr(self.current, "popleft")
                    else (self.current.pop(0))
                )
                popped = True
                if self.value_key is not None:
                    entries.write(self.value_key, item)
        if not popped and not self.child_running:
            return skipped_or(self.if_empty)
        yield from self.decorated.tick()
        status = self.decorated.status
        self.child_running = status == RUNNING
        if status == FAILURE:
            return FAILURE
        return RUNNING

    def bt_params(self) -> dict[str, Any]:
        params: dict[str, Any] = {"queue": str(self.queue), "if_empty": self.if_empty}
        if self.value_text is not None:
            params["value"] = self.value_text
        return params


class Scripted(DigsiteDecorator):
    """The pre/post-condition attributes BT.CPP evaluates around any node
    (``TreeNode::executeTick``, ``checkPreConditions``, ``checkPostConditions``, ``haltNode``
    in ``src/tree_node.cpp``), wrapped around the node they were written on.

    While the node is idle: ``_failureIf`` true -> FAILURE, ``_successIf`` true -> SUCCESS,
    ``_skipIf`` true -> SKIPPED, ``_while`` false -> SKIPPED, in that order, without ticking it.
    While it runs: ``_while`` false halts it and returns SKIPPED. When it finishes (ticked or
    decided by a pre-condition): ``_onSuccess`` or ``_onFailure``, then ``_post``. When it is
    halted while running: ``_onHalted``. SKIPPED is py_trees' INVALID: the node was not run;
    digsite's BT.CPP-faithful controls step over it (see ``trees/controls.py``).
    """

    PRE = ("_failureIf", "_successIf", "_skipIf", "_while")
    POST = ("_onHalted", "_onFailure", "_onSuccess", "_post")

    def __init__(self, child: Behaviour, scripts: dict[str, Any], env: Any) -> None:
        super().__init__(name=child.name, child=child)
        self.scripts, self.env = dict(scripts), env
        self.can_skip = "_skipIf" in scripts or "_while" in scripts

    @property
    def attributes(self) -> dict[str, str]:
        return {k: v.code for k, v in self.scripts.items()}

    @property
    def ports(self) -> Any:
        return getattr(self.decorated, "ports", None)

    def _pre(self) -> Status | None:
        for attr in self.PRE:
            script = self.scripts.get(attr)
            if script is None:
                continue
            if self.status != RUNNING:
                holds = script.run_bool(self.env)
                if holds and attr != "_while":
                    return {"_failureIf": FAILURE, "_successIf": SUCCESS, "_skipIf": INVALID}[attr]
                if not holds and attr == "_while":
                    return INVALID
            elif attr == "_while" and not script.run_bool(self.env):
                return INVALID  # _run stops us with INVALID: the child is halted, _onHalted runs
        return None

    def _run_post(self, attr: str) -> None:
        script = self.scripts.get(attr)
        if script is not None:
            script.run(self.env)

    def decide(self) -> Decide:
        status = self._pre()
        if status is None:
            yield from self.decorated.tick()
            status = self.decorated.status
            self.failure_reason = getattr(self.decorated, "failure_reason", None)
        if status == SUCCESS:
            self._run_post("_onSuccess")
        elif status == FAILURE:
            self._run_post("_onFailure")
            if self.failure_reason is None:
                self.failure_reason = f"{self.name}: failed by its _failureIf"
        if status in (SUCCESS, FAILURE):
            self._run_post("_post")
        return status

    def stop(self, new_status: Status = INVALID) -> None:
        halted = new_status == INVALID and self.status == RUNNING
        super().stop(new_status)
        if halted:
            self._run_post("_onHalted")
