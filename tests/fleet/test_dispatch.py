"""Dispatch policies on hand-built states, and the haul-rate LP (cvxpy with HiGHS)."""

from __future__ import annotations

from dataclasses import replace
from importlib.metadata import EntryPoint

import numpy as np
import pytest

from base.errors import InputError
from base.registry import load_entry_point
from fleet.dispatch import (
    ENTRY_POINT_GROUP,
    REGISTRY,
    DispatchState,
    DumpView,
    LoaderView,
    PolicySpec,
    check_knobs,
    earliest_dump,
    fixed,
    get_policy,
    get_spec,
    least_hang,
    least_truck_wait,
    lp_guided,
    lp_queue,
    nearest,
    policies,
    policy_names,
    random_loader,
    shortest_queue,
    shortest_trip,
    sptf,
)
from fleet.lookahead import lookahead
from fleet.rates import (
    DumpCapacity,
    LoaderCapacity,
    RateProblem,
    finite_source_p0,
    finite_source_throughput_per_h,
    queue_rates,
    solve_haul_rates,
)


def state(
    *views: LoaderView,
    home: str | None = None,
    rates: dict[str, float] | None = None,
    sent: dict[str, int] | None = None,
    t: float = 1000.0,
) -> DispatchState:
    return DispatchState(
        t,
        "t1",
        home,
        "dump:D1",
        tuple(sorted(views, key=lambda v: v.id)),
        rates or {},
        sent or {},
        0.0,
    )


# a: near, three trucks already sent, busy until t=1500; b: far, idle; c: broken
A = LoaderView("a", True, 2, True, 0, 1500.0, 120.0, 100.0)
B = LoaderView("b", True, 0, False, 0, 1000.0, 120.0, 300.0)
C = LoaderView("c", False, 0, False, 0, 1000.0, 120.0, 50.0)


def test_policies_choose_as_their_rule_says() -> None:
    s = state(A, B, C)
    assert shortest_queue(s) == "b"  # 0 trucks against 3
    assert least_truck_wait(s) == "b"  # a: waits 400 s; b: none
    assert least_hang(s) == "b"  # b idles 300 s before the truck arrives
    assert fixed(s) == "b"  # no home: falls back to shortest_queue
    assert fixed(state(A, B, C, home="a")) == "a"
    assert fixed(state(A, B, C, home="c")) == "b"  # home broken: fallback
    near_idle = LoaderView("a", True, 0, False, 0, 1000.0, 120.0, 100.0)
    assert least_truck_wait(state(near_idle, B)) == "a"  # equal waits: the earlier start


def test_knobs_change_the_choice() -> None:
    busy_near = LoaderView("a", True, 0, True, 0, 1150.0, 120.0, 100.0)  # waits 50 s
    s = state(busy_near, B)
    assert least_truck_wait(s) == "b"
    assert least_truck_wait(s, include_travel=True) == "a"  # 150 s to load start vs 300 s
    en_route = LoaderView("a", True, 0, False, 3, 1000.0, 120.0, 100.0)
    assert shortest_queue(state(en_route, B)) == "b"
    assert shortest_queue(state(en_route, B), count_en_route=False) == "a"


def test_no_available_loader_gives_none() -> None:
    s = state(C)
    for name, spec in policies().items():
        assert spec.fn()(s) is None, name


def test_lp_guided_follows_the_rates() -> None:
    # a is due 20/h x (1100 s / 3600) = 6.1 loads, sent 6; b due 10/h x 1300/3600 = 3.6, sent 2
    s = state(A, B, rates={"a": 20.0, "b": 10.0}, sent={"a": 6, "b": 2})
    assert lp_guided(s) == "b"
    s2 = state(A, B, rates={"a": 20.0, "b": 10.0}, sent={"a": 2, "b": 3})
    assert lp_guided(s2) == "a"
    assert lp_guided(state(A, B)) == least_truck_wait(state(A, B))  # unsolved: fallback


def test_registry_and_errors() -> None:
    assert set(policies()) >= {
        "fixed",
        "shortest_queue",
        "least_truck_wait",
        "least_hang",
        "lp_guided",
        "random",
        "nearest",
        "shortest_trip",
        "sptf",
        "lp_queue",
        "lookahead",
    }
    assert get_policy("least_hang") is least_hang
    with pytest.raises(InputError, match="did you mean 'lp_guided'"):
        get_policy("lp_guide")


def test_earliest_dump_weighs_travel_and_queue() -> None:
    near_busy = DumpView("d1", 1400.0, 100.0, 60.0)  # starts 1400, ends 1460
    far_free = DumpView("d2", 1000.0, 300.0, 60.0)  # starts 1300, ends 1360
    assert earliest_dump(1000.0, [near_busy, far_free]) == "d2"
    assert (
        earliest_dump(
            1000.0,
            [near_busy, far_free],
            rates_per_h={"d1": 10.0},
            sent_since_solve={},
            solved_at_s=0.0,
        )
        == "d1"
    )


LOADERS = [LoaderCapacity("a", 144.0, ("d",)), LoaderCapacity("b", 180.0, ("d",))]
DUMPS = [DumpCapacity("d", 60.0, 2)]
HAUL = {("a", "d"): 300.0, ("b", "d"): 500.0}
BACK = {("d", "a"): 200.0, ("d", "b"): 330.0}


def test_lp_many_trucks_is_loader_bound() -> None:
    r = solve_haul_rates(LOADERS, DUMPS, HAUL, BACK, 50)
    assert r.status == "optimal"
    assert r.loader_per_h("a") == pytest.approx(25.0, rel=1e-6)  # 3600 / 144
    assert r.loader_per_h("b") == pytest.approx(20.0, rel=1e-6)
    assert r.trucks_used < 50
    # flow balance: every loaded trip returns empty
    assert sum(r.empties_per_h.values()) == pytest.approx(sum(r.loads_per_h.values()))


def test_lp_few_trucks_is_fleet_bound_and_prefers_short_cycles() -> None:
    r = solve_haul_rates(LOADERS, DUMPS, HAUL, BACK, 3)
    cycle_a = 144.0 + 300.0 + 60.0 + 200.0  # 704 s per truckload at a
    assert r.trucks_used == pytest.approx(3.0, rel=1e-6)
    assert r.loader_per_h("a") == pytest.approx(3 * 3600.0 / cycle_a, rel=1e-6)
    assert r.loader_per_h("b") == pytest.approx(0.0, abs=1e-6)


def test_lp_respects_dump_capacity_and_breakdowns() -> None:
    slow_dump = [DumpCapacity("d", 360.0, 1)]  # 10 trucks an hour
    r = solve_haul_rates(LOADERS, slow_dump, HAUL, BACK, 50)
    assert sum(r.loads_per_h.values()) == pytest.approx(10.0, rel=1e-6)
    down = [LoaderCapacity("a", 144.0, ("d",), available=False), LOADERS[1]]
    r2 = solve_haul_rates(down, DUMPS, HAUL, BACK, 50)
    assert r2.loader_per_h("a") == pytest.approx(0.0, abs=1e-6)
    assert r2.loader_per_h("b") == pytest.approx(20.0, rel=1e-6)


def test_openmines_rules_choose_as_their_rule_says() -> None:
    s = state(A, B, C)
    assert nearest(s) == "a"  # 100 s against 300 s; queues ignored
    assert shortest_trip(s) == "b"  # a: 100 + 400 s wait; b: 300 s
    assert sptf(s) == "b"  # a: 500 s backlog + 120 s; b: 0 + 120 s
    picks = {random_loader(replace(s, rng=np.random.default_rng(k))) for k in range(40)}
    assert picks == {"a", "b"}  # never the broken c
    again = [random_loader(replace(s, rng=np.random.default_rng(7))) for _ in range(3)]
    assert len(set(again)) == 1  # seeded


def test_lp_queue_biases_toward_the_excavator_behind_its_rate() -> None:
    s = state(A, B, rates={"a": 30.0, "b": 1.0}, sent={"a": 0, "b": 5})
    assert lp_queue(s) == "b"  # a: 620 s x 0.7 = 434 s against b: 420 s
    assert lp_queue(s, bias=0.5) == "a"  # 310 s
    assert lp_queue(state(A, B)) == "b"  # no rates: earliest finish


def test_knobs_are_checked_once_for_every_policy() -> None:
    spec = get_spec("lookahead")
    assert check_knobs(spec, {"horizon_s": 600}) == {"horizon_s": 600}
    with pytest.raises(InputError, match="no knob 'horizon'") as err:
        check_knobs(spec, {"horizon": 600.0})
    assert "horizon_s" in str(err.value.valid)
    with pytest.raises(InputError, match="knob 'include_travel'"):
        check_knobs(get_spec("least_truck_wait"), {"include_travel": "yes"})
    assert get_spec("lp_queue").needs_rates and not get_spec("sptf").needs_rates
    assert get_spec("lookahead").forecast


def _plugin(registry: object) -> None:
    registry.register("always_first", PolicySpec("always_first", _first, "first available"))  # type: ignore[attr-defined]


def _first(state: DispatchState) -> str | None:
    views = state.available()
    return views[0].id if views else None


def test_a_plugin_adds_a_policy_through_its_entry_point() -> None:
    ep = EntryPoint("mine", f"{__name__}:_plugin", ENTRY_POINT_GROUP)
    load_entry_point(ep, REGISTRY)
    try:
        assert "always_first" in policy_names()
        assert get_policy("always_first")(state(A, B)) == "a"
    finally:
        REGISTRY.unregister("always_first")
    with pytest.raises(InputError, match="unknown dispatch policy 'always_first'"):
        get_spec("always_first")


def test_queue_rates_follow_the_finite_source_queue() -> None:
    # one truck: it cycles S + Z with no queue
    assert finite_source_throughput_per_h(1, 100.0, 300.0) == pytest.approx(3600.0 / 400.0)
    assert finite_source_p0(2, 0.5) == pytest.approx(1.0 / (1.0 + 2 * 0.5 + 2 * 0.25))
    problem = RateProblem(tuple(LOADERS), tuple(DUMPS), HAUL, BACK, 6)
    r = queue_rates(problem)
    assert set(r.loader_per_h) == {"a", "b"}
    assert r.loader_per_h["a"] > r.loader_per_h["b"] > 0.0  # a serves faster and is nearer
    assert r.loader_per_h["a"] < 3600.0 / 144.0  # never its full capacity: it has a queue
    capped = queue_rates(problem, utilisation_cap=0.3)
    assert capped.loader_per_h["b"] >= r.loader_per_h["b"]  # the cap spreads the trucks


def test_lookahead_without_a_horizon_is_earliest_finish() -> None:
    s = state(A, B)
    assert lookahead(s) == lp_queue(s, bias=0.0)  # no forecast: the base rule
