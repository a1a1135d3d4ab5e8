"""Dispatch policies: which excavator an empty truck leaving a dump goes to.

Each policy is a free function ``policy(state, *, knobs...) -> excavator id | None`` over a frozen
``DispatchState`` snapshot the coordinator builds (networkx style: strategies are callables,
knobs keyword-only). ``None`` means no excavator can take the truck now; the coordinator parks
it and asks again when one can.

Policies are registered as ``PolicySpec`` entries (Gymnasium style: ``"module:function"``
strings keep heavy modules lazy). A spec declares what the coordinator must give it: target
rates from a ``rates`` solver (``fleet.rates``: the flow LP or the queue-aware allocation),
re-solved on breakdowns and repairs and every ``resolve_every_s``; a ``forecast`` of the other
trucks' next requests (the look-ahead). ``check_knobs`` is the one argument check every policy
gets. Third-party packages add policies through the entry-point group
``digsite.dispatch_policies`` (``base.registry``: each entry point is a function that registers
its ``PolicySpec``s with the registry it is given).
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from base.errors import InputError
from base.registry import Registry
from fleet.rates import flow_rates, queue_rates

ENTRY_POINT_GROUP = "digsite.dispatch_policies"


@dataclass(frozen=True)
class LoaderView:
    """One excavator as a dispatcher sees it when a truck asks."""

    id: str
    available: bool
    queued: int  # trucks waiting at its staging point
    at_stand: bool  # a truck moving onto, spotting at or loading at its stand
    en_route: int  # trucks already sent, still driving to its staging point
    free_at_s: float  # when it would finish every truck already sent (FIFO estimate)
    load_time_s: float  # expected stand time per truck: exchange + loading
    eta_s: float  # the asking truck's driving time to its staging point

    @property
    def trucks(self) -> int:
        return self.queued + int(self.at_stand) + self.en_route


@dataclass(frozen=True)
class DispatchState:
    t_s: float
    truck_id: str
    home: str | None  # the truck's fixed-assignment excavator
    origin: str  # where it asks from ("dump:D1", "park")
    loaders: tuple[LoaderView, ...]  # sorted by id, so ties break the same way
    rates_per_h: Mapping[str, float] = field(default_factory=dict)  # LP targets
    sent_since_solve: Mapping[str, int] = field(default_factory=dict)
    solved_at_s: float = 0.0
    truck_type: str = ""
    rng: np.random.Generator | None = field(default=None, compare=False)
    forecast: Forecast | None = None  # for policies whose spec asks for one

    def available(self) -> tuple[LoaderView, ...]:
        return tuple(v for v in self.loaders if v.available)

    def arrival_s(self, v: LoaderView) -> float:
        return self.t_s + v.eta_s

    def wait_s(self, v: LoaderView) -> float:
        """Expected wait at the staging point: the loader is still busy with earlier trucks."""
        return max(v.free_at_s - self.arrival_s(v), 0.0)

    def hang_s(self, v: LoaderView) -> float:
        """Expected loader idle (hang) time until this truck arrives."""
        return max(self.arrival_s(v) - v.free_at_s, 0.0)


Policy = Callable[..., "str | None"]


def _pick(
    views: Sequence[LoaderView], key: Callable[[LoaderView], tuple[float, ...]]
) -> str | None:
    return min(views, key=lambda v: (*key(v), v.id)).id if views else None


def shortest_queue(state: DispatchState, *, count_en_route: bool = True) -> str | None:
    """The excavator with the fewest trucks sent to it (then the nearest)."""
    return _pick(
        state.available(),
        lambda v: (v.trucks if count_en_route else v.queued + int(v.at_stand), v.eta_s),
    )


def least_truck_wait(state: DispatchState, *, include_travel: bool = False) -> str | None:
    """The excavator where the truck is expected to wait least (then the earliest load start).

    ``include_travel``: minimise driving + waiting instead (earliest start of loading)."""
    if include_travel:
        return _pick(state.available(), lambda v: (v.eta_s + state.wait_s(v),))
    return _pick(state.available(), lambda v: (state.wait_s(v), v.eta_s + state.wait_s(v)))


def least_hang(state: DispatchState) -> str | None:
    """The excavator expected to stand idle longest before the truck arrives (minimises
    excavator hang time); with none idle, the one where the truck waits least."""
    return _pick(state.available(), lambda v: (-state.hang_s(v), state.wait_s(v), v.eta_s))


def fixed(state: DispatchState, *, fallback: Policy = shortest_queue) -> str | None:
    """Always the truck's home excavator; while it is down, ``fallback`` chooses."""
    home = next((v for v in state.loaders if v.id == state.home), None)
    if home is not None and home.available:
        return home.id
    return fallback(state)


def lp_guided(state: DispatchState, *, fallback: Policy = least_truck_wait) -> str | None:
    """The excavator furthest behind its LP target rate by the time the truck would arrive.

    Deficit = target rate x (arrival - time of the last solve) - trucks sent since then; ties go
    to the nearer excavator. Without positive rates (not solved, or nothing can be hauled),
    ``fallback`` chooses."""
    views = [v for v in state.available() if state.rates_per_h.get(v.id, 0.0) > 1e-9]
    if not views:
        return fallback(state)

    def deficit(v: LoaderView) -> float:
        due = state.rates_per_h[v.id] / 3600.0 * (state.arrival_s(v) - state.solved_at_s)
        return due - state.sent_since_solve.get(v.id, 0)

    return _pick(views, lambda v: (-round(deficit(v), 9), v.eta_s))


def random_loader(state: DispatchState) -> str | None:
    """Any available excavator, uniformly (openmines' ``RandomDispatcher``): the floor a
    policy must beat."""
    views = state.available()
    if not views:
        return None
    rng = state.rng if state.rng is not None else np.random.default_rng(0)
    return views[int(rng.integers(len(views)))].id


def nearest(state: DispatchState) -> str | None:
    """The excavator the truck reaches first, queues ignored (openmines' ``NearestDispatcher``)."""
    return _pick(state.available(), lambda v: (v.eta_s,))


def shortest_trip(state: DispatchState) -> str | None:
    """The earliest start of loading: driving plus expected wait (openmines'
    ``ShortestTripDispatcher``; ``least_truck_wait(include_travel=True)``)."""
    return least_truck_wait(state, include_travel=True)


def sptf(state: DispatchState) -> str | None:
    """Shortest processing time first (openmines' ``SPTFDispatcher``): the least work already
    committed at the excavator (its backlog) plus this truck's own stand time there; the drive
    is ignored but breaks ties."""
    return _pick(
        state.available(),
        lambda v: (max(v.free_at_s - state.t_s, 0.0) + v.load_time_s, v.eta_s),
    )


def lp_queue(state: DispatchState, *, bias: float = 0.3) -> str | None:
    """Earliest finish of loading (drive + wait + stand time), discounted by ``bias`` at the
    excavator furthest behind its queue-aware target rate (``fleet.rates.queue_rates``),
    openmines' ``LPDispatcher`` scoring; without rates, plain earliest finish."""
    views = state.available()
    if not views:
        return None
    due = [v for v in views if state.rates_per_h.get(v.id, 0.0) > 1e-9]
    favoured = None
    if due:

        def deficit(v: LoaderView) -> float:
            rate = state.rates_per_h[v.id] / 3600.0
            return rate * (state.arrival_s(v) - state.solved_at_s) - state.sent_since_solve.get(
                v.id, 0
            )

        favoured = _pick(due, lambda v: (-round(deficit(v), 9), v.eta_s))

    def score(v: LoaderView) -> float:
        finish = v.eta_s + state.wait_s(v) + v.load_time_s
        return finish * (1.0 - bias) if v.id == favoured else finish

    return _pick(views, lambda v: (round(score(v), 9), v.eta_s))


# -- the registry --------------------------------------------------------------------------------


@dataclass(frozen=True)
class TruckForecast:
    """The next thing another truck will do: finish loading at an excavator (``loaded``,
    ``where`` is the excavator) or finish dumping and ask for an excavator (``where`` is the
    dump)."""

    truck_id: str
    truck_type: str
    t_s: float
    where: str
    loaded: bool


@dataclass(frozen=True)
class Forecast:
    """What a look-ahead needs beyond the loaders' views: every other working truck's next
    step, per (truck type, excavator) the expected stand time and payload, the loaded hauls
    per (type, excavator, dump), the empty drives per (type, dump, excavator), each dump's mean
    duration and the times its slots free after the trucks already bound there, and the dumps
    each excavator's trucks may use."""

    trucks: tuple[TruckForecast, ...]
    load_s: Mapping[tuple[str, str], float]
    payload_t: Mapping[tuple[str, str], float]
    haul_s: Mapping[tuple[str, str, str], float]
    return_s: Mapping[tuple[str, str, str], float]
    dump_s: Mapping[str, float]
    dump_slots: Mapping[str, tuple[float, ...]]
    dumps_of: Mapping[str, tuple[str, ...]]


@dataclass(frozen=True)
class PolicySpec:
    """A dispatch policy as the registry holds it.

    ``policy`` and ``rates`` are callables or ``"module:function"`` strings (loaded on first
    use). ``rates``: the solver of the target rates the policy reads (``None``: it needs none);
    ``rate_knobs``: the solver's keyword arguments; ``resolve_every_s``: re-solve on this period
    as well as on breakdowns and repairs; ``forecast``: the coordinator builds a ``Forecast``.
    ``source``: where the rule comes from."""

    name: str
    policy: Policy | str
    summary: str
    source: str = ""
    rates: Callable[..., Any] | str | None = None
    rate_knobs: Mapping[str, Any] = field(default_factory=dict)
    resolve_every_s: float | None = None
    forecast: bool = False

    def fn(self) -> Policy:
        return _resolve(self.policy)

    def rate_solver(self) -> Callable[..., Any] | None:
        return None if self.rates is None else _resolve(self.rates)

    @property
    def needs_rates(self) -> bool:
        return self.rates is not None

    def knob_defaults(self) -> dict[str, Any]:
        """The policy's keyword-only knobs and their defaults."""
        sig = inspect.signature(self.fn())
        return {
            p.name: p.default
            for p in sig.parameters.values()
            if p.kind is inspect.Parameter.KEYWORD_ONLY
        }


def _resolve(ref: Any) -> Any:
    if not isinstance(ref, str):
        return ref
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def _check_spec(name: str, spec: PolicySpec) -> None:
    if not isinstance(spec, PolicySpec) or spec.name != name:
        raise TypeError(f"dispatch policy '{name}' must be registered as PolicySpec('{name}', ...)")


# fleet.lookahead imports this module for its types, so it registers itself, on first use
REGISTRY: Registry[PolicySpec] = Registry(
    "dispatch policy", ENTRY_POINT_GROUP, check=_check_spec, builtins=("fleet.lookahead",)
)


def register_policy(spec: PolicySpec, *, replace: bool = False) -> PolicySpec:
    """Add a policy to the registry (a plugin's entry point does this with the registry it is
    given: ``registry.register(spec.name, spec)``)."""
    return REGISTRY.register(spec.name, spec, replace=replace)


def policies() -> dict[str, PolicySpec]:
    """Every registered policy by name (built-ins and plugins), sorted."""
    return dict(REGISTRY.items())


def policy_names() -> list[str]:
    return list(REGISTRY.names())


def get_spec(name: str, *, field_name: str = "--policy") -> PolicySpec:
    """The policy named ``name``; an unknown name is an ``InputError`` with a did-you-mean."""
    known = policies()
    if name not in known:
        close = difflib.get_close_matches(name, list(known), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise InputError(
            f"unknown dispatch policy '{name}'{hint}", field=field_name, valid=", ".join(known)
        )
    return known[name]


def get_policy(name: str) -> Policy:
    return get_spec(name).fn()


def check_knobs(spec: PolicySpec, knobs: Mapping[str, Any]) -> dict[str, Any]:
    """The one argument check of every policy: each knob is one the policy declares, of the
    type of its default; returns the knobs."""
    defaults = spec.knob_defaults()
    for key, value in knobs.items():
        if key not in defaults:
            raise InputError(
                f"dispatch policy '{spec.name}' has no knob '{key}'",
                field=f"dispatch.knobs.{key}",
                valid=", ".join(sorted(defaults)) or "no knobs",
            )
        want = defaults[key]
        ok = (
            isinstance(value, bool) == isinstance(want, bool)
            and (
                isinstance(value, type(want))
                or (isinstance(want, float) and isinstance(value, int))
            )
            if want is not None and not callable(want)
            else True
        )
        if not ok:
            raise InputError(
                f"knob '{key}' of dispatch policy '{spec.name}' is {value!r}",
                field=f"dispatch.knobs.{key}",
                valid=f"a {type(want).__name__} (default {want!r})",
            )
    return dict(knobs)


OPENMINES = "openmines (github.com/370025263/openmines), src/dispatch_algorithms"
for _spec in (
    PolicySpec(
        "fixed",
        fixed,
        "the truck's home excavator; while it is down, shortest_queue",
        "fixed truck-shovel allocation, the baseline of Alarie & Gamache (2002)",
    ),
    PolicySpec(
        "shortest_queue",
        shortest_queue,
        "fewest trucks sent to it (queued, on the stand, on the way); then the nearest",
        f"{OPENMINES}/sq_dispatcher.py",
    ),
    PolicySpec(
        "least_truck_wait",
        least_truck_wait,
        "least expected wait at the staging point; then the earliest start",
        "minimise truck waiting, one of the single-stage criteria of Alarie & Gamache (2002)",
    ),
    PolicySpec(
        "least_hang",
        least_hang,
        "the excavator idle longest before the truck arrives; with none idle, the least wait",
        "minimise shovel idle (hang) time, Alarie & Gamache (2002)",
    ),
    PolicySpec(
        "lp_guided",
        lp_guided,
        "furthest behind the flow LP's target rate by the truck's arrival",
        "two-stage LP + dispatch as in White & Olson (1986), DISPATCH",
        rates=flow_rates,
    ),
    PolicySpec(
        "random",
        random_loader,
        "any available excavator, uniformly (seeded)",
        f"{OPENMINES}/random_dispatch.py",
    ),
    PolicySpec(
        "nearest",
        nearest,
        "the excavator the truck reaches first; queues ignored",
        f"{OPENMINES}/nearest_dispatch.py",
    ),
    PolicySpec(
        "shortest_trip",
        shortest_trip,
        "earliest start of loading: drive + expected wait",
        f"{OPENMINES}/shortest_trip_dispatcher.py",
    ),
    PolicySpec(
        "sptf",
        sptf,
        "least committed work at the excavator plus this truck's stand time",
        f"{OPENMINES}/sptf_dispatcher.py",
    ),
    PolicySpec(
        "lp_queue",
        lp_queue,
        "earliest finish of loading, discounted 30 % at the excavator furthest behind its "
        "finite-source-queue target rate (utilisation cap 0.85, re-solved every 15 min)",
        f"{OPENMINES}/lp_dispatcher.py (cap, periodic re-solve, bias); M/M/1//N rates",
        rates=queue_rates,
        rate_knobs={"utilisation_cap": 0.85},
        resolve_every_s=900.0,
    ),
):
    register_policy(_spec)


# -- dumps ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DumpView:
    id: str
    free_at_s: float  # when a slot frees for a truck arriving now (FIFO estimate)
    eta_s: float
    dump_time_s: float


def earliest_dump(
    t_s: float,
    dumps: Sequence[DumpView],
    *,
    rates_per_h: Mapping[str, float] | None = None,
    sent_since_solve: Mapping[str, int] | None = None,
    solved_at_s: float = 0.0,
) -> str:
    """The dump where a loaded truck finishes dumping first; with LP rates for this loader's
    dumps, the one furthest behind its target instead."""
    if rates_per_h and any(rates_per_h.get(d.id, 0.0) > 1e-9 for d in dumps):
        sent = sent_since_solve or {}

        def deficit(d: DumpView) -> float:
            return rates_per_h.get(d.id, 0.0) / 3600.0 * (t_s + d.eta_s - solved_at_s) - sent.get(
                d.id, 0
            )

        return min(dumps, key=lambda d: (-round(deficit(d), 9), d.eta_s, d.id)).id
    return min(dumps, key=lambda d: (max(t_s + d.eta_s, d.free_at_s) + d.dump_time_s, d.id)).id
