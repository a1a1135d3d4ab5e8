"""The invariant checks catch each kind of broken schedule (so a clean check means something)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from fleet.invariants import assert_schedule, check_schedule
from fleet.schedule import CycleStatus, Schedule
from fleet.simulate import simulate
from fleet.site_model import Site


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> tuple[Schedule, Site]:
    from fleet.site_file import load_site
    from tests.fleet.conftest import base_site, write_site

    d = tmp_path_factory.mktemp("inv")
    (d / "tree.xml").write_text("<root/>\n", encoding="utf-8")
    data = base_site(trucks=5, policy="shortest_queue")
    data["dumps"][0]["capacity"] = 2
    site = load_site(write_site(d, data))
    schedule = simulate(site).schedule
    assert check_schedule(schedule, site) == []
    return schedule, site


def _complete(s: Schedule, k: int = 0):  # type: ignore[no-untyped-def]
    return [i for i, c in enumerate(s.cycles) if c.status is CycleStatus.COMPLETE][k]


def _with_cycle(s: Schedule, i: int, **changes: object) -> Schedule:
    cycles = list(s.cycles)
    cycles[i] = replace(cycles[i], **changes)  # type: ignore[arg-type]
    return replace(s, cycles=tuple(cycles))


def test_events_out_of_order(good: tuple[Schedule, Site]) -> None:
    s, site = good
    i = _complete(s)
    c = s.cycles[i]
    bad = _with_cycle(s, i, dump_start_s=c.haul_end_s - 5.0)
    assert any("dump_start_s" in p and "before haul_end_s" in p for p in check_schedule(bad, site))


def test_payload_above_maximum(good: tuple[Schedule, Site]) -> None:
    s, site = good
    bad = _with_cycle(s, _complete(s), payload_t=34.0)
    problems = check_schedule(bad, site)
    assert any("above the maximum 33 t" in p for p in problems)
    assert any("soil loaded" in p for p in problems)  # and the soil no longer adds up


def test_payload_below_the_band(good: tuple[Schedule, Site]) -> None:
    s, site = good
    i = _complete(s)
    passes = [p for p in s.passes if (p.truck, p.cycle) != (s.cycles[i].truck, s.cycles[i].cycle)]
    first = next(
        p for p in s.passes if (p.truck, p.cycle) == (s.cycles[i].truck, s.cycles[i].cycle)
    )
    bad = _with_cycle(
        replace(
            s,
            passes=(*passes, first),
            loaded_t=sum(p.tonnes for p in passes) + first.tonnes,
            delivered_t=s.delivered_t - s.cycles[i].payload_t + first.tonnes,
        ),
        i,
        payload_t=first.tonnes,
        passes=1,
    )
    assert any("below the band" in p for p in check_schedule(bad, site))


def test_soil_not_conserved(good: tuple[Schedule, Site]) -> None:
    s, site = good
    bad = replace(s, passes=s.passes[1:])
    assert any("soil loaded" in p for p in check_schedule(bad, site))


def test_two_trucks_on_one_stand(good: tuple[Schedule, Site]) -> None:
    s, site = good
    loads = [
        (i, c) for i, c in enumerate(s.cycles) if c.excavator == "exc2" and c.load_end_s is not None
    ]
    (i, a), (_, b) = loads[0], loads[1]
    bad = _with_cycle(
        s,
        i,
        load_end_s=b.spot_start_s + 10.0,
        haul_start_s=b.spot_start_s + 10.0,
        haul_end_s=max(a.haul_end_s or 0.0, b.spot_start_s + 11.0),
    )
    assert any("on exc2's stand at once" in p for p in check_schedule(bad, site))


def test_dump_over_capacity(good: tuple[Schedule, Site]) -> None:
    s, site = good
    one = replace(site, dumps=(replace(site.dumps[0], capacity=1),))
    problems = check_schedule(s, one)
    overlapping = any(
        a.dump_start_s is not None
        and b.dump_start_s is not None
        and a is not b
        and a.dump_start_s < (b.dump_end_s or s.shift_s)
        and b.dump_start_s < (a.dump_end_s or s.shift_s)
        for a in s.cycles
        for b in s.cycles
    )
    assert overlapping, "the fixture should use the dump's second slot"
    assert any("trucks dumping at D1" in p for p in problems)


def test_lost_truck_and_gaps_between_cycles(good: tuple[Schedule, Site]) -> None:
    s, site = good
    assert any(
        "t3 has no end state" in p
        for p in check_schedule(
            replace(s, finals=tuple(f for f in s.finals if f.truck != "t3")), site
        )
    )
    i = _complete(s)
    c = s.cycles[i]
    nxt = next(j for j, d in enumerate(s.cycles) if d.truck == c.truck and d.cycle == c.cycle + 1)
    bad = _with_cycle(s, nxt, dispatch_s=s.cycles[nxt].dispatch_s + 3.0)
    assert any("not when cycle" in p for p in check_schedule(bad, site))
    with pytest.raises(Exception, match="breaks its invariants"):
        assert_schedule(bad, site)


def test_pass_into_a_truck_not_under_the_bucket(good: tuple[Schedule, Site]) -> None:
    s, site = good
    p = s.passes[0]
    moved = replace(p, t_s=p.t_s - 500.0)
    bad = replace(s, passes=(moved, *s.passes[1:]))
    assert any("not under its bucket" in q for q in check_schedule(bad, site))
