"""Dispatch policies on hand-built states, and the haul-rate LP (cvxpy with HiGHS)."""

from __future__ import annotations

import pytest

from base.errors import InputError
from fleet.dispatch import (
    DispatchState,
    DumpView,
    LoaderView,
    earliest_dump,
    fixed,
    get_policy,
    least_hang,
    least_truck_wait,
    lp_guided,
    policies,
    shortest_queue,
)
from fleet.rates import DumpCapacity, LoaderCapacity, solve_haul_rates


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
