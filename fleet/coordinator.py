"""The fleet coordinator: a deterministic state machine over trucks, loading queues and dumps.

It owns every truck's phase and payload, each excavator's loading queue (one truck under the
bucket, the rest at the staging point) and each dump's slots. It drives two ports: a
``TravelModel`` (``DistributionTravel`` or SUMO) that moves trucks between places, and one
``Loader`` per truck-loading excavator that reports bucket passes. Time moves only through
``step(t)`` / ``run(until)``: ``next_event_s`` is the earliest thing due anywhere, so the same
loop is an event-driven simulation with distribution travel and a fixed-step one with SUMO (or
with the executive's 0.1 s tick in the full fidelity). Ties at one instant are processed in a
fixed order (travel, passes, own timers by insertion), so a seed gives one schedule.
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from fleet.dispatch import (
    DispatchState,
    DumpView,
    Forecast,
    LoaderView,
    Policy,
    PolicySpec,
    TruckForecast,
    check_knobs,
    earliest_dump,
    get_spec,
)
from fleet.distributions import rng_for
from fleet.loading import (
    EPS_T,
    Loader,
    PassEvent,
    PayloadLimits,
    SpottedHook,
    bed_at,
    expected_passes,
    plan_pass_bank_m3,
)
from fleet.rates import DumpCapacity, LoaderCapacity, RateProblem
from fleet.schedule import (
    CycleRecord,
    CycleStatus,
    FleetEvent,
    PassRecord,
    Schedule,
    TruckFinal,
    TruckPhase,
)
from fleet.site_model import DumpSite, Excavator, Fault, FaultKind, Site, Truck
from fleet.travel import (
    PARK,
    Arrival,
    Place,
    PlaceKind,
    TravelIncident,
    TravelModel,
    stop_of,
)

DRIVING = (TruckPhase.TO_LOADER, TruckPhase.TO_STAND, TruckPhase.HAULING)


class RecordSink(Protocol):
    """Where a long run's records go as they are final, instead of into the schedule: a
    complete cycle once its truck is loaded again (its return can no longer change), each pass,
    each event."""

    def cycle(self, record: CycleRecord) -> None: ...

    def pass_(self, record: PassRecord) -> None: ...

    def event(self, event: FleetEvent) -> None: ...


@dataclass
class _Row:
    """A truck cycle being built (frozen into a ``CycleRecord`` at the end)."""

    cycle: int
    dispatch_s: float
    excavator: str | None = None
    dump: str | None = None
    queue_arrival_s: float | None = None
    spot_start_s: float | None = None
    load_start_s: float | None = None
    load_end_s: float | None = None
    passes: int = 0
    payload_t: float = 0.0
    bank_m3: float = 0.0
    haul_end_s: float | None = None
    dump_start_s: float | None = None
    dump_end_s: float | None = None
    return_end_s: float | None = None
    reassigned_from: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class _TruckRun:
    truck: Truck
    limits: PayloadLimits
    phase: TruckPhase = TruckPhase.PARKED
    place: Place = PARK  # where it is, or where it is driving to
    row: _Row | None = None
    broken: bool = False
    deferred: Fault | None = None  # a breakdown that waits until it next drives off
    leg_start_s: float = 0.0
    leg_estimate_s: float = 0.0


@dataclass
class _LoaderRun:
    exc: Excavator
    loader: Loader
    load_s: dict[str, float]  # expected stand time per truck type: exchange + loading
    available: bool = True
    finished: bool = False  # its material is all loaded: out for good
    remaining_bank_m3: float = math.inf
    queue: deque[str] = field(default_factory=deque)
    stand: str | None = None
    en_route: dict[str, float] = field(default_factory=dict)  # truck -> expected arrival


@dataclass
class _DumpRun:
    dump: DumpSite
    rng: Any
    dumping: dict[str, float] = field(default_factory=dict)  # truck -> dump end
    queue: deque[str] = field(default_factory=deque)
    en_route: dict[str, float] = field(default_factory=dict)


class Coordinator:
    """Dispatches, queues, loads and dumps the site's trucks; ``finish`` returns the schedule."""

    def __init__(
        self,
        site: Site,
        *,
        loaders: Mapping[str, Loader],
        travel: TravelModel,
        policy: str | Policy | None = None,
        policy_knobs: Mapping[str, Any] | None = None,
        on_spotted: SpottedHook | None = None,
        mode: str = "schedule",
        dispatch_cycle_s: float = 0.0,
        sink: RecordSink | None = None,
    ) -> None:
        self.site = site
        self.sink = sink  # given: records stream to it instead of piling up (long runs)
        self.travel = travel
        name = (
            policy
            if isinstance(policy, str)
            else (site.dispatch.policy if policy is None else getattr(policy, "__name__", "custom"))
        )
        self.policy_name = name
        self.spec = (
            get_spec(name)
            if policy is None or isinstance(policy, str)
            else PolicySpec(name, policy, "a policy passed in by the caller")
        )
        self.policy = self.spec.fn()
        self.knobs = check_knobs(self.spec, dict(policy_knobs or {}))
        self._rate_solver = self.spec.rate_solver()
        self._rng = rng_for(site.seed, "dispatch")
        self._payload_t: dict[tuple[str, str], float] = {}
        self.on_spotted = on_spotted
        self.mode = mode
        self.dispatch_cycle_s = dispatch_cycle_s
        self.trucks = {
            t.id: _TruckRun(
                t, PayloadLimits.for_truck(t.type, site.soil, site.dispatch.payload_band)
            )
            for t in site.trucks
        }
        missing = [e.id for e in site.loaders if e.id not in loaders]
        if missing:
            raise ValueError(f"no Loader for excavator(s) {missing}")
        self.loaders = {e.id: _LoaderRun(e, loaders[e.id], {}) for e in site.loaders}
        for lr in self.loaders.values():
            m = lr.exc.loading.material_bank_m3  # type: ignore[union-attr]
            lr.remaining_bank_m3 = math.inf if m is None else m
        self.dumps = {d.id: _DumpRun(d, rng_for(site.seed, "dump", d.id)) for d in site.dumps}
        self._heap: list[tuple[float, int, str, Any]] = []
        self._seq = 0
        self._done: list[tuple[_TruckRun, _Row]] = []  # dumped cycles, frozen at the end
        self._last_row: dict[str, _Row] = {}
        self._passes: list[PassRecord] = []
        self._events: list[FleetEvent] = []
        self._waiting: list[str] = []
        self.loaded_t = 0.0
        self.delivered_t = 0.0
        self.now_s = 0.0
        self._rates: dict[str, float] = {}
        self._dump_rates: dict[str, dict[str, float]] = {}
        self._sent: dict[str, int] = {}
        self._dump_sent: dict[str, dict[str, int]] = {}
        self._solved_at = 0.0

    # -- time --------------------------------------------------------------------------------
    def start(self, t_s: float = 0.0) -> None:
        self.now_s = t_s
        self.travel.start(t_s)
        for lr in self.loaders.values():
            for tt in self._types():
                lr.load_s[tt] = self._expected_load_time(lr, tt)
                self._payload_t[(tt, lr.exc.id)] = self._expected_payload(lr, tt)
        for t in self.site.trucks:
            self._push(t_s + t.depart_s, "leave_park", t.id)
        for i, fault in enumerate(self.site.faults):
            self._push(t_s + fault.at_s, "fault", i)
        self._solve_rates(t_s)
        if self._rate_solver is not None and self.spec.resolve_every_s:
            self._push(t_s + self.spec.resolve_every_s, "resolve", None)

    def next_event_s(self) -> float:
        own = self._heap[0][0] if self._heap else math.inf
        passes = min((lr.loader.next_event_s() for lr in self.loaders.values()), default=math.inf)
        return min(own, passes, self.travel.next_event_s())

    def run(
        self,
        until_s: float,
        *,
        tick_s: float | None = None,
        on_tick: Callable[[float], None] | None = None,
    ) -> None:
        """Advance to ``until_s``: event to event, or in fixed ticks (the executive's) when
        ``tick_s`` is given, calling ``on_tick(t)`` after each."""
        if tick_s is None:
            self._events_until(until_s)
            return
        t0, k = self.now_s, 0
        while t0 + (k + 1) * tick_s <= until_s + 1e-9:
            k += 1
            tick = round(t0 + k * tick_s, 9)  # no drift from summing ticks
            self._events_until(tick)
            if on_tick is not None:
                on_tick(tick)

    def _events_until(self, until_s: float) -> None:
        # event to event, so things due between two ticks still happen in time order
        while (t := self.next_event_s()) <= until_s:
            self.step(max(t, self.now_s))
        self.step(until_s)

    def step(self, t_s: float) -> None:
        """Process everything due at or before ``t_s``."""
        self.now_s = max(self.now_s, t_s)
        for _ in range(100_000):
            if not self._step_once(t_s):
                return
        raise RuntimeError("the coordinator did not settle (an event loop at one instant)")

    def _step_once(self, t_s: float) -> bool:
        progressed = False
        for ev in self.travel.advance(t_s):
            progressed = True
            if isinstance(ev, Arrival):
                self._arrived(ev.truck_id, ev.place, ev.t_s)
            else:
                self._incident(ev)
        for lid in sorted(self.loaders):
            for p in self.loaders[lid].loader.advance(t_s):
                progressed = True
                self._pass(p)
        while self._heap and self._heap[0][0] <= t_s:
            t, _, kind, arg = heapq.heappop(self._heap)
            progressed = True
            getattr(self, f"_on_{kind}")(arg, t)
        return progressed

    def _push(self, t_s: float, kind: str, arg: Any) -> None:
        self._seq += 1
        heapq.heappush(self._heap, (t_s, self._seq, kind, arg))

    def _event(self, t_s: float, kind: str, subject: str, detail: str = "") -> None:
        ev = FleetEvent(t_s, kind, subject, detail)
        if self.sink is not None:
            self.sink.event(ev)
        else:
            self._events.append(ev)

    # -- dispatch ----------------------------------------------------------------------------
    def _on_leave_park(self, truck_id: str, t_s: float) -> None:
        run = self.trucks[truck_id]
        run.row = _Row(1, t_s)
        self._dispatch(run, t_s)

    def _dispatch(self, run: _TruckRun, t_s: float, *, reassign_from: str | None = None) -> None:
        state = self._state(run, t_s)
        choice = self.policy(state, **self.knobs)
        if choice is None and run.phase is TruckPhase.TO_LOADER:
            self._event(t_s, "no_loader", run.truck.id, f"drives on to {run.place} and waits")
            return  # it arrives at the broken excavator's staging point and asks again
        if choice is None:
            run.phase = TruckPhase.WAITING
            if run.truck.id not in self._waiting:
                self._waiting.append(run.truck.id)
            self._event(t_s, "no_loader", run.truck.id, f"waits at {run.place}")
            return
        if choice not in self.loaders or not self.loaders[choice].available:
            raise ValueError(f"policy {self.policy_name} chose '{choice}', which cannot load")
        lr = self.loaders[choice]
        assert run.row is not None
        run.row.excavator = choice
        if reassign_from is not None:
            run.row.reassigned_from.append(reassign_from)
            self._event(t_s, "reassign", run.truck.id, f"{reassign_from} -> {choice}")
        else:
            self._event(t_s, "dispatch", run.truck.id, f"{run.place} -> {choice}")
        self._sent[choice] = self._sent.get(choice, 0) + 1
        dest = Place(PlaceKind.STAGING, choice)
        eta = self.travel.estimate_s(run.truck.id, run.place, dest, loaded=False)
        lr.en_route[run.truck.id] = t_s + eta
        self._drive(run, dest, TruckPhase.TO_LOADER, t_s, loaded=False)

    def _drive(
        self, run: _TruckRun, dest: Place, phase: TruckPhase, t_s: float, *, loaded: bool
    ) -> None:
        run.leg_estimate_s = self.travel.estimate_s(run.truck.id, run.place, dest, loaded=loaded)
        run.leg_start_s = t_s
        self.travel.depart(run.truck.id, dest, loaded=loaded, t_s=t_s)
        run.phase, run.place = phase, dest
        if run.deferred is not None:
            fault, run.deferred = run.deferred, None
            self._break_truck(run, fault, t_s)

    def _state(self, run: _TruckRun, t_s: float) -> DispatchState:
        views = []
        for lid in sorted(self.loaders):
            lr = self.loaders[lid]
            eta = self.travel.estimate_s(
                run.truck.id, run.place, Place(PlaceKind.STAGING, lid), loaded=False
            )
            views.append(
                LoaderView(
                    lid,
                    lr.available,
                    len(lr.queue),
                    lr.stand is not None,
                    len(lr.en_route),
                    self._free_at(lr, t_s),
                    lr.load_s[run.truck.type.name],
                    eta,
                )
            )
        return DispatchState(
            t_s,
            run.truck.id,
            run.truck.home,
            str(run.place),
            tuple(views),
            dict(self._rates),
            dict(self._sent),
            self._solved_at,
            run.truck.type.name,
            self._rng,
            self._forecast(run, t_s) if self.spec.forecast else None,
        )

    def _free_at(self, lr: _LoaderRun, t_s: float) -> float:
        finishes = self._finishes(lr, t_s)
        return finishes[-1][1] if finishes else t_s

    def _finishes(self, lr: _LoaderRun, t_s: float) -> list[tuple[str, float]]:
        """The loading queue played forward (FIFO, expected stand times of each truck's type):
        the truck on the stand, those queued, then those on the way in arrival order."""
        out: list[tuple[str, float]] = []
        free = t_s
        if lr.stand is not None:
            run = self.trucks[lr.stand]
            row = run.row
            start = row.spot_start_s if row and row.spot_start_s is not None else t_s
            free = max(t_s, start + lr.load_s[run.truck.type.name])
            out.append((lr.stand, free))
        for tid in lr.queue:
            free += lr.load_s[self.trucks[tid].truck.type.name]
            out.append((tid, free))
        for tid, eta in sorted(lr.en_route.items(), key=lambda kv: (kv[1], kv[0])):
            free = max(free, eta) + lr.load_s[self.trucks[tid].truck.type.name]
            out.append((tid, free))
        return out

    # -- the look-ahead's forecast -------------------------------------------------------------
    def _types(self) -> list[str]:
        return sorted({t.type.name for t in self.site.trucks})

    def _type_truck(self, type_name: str) -> str:
        return next(t.id for t in self.site.trucks if t.type.name == type_name)

    def _forecast(self, asking: _TruckRun, t_s: float) -> Forecast:
        load_s, haul, back = {}, {}, {}
        for tt in self._types():
            tid = self._type_truck(tt)
            for lid, lr in sorted(self.loaders.items()):
                assert lr.exc.loading is not None
                load_s[(tt, lid)] = lr.load_s[tt]
                stand = Place(PlaceKind.STAND, lid)
                for d in lr.exc.loading.dumps:
                    dest = Place(PlaceKind.DUMP, d)
                    haul[(tt, lid, d)] = self.travel.estimate_s(tid, stand, dest, loaded=True)
                for d in self.dumps:
                    back[(tt, d, lid)] = self.travel.estimate_s(
                        tid, Place(PlaceKind.DUMP, d), Place(PlaceKind.STAGING, lid), loaded=False
                    )
        steps: list[TruckForecast] = []
        for lid, lr in sorted(self.loaders.items()):
            for tid, finish in self._finishes(lr, t_s):
                if tid != asking.truck.id and not self.trucks[tid].broken:
                    tt = self.trucks[tid].truck.type.name
                    steps.append(TruckForecast(tid, tt, finish, lid, True))
        slots = {}
        for d, dr in sorted(self.dumps.items()):
            ends, slots[d] = self._dump_ends(dr, t_s)
            for tid, end in ends:
                if not self.trucks[tid].broken:
                    steps.append(
                        TruckForecast(tid, self.trucks[tid].truck.type.name, end, d, False)
                    )
        steps.sort(key=lambda a: (a.t_s, a.truck_id))
        return Forecast(
            tuple(steps),
            load_s,
            dict(self._payload_t),
            haul,
            back,
            {d: dr.dump.duration.mean for d, dr in self.dumps.items()},
            slots,
            {lid: lr.exc.loading.dumps for lid, lr in self.loaders.items()},  # type: ignore[union-attr]
        )

    def _dump_ends(
        self, dr: _DumpRun, t_s: float
    ) -> tuple[list[tuple[str, float]], tuple[float, ...]]:
        """A dump played forward (FIFO, mean durations): when each truck bound there finishes
        dumping, and when its slots free after them."""
        mean = dr.dump.duration.mean
        ends = sorted((end, tid) for tid, end in dr.dumping.items())
        slots = sorted([max(e, t_s) for e, _ in ends] + [t_s] * (dr.dump.capacity - len(ends)))
        out = [(tid, e) for e, tid in ends]
        ahead = [(t_s, tid) for tid in dr.queue]
        ahead += sorted((max(eta, t_s), tid) for tid, eta in dr.en_route.items())
        for eta, tid in ahead:
            start = max(slots[0], eta)
            slots[0] = start + mean
            out.append((tid, slots[0]))
            slots.sort()
        return out, tuple(slots)

    # -- arrivals ----------------------------------------------------------------------------
    def _arrived(self, truck_id: str, place: Place, t_s: float) -> None:
        run = self.trucks[truck_id]
        if place != run.place or run.phase not in DRIVING:
            self._event(t_s, "stale_arrival", truck_id, f"at {place}, expected {run.place}")
            return
        self.travel_learn(run, t_s)
        if place.kind is PlaceKind.STAGING:
            self._at_staging(run, self.loaders[place.id], t_s)
        elif place.kind is PlaceKind.STAND:
            run.phase = TruckPhase.SPOTTING
            self._push(
                t_s + self.loaders[place.id].exc.loading.spot_time_s,  # type: ignore[union-attr]
                "spotted",
                truck_id,
            )
        elif place.kind is PlaceKind.DUMP:
            self._at_dump(run, self.dumps[place.id], t_s)

    def travel_learn(self, run: _TruckRun, t_s: float) -> None:
        learn = getattr(self.travel, "learn", None)
        if learn is not None:
            learn(run.phase is TruckPhase.HAULING, run.leg_estimate_s, t_s - run.leg_start_s)

    def _at_staging(self, run: _TruckRun, lr: _LoaderRun, t_s: float) -> None:
        lr.en_route.pop(run.truck.id, None)
        assert run.row is not None
        run.row.queue_arrival_s = t_s
        last = self._last_row.get(run.truck.id)
        if last is not None:  # the return ends here, unless a reassignment moves it on
            last.return_end_s = t_s
        if not lr.available:  # broke down while this truck was on its way
            self._reassign(run, lr.exc.id, t_s)
            return
        run.phase = TruckPhase.QUEUED
        lr.queue.append(run.truck.id)
        self._try_stand(lr, t_s)

    def _try_stand(self, lr: _LoaderRun, t_s: float) -> None:
        if not lr.available or lr.stand is not None or not lr.queue:
            return
        run = self.trucks[lr.queue.popleft()]
        lr.stand = run.truck.id
        assert run.row is not None
        run.row.spot_start_s = t_s
        self._drive(run, Place(PlaceKind.STAND, lr.exc.id), TruckPhase.TO_STAND, t_s, loaded=False)

    def _on_spotted(self, truck_id: str, t_s: float) -> None:
        run = self.trucks[truck_id]
        if run.phase is not TruckPhase.SPOTTING:
            return  # moved off (excavator breakdown) while manoeuvring
        lr = self.loaders[run.place.id]
        assert run.row is not None and lr.exc.loading is not None
        run.phase = TruckPhase.LOADING
        run.row.load_start_s = t_s
        bed = bed_at(truck_id, run.truck.type, lr.exc.loading.stand, run.row.payload_t)
        lr.loader.truck_spotted(bed, run.limits, t_s)
        if self.on_spotted is not None:
            self.on_spotted(lr.exc.id, bed)

    # -- loading -----------------------------------------------------------------------------
    def _pass(self, p: PassEvent) -> None:
        lr = self.loaders[p.excavator_id]
        run = self.trucks.get(p.truck_id)
        if run is None or lr.stand != p.truck_id or run.phase is not TruckPhase.LOADING:
            self._event(
                p.t_s,
                "stray_pass",
                p.excavator_id,
                f"{p.bank_m3:.2f} bank m3 for {p.truck_id}, not under the bucket",
            )
            return
        assert run.row is not None and lr.exc.loading is not None
        tonnes = self.site.soil.tonnes(p.bank_m3)
        row = run.row
        last = self._last_row.pop(p.truck_id, None)  # loaded: nothing can move its return now
        if last is not None and self.sink is not None:
            self.sink.cycle(self._freeze(run, last, CycleStatus.COMPLETE))
        row.passes += 1
        row.payload_t += tonnes
        row.bank_m3 += p.bank_m3
        self.loaded_t += tonnes
        (self.sink.pass_ if self.sink is not None else self._passes.append)(
            PassRecord(
                lr.exc.id,
                p.truck_id,
                row.cycle,
                row.passes,
                p.t_s,
                p.cycle_s,
                p.bank_m3,
                tonnes,
                row.payload_t,
            )
        )
        lr.remaining_bank_m3 -= p.bank_m3
        if lr.remaining_bank_m3 <= 1e-6:
            self._take_out(lr, p.t_s, "excavator_done", None, "its material is all loaded")
            return
        if run.limits.in_band(row.payload_t) or row.payload_t >= run.limits.cap_t - EPS_T:
            self._release(run, lr, p.t_s)
            return
        bed = bed_at(p.truck_id, run.truck.type, lr.exc.loading.stand, row.payload_t)
        lr.loader.bed_changed(bed, p.t_s)
        if self.on_spotted is not None:
            self.on_spotted(lr.exc.id, bed)

    def _release(self, run: _TruckRun, lr: _LoaderRun, t_s: float, note: str = "") -> None:
        lr.loader.truck_released(run.truck.id, t_s)
        if self.on_spotted is not None and run.phase is TruckPhase.LOADING:
            self.on_spotted(lr.exc.id, None)
        lr.stand = None
        assert run.row is not None and lr.exc.loading is not None
        row = run.row
        row.load_end_s = t_s
        if note:
            row.notes.append(note)
        dump = self._choose_dump(run, lr, t_s)
        row.dump = dump
        dr = self.dumps[dump]
        dest = Place(PlaceKind.DUMP, dump)
        dr.en_route[run.truck.id] = t_s + self.travel.estimate_s(
            run.truck.id, run.place, dest, loaded=True
        )
        self._dump_sent.setdefault(lr.exc.id, {})
        self._dump_sent[lr.exc.id][dump] = self._dump_sent[lr.exc.id].get(dump, 0) + 1
        self._drive(run, dest, TruckPhase.HAULING, t_s, loaded=True)
        self._try_stand(lr, t_s)

    def release_truck(self, excavator_id: str, t_s: float, note: str) -> bool:
        """Send the truck under ``excavator_id``'s bucket off with what it has (the full
        fidelity: the next bucket would take it past its maximum payload). ``note`` goes on the
        cycle (say "partial" when it is below the band). False if no truck is loading there."""
        lr = self.loaders[excavator_id]
        run = self.trucks.get(lr.stand) if lr.stand is not None else None
        if run is None or run.phase is not TruckPhase.LOADING or run.row is None:
            return False
        if run.row.payload_t <= 0.0:
            return False
        self.now_s = max(self.now_s, t_s)
        self._release(run, lr, t_s, note=note)
        return True

    def stop_loader(self, excavator_id: str, t_s: float, detail: str) -> None:
        """``excavator_id`` stops loading for good (the full fidelity: its tree finished or
        failed): like running out of material, the truck under the bucket leaves with what it
        has and every truck queued or on its way is reassigned."""
        lr = self.loaders[excavator_id]
        if lr.finished:
            return
        self.now_s = max(self.now_s, t_s)
        lr.finished = True
        why = "stopped" if lr.available else None
        self._take_out(lr, t_s, "excavator_done", why, detail)

    def _choose_dump(self, run: _TruckRun, lr: _LoaderRun, t_s: float) -> str:
        assert lr.exc.loading is not None
        views = []
        for d in lr.exc.loading.dumps:
            dest = Place(PlaceKind.DUMP, d)
            eta = self.travel.estimate_s(run.truck.id, run.place, dest, loaded=True)
            views.append(
                DumpView(
                    d, self._dump_free_at(self.dumps[d], t_s), eta, self.dumps[d].dump.duration.mean
                )
            )
        return earliest_dump(
            t_s,
            views,
            rates_per_h=self._dump_rates.get(lr.exc.id),
            sent_since_solve=self._dump_sent.get(lr.exc.id),
            solved_at_s=self._solved_at,
        )

    def _dump_free_at(self, dr: _DumpRun, t_s: float) -> float:
        slots = sorted(dr.dumping.values()) + [t_s] * (dr.dump.capacity - len(dr.dumping))
        slots = sorted(max(s, t_s) for s in slots)
        ahead = [t_s] * len(dr.queue) + sorted(dr.en_route.values())
        for eta in ahead:
            start = max(slots[0], eta)
            slots[0] = start + dr.dump.duration.mean
            slots.sort()
        return slots[0]

    # -- dumping -----------------------------------------------------------------------------
    def _at_dump(self, run: _TruckRun, dr: _DumpRun, t_s: float) -> None:
        dr.en_route.pop(run.truck.id, None)
        assert run.row is not None
        run.row.haul_end_s = t_s
        run.phase = TruckPhase.DUMP_QUEUE
        dr.queue.append(run.truck.id)
        self._try_dump(dr, t_s)

    def _try_dump(self, dr: _DumpRun, t_s: float) -> None:
        while dr.queue and len(dr.dumping) < dr.dump.capacity:
            run = self.trucks[dr.queue.popleft()]
            end = t_s + dr.dump.duration.sample(dr.rng)
            dr.dumping[run.truck.id] = end
            run.phase = TruckPhase.DUMPING
            assert run.row is not None
            run.row.dump_start_s = t_s
            self._push(end, "dumped", run.truck.id)

    def _on_dumped(self, truck_id: str, t_s: float) -> None:
        run = self.trucks[truck_id]
        dr = self.dumps[run.place.id]
        dr.dumping.pop(truck_id, None)
        row = run.row
        assert row is not None
        row.dump_end_s = t_s
        self.delivered_t += row.payload_t
        if self.sink is None:
            self._done.append((run, row))
        self._last_row[truck_id] = row
        run.row = _Row(row.cycle + 1, t_s)
        self._dispatch(run, t_s)
        self._try_dump(dr, t_s)

    # -- faults ------------------------------------------------------------------------------
    def _on_fault(self, index: int, t_s: float) -> None:
        fault = self.site.faults[index]
        if fault.kind is FaultKind.EXCAVATOR_BREAKDOWN:
            self._break_excavator(self.loaders[fault.target], fault, t_s)
        elif fault.kind is FaultKind.TRUCK_BREAKDOWN:
            run = self.trucks[fault.target]
            if run.phase in DRIVING:
                self._break_truck(run, fault, t_s)
            else:
                run.deferred = fault
                self._event(
                    t_s,
                    "truck_breakdown",
                    run.truck.id,
                    f"while {run.phase.value}: stops when it next drives off",
                )
        else:
            self.travel.block_road(fault.target, t_s, fault.duration_s)
            self._event(t_s, "road_block", fault.target, _for(fault.duration_s))
            if fault.duration_s is not None:
                self._push(t_s + fault.duration_s, "road_open", fault.target)

    def _on_road_open(self, edge: str, t_s: float) -> None:
        self._event(t_s, "road_open", edge)

    def _break_truck(self, run: _TruckRun, fault: Fault, t_s: float) -> None:
        run.broken = True
        self.travel.halt(run.truck.id, t_s, fault.duration_s)
        self._event(
            t_s,
            "truck_breakdown",
            run.truck.id,
            f"stops on the road at {t_s:.0f} s, {_for(fault.duration_s)}",
        )
        if fault.duration_s is not None:
            self._push(t_s + fault.duration_s, "truck_repaired", run.truck.id)
        self._solve_rates(t_s)

    def _on_truck_repaired(self, truck_id: str, t_s: float) -> None:
        self.trucks[truck_id].broken = False
        self._event(t_s, "truck_repair", truck_id)
        self._solve_rates(t_s)

    def _break_excavator(self, lr: _LoaderRun, fault: Fault, t_s: float) -> None:
        if lr.finished:
            self._event(t_s, "excavator_breakdown", lr.exc.id, "after finishing its material")
            return
        lr.loader.breakdown(t_s)
        if fault.duration_s is not None:
            self._push(t_s + fault.duration_s, "excavator_repaired", lr.exc.id)
        self._take_out(lr, t_s, "excavator_breakdown", "broke down", _for(fault.duration_s))

    def _take_out(
        self, lr: _LoaderRun, t_s: float, kind: str, why: str | None, detail: str
    ) -> None:
        """The excavator stops loading (breakdown, or nothing left to load): the truck under
        the bucket leaves with what it has, every truck queued or on its way is reassigned."""
        lr.available = False
        lr.finished = lr.finished or kind == "excavator_done"
        self._event(t_s, kind, lr.exc.id, detail)
        self._solve_rates(t_s)
        if lr.stand is not None:
            run = self.trucks[lr.stand]
            assert run.row is not None
            full = run.limits.in_band(run.row.payload_t)
            if run.phase is TruckPhase.LOADING and run.row.payload_t > 0.0:
                self._release(
                    run,
                    lr,
                    t_s,
                    note=""
                    if full
                    else f"partial load: {lr.exc.id} {why or 'finished its material'}",
                )
            else:
                lr.loader.truck_released(run.truck.id, t_s)
                if self.on_spotted is not None and run.phase is TruckPhase.LOADING:
                    self.on_spotted(lr.exc.id, None)
                lr.stand = None
                run.row.spot_start_s = run.row.load_start_s = None
                self._reassign(run, lr.exc.id, t_s)
        while lr.queue:
            self._reassign(self.trucks[lr.queue.popleft()], lr.exc.id, t_s)
        for truck_id in sorted(lr.en_route):
            lr.en_route.pop(truck_id)
            self._reassign(self.trucks[truck_id], lr.exc.id, t_s)

    def _reassign(self, run: _TruckRun, from_id: str, t_s: float) -> None:
        assert run.row is not None
        run.row.queue_arrival_s = None
        self._dispatch(run, t_s, reassign_from=from_id)

    def _on_excavator_repaired(self, exc_id: str, t_s: float) -> None:
        lr = self.loaders[exc_id]
        if lr.finished:
            return
        lr.available = True
        lr.loader.repaired(t_s)
        self._event(t_s, "excavator_repair", exc_id)
        self._solve_rates(t_s)
        waiting, self._waiting = self._waiting, []
        for truck_id in waiting:
            self._dispatch(self.trucks[truck_id], t_s)

    def _incident(self, ev: TravelIncident) -> None:
        self._event(ev.t_s, ev.kind, ev.truck_id or "", ev.detail)

    # -- the LP ------------------------------------------------------------------------------
    def _full_pass_bank_m3(self, lr: _LoaderRun) -> float:
        lo = lr.exc.loading
        assert lo is not None
        return lr.exc.bucket_heaped_m3 * lo.bucket_fill.mean / (1.0 + self.site.soil.swell)

    def _expected_payload(self, lr: _LoaderRun, type_name: str) -> float:
        limits = self.trucks[self._type_truck(type_name)].limits
        full, payload = self._full_pass_bank_m3(lr), 0.0
        for _ in range(expected_passes(limits, full, self.site.soil)):
            bank = plan_pass_bank_m3(payload, limits, full, self.site.soil)
            payload += self.site.soil.tonnes(bank)
        return payload

    def _expected_load_time(self, lr: _LoaderRun, type_name: str) -> float:
        lo = lr.exc.loading
        assert lo is not None
        truck = self.site.truck(self._type_truck(type_name))
        run = self.trucks[truck.id]
        passes = expected_passes(run.limits, self._full_pass_bank_m3(lr), self.site.soil)
        drive = self.travel.estimate_s(
            truck.id,
            Place(PlaceKind.STAGING, lr.exc.id),
            Place(PlaceKind.STAND, lr.exc.id),
            loaded=False,
        )
        return drive + lo.spot_time_s + lo.first_pass_delay_s + passes * lo.pass_cycle.mean

    def _on_resolve(self, _arg: Any, t_s: float) -> None:
        self._solve_rates(t_s)
        assert self.spec.resolve_every_s
        self._push(t_s + self.spec.resolve_every_s, "resolve", None)

    def _fleet_load_time(self, lr: _LoaderRun) -> float:
        """Stand time of the fleet's average truck (the rates model one truck type)."""
        return sum(lr.load_s[t.type.name] for t in self.site.trucks) / len(self.site.trucks)

    def _solve_rates(self, t_s: float) -> None:
        if self._rate_solver is None:
            return
        truck = self.site.trucks[0].id
        caps = [
            LoaderCapacity(i, self._fleet_load_time(lr), lr.exc.loading.dumps, lr.available)  # type: ignore[union-attr]
            for i, lr in sorted(self.loaders.items())
        ]
        dumps = [DumpCapacity(d.id, d.duration.mean, d.capacity) for d in self.site.dumps]
        haul = {
            (c.id, j): self.travel.estimate_s(
                truck, Place(PlaceKind.STAND, c.id), Place(PlaceKind.DUMP, j), loaded=True
            )
            for c in caps
            for j in c.dumps
        }
        back = {
            (d.id, c.id): self.travel.estimate_s(
                truck, Place(PlaceKind.DUMP, d.id), Place(PlaceKind.STAGING, c.id), loaded=False
            )
            for d in dumps
            for c in caps
        }
        working = sum(1 for r in self.trucks.values() if not r.broken)
        problem = RateProblem(tuple(caps), tuple(dumps), haul, back, working)
        rates = self._rate_solver(problem, **self.spec.rate_knobs)
        self._rates = dict(rates.loader_per_h)
        self._dump_rates = {k: dict(v) for k, v in rates.dump_per_h.items()}
        self._sent = {}
        self._dump_sent = {}
        self._solved_at = t_s
        self._event(t_s, "lp_rates", "dispatch", rates.detail)

    def truck_poses(self, t_s: float | None = None) -> dict[str, Any]:
        """Each truck's pose (``Pose2D``, map frame) and phase, for telemetry (MAVLink): from
        the travel model while driving, else the stop it stands at."""
        t = self.now_s if t_s is None else t_s
        pose_of = getattr(self.travel, "pose", None)
        out = {}
        for tid, run in sorted(self.trucks.items()):
            pose = pose_of(tid, t) if pose_of is not None else None
            if pose is None:
                pose = stop_of(self.site, run.place).pose
            out[tid] = (pose, run.phase)
        return out

    # -- the end -----------------------------------------------------------------------------
    def finish(self, t_s: float | None = None) -> Schedule:
        """The schedule so far: complete cycles, then every truck's open cycle, and finals."""
        end = self.now_s if t_s is None else t_s
        rows = [self._freeze(run, row, CycleStatus.COMPLETE) for run, row in self._done]
        if self.sink is not None:  # the cycles not streamed yet: dumped, not loaded since
            rows = [
                self._freeze(self.trucks[tid], row, CycleStatus.COMPLETE)
                for tid, row in sorted(self._last_row.items())
            ]
        finals = []
        for tid in sorted(self.trucks):
            run = self.trucks[tid]
            if run.row is not None:
                rows.append(self._freeze(run, run.row, self._open_status(run)))
            payload = run.row.payload_t if run.row else 0.0
            finals.append(TruckFinal(tid, run.phase, str(run.place), payload, run.broken))
        rows.sort(key=lambda r: (r.dispatch_s, r.truck, r.cycle))
        events = sorted(self._events, key=lambda e: e.t_s)  # stable: same-time order is kept
        return Schedule(
            self.site.name,
            self.mode,
            self.policy_name,
            self.site.seed,
            end,
            tuple(t.id for t in self.site.trucks),
            tuple(self.loaders),
            tuple(rows),
            tuple(self._passes),
            tuple(events),
            tuple(finals),
            self.dispatch_cycle_s,
            self.loaded_t,
            self.delivered_t,
        )

    @staticmethod
    def _open_status(run: _TruckRun) -> CycleStatus:
        return CycleStatus.IN_TRANSIT if run.row and run.row.payload_t > 0.0 else CycleStatus.EMPTY

    def _freeze(self, run: _TruckRun, row: _Row, status: CycleStatus) -> CycleRecord:
        haul_start = row.load_end_s
        return CycleRecord(
            run.truck.id,
            row.cycle,
            run.truck.type.name,
            row.excavator,
            row.dump,
            status,
            row.dispatch_s,
            row.queue_arrival_s,
            row.spot_start_s,
            row.load_start_s,
            row.load_end_s,
            row.passes,
            row.payload_t,
            row.bank_m3,
            haul_start,
            row.haul_end_s,
            row.dump_start_s,
            row.dump_end_s,
            row.dump_end_s,
            row.return_end_s,
            ";".join(row.reassigned_from),
            "; ".join(row.notes),
        )


def _for(duration_s: float | None) -> str:
    return "for the rest of the shift" if duration_s is None else f"for {duration_s:.0f} s"
